"""Digital demodulators, one module each, every one a subclass of ``frame.Demodulator``.

A demodulator is a frozen dataclass subclass of :class:`~drake_lvdt.demod.frame.Demodulator`
(its fields include ``decimation``) with a ``name`` (it is then in ``DEMODULATORS``) and the
method ``amplitudes(codes_a, codes_b, spec) -> (va, vb)``: the carrier amplitude of each
channel from one frame's (decimated) channel-0 windows, ``spec`` a ``frame.FrameSpec``;
``frame.demodulate`` turns them into the rod position (eqs. 4.1, 4.9). ``frame.demodulate``
and ``frame.track_frame`` check the windows before they call it (1-D float arrays of equal
length, finite, at least 3 samples). A demodulator with a rule of its own on the chain
overrides ``check(acq)`` (raises ``ParameterError``), which the configuration calls when it
is built. A tracking estimator subclasses ``frame.TrackingDemodulator``, an analog one
``analog.AnalogDemodulator``. A new demodulator is one module that defines its class.
"""

from drake_lvdt.demod.frame import DEMODULATORS, Demodulator

__all__ = ["DEMODULATORS", "Demodulator", "is_analog", "carrier_estimators"]


def is_analog(name: str) -> bool:
    """Whether the demodulator ``name`` demodulates before the ADC (``demod.analog``): its
    ADCs see DC levels, so it needs its own chain and has no carrier for the monitors.

    Parameters
    ----------
    name : str
        Name of the demodulator in ``DEMODULATORS``.
    """
    return DEMODULATORS[name].is_analog


def carrier_estimators() -> list:
    """The demodulators that estimate from the carrier's samples (all but the analog ones)."""
    return [n for n in DEMODULATORS.names() if not is_analog(n)]
