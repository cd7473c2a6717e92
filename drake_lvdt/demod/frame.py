"""What every demodulator shares: the frame's description, decimation, rectification and the
ratiometric position law (Sections 4.2-4.3).

Once per 2 ms frame the Drake system (``demod.system``) hands the channel-0 window of each ADC
(by default 1200 samples at 1 MSPS: 3.6 periods of the 3 kHz carrier, ~7 half-waves of ~166.7
samples) to :func:`demodulate`. It keeps one sample every ``decimation`` (Table 4.6), asks the
selected estimator (a :class:`Demodulator`) for the carrier amplitude of each channel, and applies

    r = (Va - Vb) / (Va + Vb),        x = r / r_max * S_max        (eqs. 4.1, 4.9)

The quantities the estimators need but do not own (carrier frequency, sample rate, digital
offset, full-scale ratio, stroke) come from the acquisition chain as a :class:`FrameSpec`, so
they have one source: the LVDT's excitation, the ADC's clock, the range converter.

Units: codes are ADC output codes (12-bit, 0..4095); the digital offset is a float (the
modelled range converter's, 2023.7 codes). Amplitudes are in codes but on each
estimator's own scale (peak; mean absolute value = 2/pi of peak; ...): only the ratio is
meaningful across estimators.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from drake_lvdt.adc.converter import AdcParams
from drake_lvdt.registry import Registry, Variant
from drake_lvdt.sensor.lvdt import LvdtParams
from drake_lvdt.sensor.range_converter import RangeConverterParams, digital_offset_code
from drake_lvdt.validation import (ParameterError, check_finite, check_int_at_least,
                                   check_positive)


@dataclass(frozen=True)
class FrameSpec:
    """The frame as the acquisition chain delivers it.

    The defaults are the default chain's (``config.AcquisitionConfig().frame_spec()``), read
    from its parts; ``r_max`` is the one place of eq. 4.9's full-scale ratio, which the
    configuration's ``full_scale_ratio`` takes as its default.

    Attributes
    ----------
    carrier_hz : float
        The LVDT's excitation frequency [Hz].
    sample_rate_hz : float
        The ADC's sample rate before decimation [Hz].
    offset_code : float
        V_off_d of eq. 4.8: the code of a zero input [codes].
    r_max : float
        The ratio at full stroke used by eq. 4.9 (the dissertation's 0.5).
    stroke_in : float
        S_max, the LVDT's half stroke [in] (eq. 4.9).
    full_scale_code : int
        The ADC's largest code (2^bits - 1).
    noise_model : ChainNoise or None
        The chain's noise at the converters as a function of the rod position
        (``demod.whitened.ChainNoise``), for an estimator that weighs the samples by it;
        None: white, independent per channel (no injected noise).
    """

    carrier_hz: float = LvdtParams.excitation_hz
    sample_rate_hz: float = AdcParams.sample_rate_hz
    offset_code: float = float(digital_offset_code(RangeConverterParams(), AdcParams()))
    r_max: float = 0.5
    stroke_in: float = LvdtParams.stroke_in
    full_scale_code: int = AdcParams().max_code
    noise_model: object = None

    def __post_init__(self):
        check_positive("carrier_hz", self.carrier_hz, "Hz")
        check_positive("sample_rate_hz", self.sample_rate_hz, "Hz")
        check_finite("offset_code", self.offset_code, "codes")
        check_positive("r_max", self.r_max)
        check_positive("stroke_in", self.stroke_in, "in")
        check_int_at_least("full_scale_code", self.full_scale_code, 1)

    def effective_sample_rate_hz(self, decimation: int) -> float:
        """Sample rate after decimation (Table 4.6, third column).

        Parameters
        ----------
        decimation : int
            Keep one sample every ``decimation``.
        """
        return self.sample_rate_hz / decimation

    def samples_per_half_cycle(self, decimation: int) -> float:
        """fs / (2 fc D): 166.7, 83.3, 41.7, 20.8 (Table 4.6 lists the integer parts).

        Parameters
        ----------
        decimation : int
            Keep one sample every ``decimation``.
        """
        return self.effective_sample_rate_hz(decimation) / (2.0 * self.carrier_hz)

    def check_decimation(self, decimation: int, name: str = "decimation",
                         window_samples: int | None = None) -> None:
        """``check_decimation`` with this frame's carrier and sample rate.

        Parameters
        ----------
        decimation : int
            The decimation to check.
        name : str
            Name of the parameter in the error message.
        window_samples : int | None
            Samples per channel in the window before decimation; None: not checked.
        """
        check_decimation(decimation, self.carrier_hz, self.sample_rate_hz, window_samples, name)


#: The fewest samples per channel an estimator is given (after decimation): a carrier's
#: offset, in-phase and quadrature parts need three.
MIN_WINDOW_SAMPLES = 3


def decimated_size(samples: int, decimation: int) -> int:
    """Samples left of ``samples`` kept one every ``decimation`` from the first (ceil).

    Parameters
    ----------
    samples : int
        Number of samples before decimation.
    decimation : int
        Keep one sample every ``decimation``.
    """
    return -(-samples // decimation)


def _decimation_fails(decimation: int, carrier_hz: float, sample_rate_hz: float,
                      window_samples: int | None) -> str | None:
    """Why ``decimation`` cannot demodulate the window, or None."""
    nyquist = sample_rate_hz / decimation / 2
    if carrier_hz >= nyquist:
        return (f"the {carrier_hz:g} Hz carrier must stay below the decimated Nyquist "
                f"frequency sample_rate_hz / decimation / 2 = {nyquist:g} Hz")
    if window_samples is not None:
        left = decimated_size(window_samples, decimation)
        if left < MIN_WINDOW_SAMPLES:
            return (f"it leaves {left} of the window's {window_samples} samples (at least "
                    f"{MIN_WINDOW_SAMPLES} needed)")
    return None


def max_decimation(carrier_hz: float, sample_rate_hz: float,
                   window_samples: int | None = None) -> int:
    """The largest decimation ``check_decimation`` accepts (0: none): below fs / (2 fc)
    (Nyquist) and, for a window of W samples, at most floor((W - 1) / 2) (three left).

    Parameters
    ----------
    carrier_hz : float
        Carrier frequency, Hz.
    sample_rate_hz : float
        Sample rate before decimation, Hz.
    window_samples : int | None
        Samples per channel in the window before decimation; None: Nyquist only.
    """
    n = int(math.ceil(sample_rate_hz / (2.0 * carrier_hz)))
    if window_samples is not None:
        n = min(n, max(window_samples - 1, 0) // (MIN_WINDOW_SAMPLES - 1))
    while n >= 1 and _decimation_fails(n, carrier_hz, sample_rate_hz, window_samples):
        n -= 1
    return n


def check_decimation(decimation: int, carrier_hz: float, sample_rate_hz: float,
                     window_samples: int | None = None, name: str = "decimation") -> None:
    """Refuse a decimation that puts the carrier at or above the decimated Nyquist
    frequency or (given the window's length) leaves fewer than ``MIN_WINDOW_SAMPLES``
    samples; the message names the valid range.

    Parameters
    ----------
    decimation : int
        The decimation to check (1 or more).
    carrier_hz : float
        Carrier frequency, Hz.
    sample_rate_hz : float
        Sample rate before decimation, Hz.
    window_samples : int | None
        Samples per channel in the window before decimation; None: Nyquist only.
    name : str
        Name of the parameter in the error message.
    """
    check_int_at_least(name, decimation, 1)
    why = _decimation_fails(decimation, carrier_hz, sample_rate_hz, window_samples)
    if why is not None:
        top = max_decimation(carrier_hz, sample_rate_hz, window_samples)
        valid = f"is outside the valid range [1, {top}]" if top >= 1 else \
            "is invalid (no decimation is valid)"
        raise ParameterError(name, decimation, f"{valid}: {why}")


DEMODULATORS = Registry("demodulator", modules=(
    "drake_lvdt.demod.peak_detector", "drake_lvdt.demod.oversampling_averaging",
    "drake_lvdt.demod.synchronous", "drake_lvdt.demod.tracking_loop",
    "drake_lvdt.demod.whitened", "drake_lvdt.demod.analog"))


@dataclass(frozen=True)
class Demodulator(Variant, registry=DEMODULATORS):
    """A demodulator: the fields every estimator has and what it must provide.

    ``decimation``: keep one sample every ``decimation`` before processing (Table 4.6, rule
    1/N: 1, 2, 4, 8 give 166, 83, 41, 20 samples per half-cycle).

    ``table_suffix``: the suffix of its chapter-4 tables (``4.8:name`` unless set);
    ``is_analog``: it demodulates before the ADC (``analog.AnalogDemodulator``).

    Parameters
    ----------
    decimation : int
        Keep one sample every ``decimation`` (1 or more).
    """

    decimation: int = 1

    table_suffix = None
    is_analog = False

    def __post_init__(self):
        check_int_at_least("decimation", self.decimation, 1)

    @abc.abstractmethod
    def amplitudes(self, codes_a: np.ndarray, codes_b: np.ndarray, spec: FrameSpec):
        """(va, vb): the carrier amplitude of each channel [codes, the estimator's own
        scale] from one frame's checked, decimated windows.

        Parameters
        ----------
        codes_a : np.ndarray
            Channel A's window, checked and decimated, codes.
        codes_b : np.ndarray
            Channel B's window, same length, codes.
        spec : FrameSpec
            The frame: carrier, sample rate, digital offset, full-scale ratio, stroke.
        """

    def position_weights(self, carrier_hz: float, window_s: float):
        """(taus [s], weights): the small-signal sensor model (``analysis.sampled_data``),
        the position read as a weighted sum of its samples at ``taus`` after the window
        opens; by default the window's uniform mean.

        Parameters
        ----------
        carrier_hz : float
            Carrier frequency, Hz.
        window_s : float
            Length of the window, s.
        """
        return None

    def operations_per_frame(self, spec: FrameSpec, n: int) -> dict | None:
        """Float operations per frame of ``n`` samples per channel (``demod-study``'s cost
        table), or None if not counted.

        Parameters
        ----------
        spec : FrameSpec
            The frame.
        n : int
            Samples per channel in the window (after decimation).
        """
        return None

    def check(self, acq) -> None:
        """A rule of its own on the acquisition chain ``acq``: raise ``ParameterError``.

        Parameters
        ----------
        acq : AcquisitionConfig
            The acquisition chain.
        """


@dataclass(frozen=True)
class TrackingDemodulator(Demodulator):
    """A demodulator whose state is carried from frame to frame."""

    @abc.abstractmethod
    def initial_state(self, ratio: float):
        """The state before the first frame, at the ratio ``ratio``.

        Parameters
        ----------
        ratio : float
            The ratio r = (Va - Vb) / (Va + Vb) to start from.
        """

    @abc.abstractmethod
    def track(self, state, codes_a: np.ndarray, codes_b: np.ndarray, spec: FrameSpec,
              frame_period_s: float):
        """(new state, va, vb) of one frame's checked, decimated windows.

        Parameters
        ----------
        state : object
            The state after the previous frame (``initial_state`` before the first).
        codes_a : np.ndarray
            Channel A's window, checked and decimated, codes.
        codes_b : np.ndarray
            Channel B's window, same length, codes.
        spec : FrameSpec
            The frame.
        frame_period_s : float
            Time from one frame to the next, s.
        """


class DemodResult(NamedTuple):
    """Output of :func:`demodulate` (a tuple: ``x, va, vb, ok = demodulate(...)``).

    Parameters
    ----------
    position_in : float
        The position (eq. 4.9), in; NaN when the frame is invalid.
    amplitude_a_codes : float
        Channel A's carrier amplitude, codes (the estimator's own scale).
    amplitude_b_codes : float
        Channel B's carrier amplitude, codes.
    valid : bool
        Whether the position is finite.
    """

    position_in: float
    amplitude_a_codes: float
    amplitude_b_codes: float
    valid: bool


def as_codes(name: str, codes) -> np.ndarray:
    """``codes`` as a 1-D float array of at least 3 finite samples, or a ``ParameterError``
    naming ``name`` (``codes_a`` is channel A's, not a current: no unit).

    Parameters
    ----------
    name : str
        Name of the argument in the error message.
    codes : array_like
        The samples, codes.
    """
    arr = np.asarray(codes, dtype=float)
    if arr.ndim != 1 or arr.size < MIN_WINDOW_SAMPLES:
        raise ParameterError(name, f"shape {arr.shape}", f"is invalid: must be a 1-D array of "
                             f"at least {MIN_WINDOW_SAMPLES} samples", None)
    if not np.isfinite(arr).all():
        raise ParameterError(name, "non-finite samples", "is invalid: must be finite", None)
    return arr


def decimate(codes, decimation: int) -> np.ndarray:
    """Keep one sample every ``decimation`` starting with the first (Table 4.6, rule 1/N).

    Parameters
    ----------
    codes : array_like
        The samples.
    decimation : int
        Keep one sample every ``decimation`` (1 or more).
    """
    check_int_at_least("decimation", decimation, 1)
    return np.asarray(codes)[::decimation]


def rectify(codes, offset_code: float) -> np.ndarray:
    """``|codes - offset|`` (eqs. 4.8 and 4.13): folds the negative half-waves up.

    Parameters
    ----------
    codes : array_like
        The samples, codes.
    offset_code : float
        The digital offset V_off_d, codes.
    """
    check_finite("offset_code", offset_code, "codes")
    return np.abs(np.asarray(codes, dtype=float) - float(offset_code))


#: Float operations of eqs. 4.1 and 4.9 once the amplitudes are known (two additions, a
#: division, two multiplications): part of every demodulator's ``operations_per_frame``.
RATIO_FLOPS = 5


def ratio_to_position_in(amp_a: float, amp_b: float, r_max: float = FrameSpec.r_max,
                         stroke_in: float = FrameSpec.stroke_in) -> float:
    """Ratiometric position: r = (Va - Vb) / (Va + Vb) (eq. 4.1), x = r / r_max S_max (4.9).

    Parameters
    ----------
    amp_a : float
        Channel A's amplitude (any scale shared with B).
    amp_b : float
        Channel B's amplitude.
    r_max : float
        The ratio at full stroke (eq. 4.9).
    stroke_in : float
        S_max, the LVDT's half stroke, in.
    """
    total = amp_a + amp_b
    if not (math.isfinite(total) and total > 0):
        return math.nan
    return float((amp_a - amp_b) / total / r_max * stroke_in)


def demodulate(codes_a, codes_b, spec: FrameSpec, params) -> DemodResult:
    """Position [in] from one frame of both channels: decimation, the estimator of
    ``params`` (a :class:`Demodulator`), then eqs. 4.1 and 4.9.

    Parameters
    ----------
    codes_a, codes_b : array_like
        Channel-0 window of ADC 1 (secondary A) and ADC 2 (secondary B), at
        ``spec.sample_rate_hz``, same length.
    spec : FrameSpec
        Carrier, sample rate, digital offset, full-scale ratio and stroke.
    params : Demodulator
        The estimator, with its parameters.

    Returns
    -------
    DemodResult
        ``(position_in, amplitude_a_codes, amplitude_b_codes, valid)``. ``valid`` is False,
        and the position NaN, when either amplitude is NaN (the estimator rejected the frame)
        or Va + Vb <= 0; the Drake system then holds the last valid position. The position is
        not clamped to the stroke: |x| > S_max flags a fault (Appendix A).
    """
    a, b = _windows(codes_a, codes_b, params)
    va, vb = params.amplitudes(a, b, spec)
    x = ratio_to_position_in(va, vb, spec.r_max, spec.stroke_in)
    return DemodResult(x, va, vb, math.isfinite(x))


def _windows(codes_a, codes_b, params) -> tuple[np.ndarray, np.ndarray]:
    """Both channels' windows, checked (``as_codes``, equal lengths) and decimated by
    ``params.decimation`` (at least 3 samples left): what the demodulators receive."""
    DEMODULATORS.of(params)
    a = as_codes("codes_a", codes_a)
    b = as_codes("codes_b", codes_b)
    if a.shape != b.shape:
        raise ParameterError("codes_b", f"{b.size} samples",
                             f"is invalid: must have the length of codes_a ({a.size})")
    decimation = getattr(params, "decimation", 1)
    a, b = decimate(a, decimation), decimate(b, decimation)
    if a.size < MIN_WINDOW_SAMPLES:           # the configuration refuses it (check_decimation)
        raise ParameterError("decimation", decimation,
                             f"is invalid: it leaves {a.size} samples (at least "
                             f"{MIN_WINDOW_SAMPLES} needed)")
    return a, b


def tracks(params) -> bool:
    """Whether the estimator of ``params`` carries a state from frame to frame (a
    :class:`TrackingDemodulator`, e.g. ``tracking_loop``).

    Parameters
    ----------
    params : Demodulator
        The estimator.
    """
    return isinstance(params, TrackingDemodulator)


def track_frame(state, codes_a, codes_b, spec: FrameSpec, params, frame_period_s: float):
    """(new state, ``DemodResult``) of one frame for an estimator that tracks (``tracks``);
    for the others the state is passed through and the result is :func:`demodulate`'s.

    Parameters
    ----------
    state : object
        The estimator's state after the previous frame (None for one that does not track).
    codes_a : array_like
        Channel A's window, codes.
    codes_b : array_like
        Channel B's window, codes.
    spec : FrameSpec
        The frame.
    params : Demodulator
        The estimator.
    frame_period_s : float
        Time from one frame to the next, s.
    """
    if not tracks(params):
        return state, demodulate(codes_a, codes_b, spec, params)
    a, b = _windows(codes_a, codes_b, params)
    state, va, vb = params.track(state, a, b, spec, frame_period_s)
    x = ratio_to_position_in(va, vb, spec.r_max, spec.stroke_in)
    return state, DemodResult(x, va, vb, math.isfinite(x))


def demodulate_frames(frames, spec: FrameSpec, params, frame_period_s: float,
                      initial_position_in: float = 0.0) -> np.ndarray:
    """Positions [in] of consecutive frames ``(frames, 2, window)`` (NaN where invalid), the
    state of a tracking estimator carried from each frame to the next.

    Parameters
    ----------
    frames : array_like
        Consecutive frames' windows, (frames, 2, window), codes.
    spec : FrameSpec
        The frame.
    params : Demodulator
        The estimator.
    frame_period_s : float
        Time from one frame to the next, s.
    initial_position_in : float
        Position a tracking estimator starts from, in.
    """
    state = None
    if tracks(params):
        state = params.initial_state(initial_position_in / spec.stroke_in * spec.r_max)
    out = np.empty(len(frames))
    for k, (a, b) in enumerate(frames):
        state, res = track_frame(state, a, b, spec, params, frame_period_s)
        out[k] = res.position_in
    return out
