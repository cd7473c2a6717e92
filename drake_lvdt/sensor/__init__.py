"""The analog parts of the acquisition chain: LVDT, transient filters, range converter, noise,
lightning waveforms, wiring faults, and the phasor solution that checks them.

``TRANSIENT_FILTERS`` holds the filter variants. A filter's parameters give its netlist,
``params.network`` (``filter_ladder.Ladder``: an RC ladder with clamps). An entry provides
``make_system(params)`` (the two-channel continuous Drake block built from it: inputs
``secondary_currents`` and ``load_currents`` [A, 2], outputs ``output_voltages`` and
``input_voltages`` [V, 2]), ``ladder(params)`` (its linear small-signal network for the frame
front end, ``Ladder.conductances``: the series conductance from the pin to the first node,
the node capacitances and the conductances between consecutive nodes, the last node being
the output), ``steady_state(x, load, lvdt, flt, converter)`` (the phasor solution, written
independently),
``default_converter(params)`` (the range converter designed for its output) and
``clamps`` (True if it has nonlinear clamps for lightning injection).
"""

from drake_lvdt.registry import Registry

TRANSIENT_FILTERS = Registry("transient filter", requires=(
    "make_system", "ladder", "steady_state", "default_converter", "clamps"))

from drake_lvdt.sensor import transient_filter, complete_filter  # noqa: E402,F401
