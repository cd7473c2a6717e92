"""Digital demodulators, one module each, all registered in ``DEMODULATORS``.

An entry's parameter dataclass extends ``frame.DemodulatorParams`` (it has ``decimation``)
and it provides ``amplitudes(codes_a, codes_b, spec, params) -> (va, vb)``: the carrier
amplitude of each channel from one frame's (decimated) channel-0 windows, ``spec`` a
``frame.FrameSpec``; ``frame.demodulate`` turns them into the rod position (eqs. 4.1, 4.9).
``frame.demodulate`` and ``frame.track_frame`` check the windows before they call the entry
(1-D float arrays of equal length, finite, at least 3 samples), so ``amplitudes`` and
``track`` need not check them again. An entry with a rule of its own on the chain adds
``check(acq)`` (raises ``ParameterError``), which the configuration calls when it is built.
A new demodulator is one module that registers itself (and is imported below, or by whoever
uses it).
"""

from drake_lvdt.registry import Registry

DEMODULATORS = Registry("demodulator", requires=("amplitudes",))



def is_analog(name: str) -> bool:
    """Whether the entry ``name`` demodulates before the ADC (``demod.analog``): its ADCs see
    DC levels, so it needs its own chain and has no carrier for the monitors."""
    return "analog" in DEMODULATORS[name].functions


def carrier_estimators() -> list:
    """The entries that estimate from the carrier's samples (all but the analog ones)."""
    return [n for n in DEMODULATORS.names() if not is_analog(n)]


# Registration order is the order of the tables' columns and the command line's choices.
from drake_lvdt.demod import peak_detector, oversampling_averaging, synchronous, tracking_loop  # noqa: E402,F401,E501
from drake_lvdt.demod import whitened  # noqa: E402,F401
from drake_lvdt.demod import analog  # noqa: E402,F401
