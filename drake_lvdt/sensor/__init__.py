"""The analog parts of the acquisition chain: LVDT, transient filters, range converter, noise,
lightning waveforms, wiring faults, and the phasor solution that checks them.

``TRANSIENT_FILTERS`` holds the filter variants, subclasses of
``filter_ladder.TransientFilter``: a filter's parameters give its netlist, ``params.network``
(``filter_ladder.Ladder``: an RC ladder with clamps), and its methods what is built from it.
"""

from drake_lvdt.sensor.filter_ladder import TRANSIENT_FILTERS, TransientFilter

__all__ = ["TRANSIENT_FILTERS", "TransientFilter"]
