"""Digital demodulators, one module each, all registered in ``DEMODULATORS``.

An entry's parameter dataclass extends ``frame.DemodulatorParams`` (it has ``decimation``)
and it provides ``amplitudes(codes_a, codes_b, spec, params) -> (va, vb)``: the carrier
amplitude of each channel from one frame's (decimated) channel-0 windows, ``spec`` a
``frame.FrameSpec``; ``frame.demodulate`` turns them into the rod position (eqs. 4.1, 4.9).
A new demodulator is one module that registers itself (and is imported below, or by whoever
uses it).
"""

from drake_lvdt.registry import Registry

DEMODULATORS = Registry("demodulator", requires=("amplitudes",))

# Registration order is the order of the tables' columns and the command line's choices.
from drake_lvdt.demod import peak_detector, oversampling_averaging, synchronous, tracking_loop  # noqa: E402,F401,E501
