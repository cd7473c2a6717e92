"""Peak Detector (Section 4.2, Figs. 4.6-4.8): the mean of the per-half-wave maxima.

Rectify about the digital offset (eq. 4.8), split the window into half-waves at the zero
crossings of the rectified signal (``zero_crossings``), and average the maxima of the complete
half-waves, discarding the incomplete first and last ones (Fig. 4.8).

Noise-free, the largest sample of a half-wave is at most pi fc D / fs rad from the peak, so the
result is in ``[A cos(pi fc D / fs), A]``. Noise biases it upward (the maximum of noisy
samples). A channel without a complete half-wave (``missing_crossings="whole_window"``) is
measured by the maximum of the whole window: a decision, not in the text, which reports the
Appendix A failure for Oversampling/Averaging only. Without crossings the whole window is one
incomplete half-wave and its maximum is what the detector's running maximum holds; a dead
channel then gives the largest noise excursion (~3.3 sigma over 1200 samples), r ~ +-1, so
both zero-crossing algorithms show the Appendix A hard-over rather than one of them silently
freezing the position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_lvdt.demod.frame import RATIO_FLOPS, FrameSpec, as_codes
from drake_lvdt.demod.zero_crossings import (ZeroCrossingParams, crossing_flops, crossings,
                                             whole_window)
from drake_lvdt.validation import check_choice


#: How a half-wave's peak is taken (``PeakDetector.peak_rule``).
PEAK_RULES = ("running_max", "first_decrease")


@dataclass(frozen=True)
class PeakDetector(ZeroCrossingParams, name="peak_detector", label="Peak Detector",
                   color="tab:red", doc="mean of the half-wave maxima (Section 4.2)"):
    """The zero-crossing parameters of :class:`ZeroCrossingParams` and the peak rule.

    ``peak_rule``: ``"running_max"`` (default) takes the largest sample of each complete
    half-wave; ``"first_decrease"`` reads Fig. 4.7's flag literally -- "'testing for maximum
    value' is a flag indicating that the rectified signal has crossed zero and is increasing"
    (Section 4.2, step 3): after a crossing the detector follows the rising signal and
    records the peak at the first sample that is lower than the one before. Noise-free the
    two agree; under noise the first rule can only read high, the second reads early, i.e.
    low, once the noise per sample exceeds the signal's rise per sample.

    Parameters
    ----------
    peak_rule : str
        "running_max" or "first_decrease" (above).
    """

    peak_rule: str = "running_max"

    def __post_init__(self):
        super().__post_init__()
        check_choice("peak_rule", self.peak_rule, PEAK_RULES)

    def amplitudes(self, codes_a, codes_b, spec: FrameSpec):
        return _amplitude(codes_a, spec, self), _amplitude(codes_b, spec, self)

    def position_weights(self, carrier_hz: float, window_s: float):
        """The small-signal sensor model (``analysis.sampled_data``): the mean of the half-wave
        maxima reads the position at the carrier's peaks, (i + 1/2) / (2 f_c) after a zero
        crossing, equally weighted (the window taken to start at a crossing)."""
        n = int(math.floor(2.0 * carrier_hz * window_s))
        taus = (np.arange(n) + 0.5) / (2.0 * carrier_hz)
        return taus, np.full(n, 1.0 / n)

    def operations_per_frame(self, spec: FrameSpec, n: int) -> dict:
        """Float operations per frame of ``n`` samples per channel: per channel the crossings
        (``crossing_flops``), one comparison per sample for the maxima, the mean of the peaks;
        then eqs. 4.1 and 4.9."""
        flops, c = crossing_flops(self, spec, n)
        return {"flops": 2 * (flops + n + c) + RATIO_FLOPS, "transcendental": 0}


def amplitude(codes, spec: FrameSpec, params: PeakDetector) -> float:
    """Mean of the per-half-wave maxima of the rectified signal [codes] (Fig. 4.7).

    ``codes`` are at the effective rate (already decimated). NaN if there are crossings but
    fewer than ``params.min_half_waves`` complete half-waves (or none and
    ``missing_crossings="invalid"``).

    Parameters
    ----------
    codes : array_like
        One channel's window at the effective rate (decimated), codes.
    spec : FrameSpec
        The frame.
    params : PeakDetector
        The Peak Detector.
    """
    return _amplitude(as_codes("codes", codes), spec, params)


def _amplitude(codes: np.ndarray, spec: FrameSpec, params: PeakDetector) -> float:
    rect, c, ends = crossings(codes, spec, params, with_ends=True)
    if whole_window(c, params):
        return float(rect.max())
    if c.size - 1 < params.min_half_waves:
        return math.nan
    bounds = np.ceil(c).astype(int)
    if params.peak_rule == "first_decrease":
        return float(first_decrease_peaks(rect, ends[:-1], bounds[1:]).mean())
    # reduceat over [b_i, b_{i+1}); the last slice runs to the end of the frame: drop it.
    peaks = np.maximum.reduceat(rect, bounds)[:-1]
    return float(peaks.mean())


def first_decrease_peaks(rect: np.ndarray, starts: np.ndarray, stops: np.ndarray) -> np.ndarray:
    """For each half-wave searched from ``starts[i]`` (the first sample back above the
    threshold after its crossing) to ``stops[i]`` (the next crossing), the last sample before
    the signal first decreases; the half-wave's last sample if it never does.

    Parameters
    ----------
    rect : np.ndarray
        The rectified window, codes.
    starts : np.ndarray
        Per half-wave, the first sample back above the threshold after its crossing.
    stops : np.ndarray
        Per half-wave, the (ceiled) position of the next crossing, samples.
    """
    falls = np.flatnonzero(rect[1:] < rect[:-1])       # rect[j + 1] < rect[j]
    k = np.searchsorted(falls, starts)
    j = np.where(k < falls.size, falls[np.minimum(k, falls.size - 1)], rect.size - 1)
    j = np.minimum(j, stops - 1)
    return rect[j]
