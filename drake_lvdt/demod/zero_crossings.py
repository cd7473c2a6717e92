"""Zero crossings of the rectified signal, for the demodulators that need them (Peak
Detector, Oversampling/Averaging; Fig. 4.7, Sections 4.2-4.3).

A crossing is declared where at least ``zero_cross_count`` consecutive samples fall below
the threshold ``Z_xt`` (``zero_cross_threshold_codes``). Both were "empirically determined"
in the dissertation (Sec. 4.2, step 3) and their values are not given; here they are
parameters. Two details the text leaves open are fixed as follows:

* noise can split the below-threshold region around one crossing into several runs; by
  default (``merge_crossings=True``) runs closer than half a half-cycle are merged. This is
  ours, not the text's: the dissertation's "testing for maximum value" flag (Fig. 4.7, "a
  flag indicating that the rectified signal has crossed zero and is increasing") may have
  played that role, or not; ``merge_crossings=False`` counts every qualifying run as a
  crossing, and under noise the spurious half-waves it creates move the Peak Detector a lot;
* the crossing is placed at the centre of the (merged) run, interpolated to a fraction of a
  sample from the threshold crossings at its two edges. ``|A sin|`` is symmetric about its
  zero, so the centre is the true zero up to noise. Runs touching either end of the frame are
  truncated, their centre is unknown, and they are discarded.

Channels without zero crossings (``missing_crossings``). A channel shorted to ground
(Appendix A) delivers the converter's mid code plus noise: the rectified signal stays below
the threshold for the whole window, so there is not a single crossing. The dissertation's
Oversampling/Averaging evidently still averaged it -- "after the rectification the computed
mean for the channel is slightly above zero, causing the ratio to become approximately -1.0
... the computed position is then saturated at the minimum value ... and the surface is
commanded until reaching the mechanical stop" -- i.e. eq. 4.12 over all N samples of the
window. So by default (``missing_crossings="whole_window"``) a channel with fewer than two
crossings (no complete half-wave) is measured over the whole window (each estimator says
how); ``"invalid"`` is the fail-safe alternative: the channel's amplitude is NaN, the frame
invalid, and the Drake system holds the last valid position. Either way, a channel with two
or more crossings but fewer than ``min_half_waves`` complete half-waves is invalid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from drake_lvdt.demod.frame import Demodulator, FrameSpec
from drake_lvdt.validation import (check_bool, check_choice, check_int_at_least,
                                   check_nonnegative)

MISSING_CROSSINGS = ("whole_window", "invalid")

# Reference scale used to choose the default zero-crossing threshold: the largest carrier
# amplitude at the ADC. Filter output peak 4.072 V (Table 4.1) x range-converter gain 1.0917
# (eq. 4.7) x 4095 codes / 10 V (eq. 2.29) = 1820 codes; the smallest is 1.355 V -> 606 codes.
LARGEST_AMPLITUDE_CODES = 1820.0
SMALLEST_AMPLITUDE_CODES = 606.0


@dataclass(frozen=True)
class ZeroCrossingParams(Demodulator):
    """Parameters of the zero-crossing detection.

    Attributes
    ----------
    zero_cross_threshold_codes : float
        Z_xt, the level (in codes, on the rectified signal) below which a sample counts
        towards a zero crossing. Default 150 codes: the smallest round value for which every
        half-cycle has at least one sample below the threshold at every Table 4.6 decimation
        and the largest carrier amplitude. With one sample every D the zero is at most
        pi fc D / fs rad from a sample, where the rectified signal is below
        A sin(pi fc D / fs) = 1820 * sin(0.0754) = 137 codes for D = 8. It is 25 % of the
        smallest amplitude (606 codes), so a 100-code-rms noise would need a 4.6-sigma
        excursion to fake a crossing at a peak.
    zero_cross_count : int or None
        Z_c, consecutive samples below the threshold needed to declare a crossing. ``None``
        (default) scales it with the effective sample rate as ``max(1, round(4 fs / 1 MHz))``
        (4, 2, 1, 1 at D = 1, 2, 4, 8): at D = 1 the largest amplitude stays below 150 codes
        for 2 * 150 / (1820 * 2 pi f_c / f_s) = 8.7 samples (3 kHz, 1 MSPS), so 4 leaves a factor of 2.
    min_half_waves : int
        Fewest complete half-waves for a channel to be valid (>= 1).
    missing_crossings : str
        ``"whole_window"`` (default, the dissertation's behaviour) or ``"invalid"``: see the
        module docstring.
    merge_crossings : bool
        Merge below-threshold runs closer than half a half-cycle into one crossing (default;
        ours, see the module docstring) or count each as a crossing.
    """

    zero_cross_threshold_codes: float = 150.0
    zero_cross_count: int | None = None
    min_half_waves: int = 1
    missing_crossings: str = "whole_window"
    merge_crossings: bool = True

    def __post_init__(self):
        super().__post_init__()
        check_nonnegative("zero_cross_threshold_codes", self.zero_cross_threshold_codes,
                          "codes")
        if self.zero_cross_count is not None:
            check_int_at_least("zero_cross_count", self.zero_cross_count, 1)
        check_int_at_least("min_half_waves", self.min_half_waves, 1)
        check_choice("missing_crossings", self.missing_crossings, MISSING_CROSSINGS)
        check_bool("merge_crossings", self.merge_crossings)

    def count(self, spec: FrameSpec) -> int:
        """Z_c actually used (resolves the ``None`` default).

        Parameters
        ----------
        spec : FrameSpec
            The frame (its sample rate).
        """
        if self.zero_cross_count is not None:
            return self.zero_cross_count
        # 4 samples at 1 MSPS; scaled with the effective rate (decimation or a slower ADC)
        return max(1, round(4 * spec.effective_sample_rate_hz(self.decimation) / 1e6))

    def merge_gap_samples(self, spec: FrameSpec) -> float:
        """Below-threshold runs closer than this belong to one crossing: half a half-cycle.

        True crossings are one half-cycle apart and their runs are at most
        2 Z_xt / (A w Ts) wide (26 samples at D = 1 for the 606-code channel), so they are
        never merged, while noise-split pieces of one crossing are. 0 with
        ``merge_crossings=False``.

        Parameters
        ----------
        spec : FrameSpec
            The frame (its carrier and sample rate).
        """
        if not self.merge_crossings:
            return 0.0
        return 0.5 * spec.samples_per_half_cycle(self.decimation)


def zero_crossings(rectified, threshold_codes: float, count: int,
                   merge_gap_samples: float = 0.0) -> np.ndarray:
    """Sub-sample positions (in samples) of the zero crossings of a rectified signal
    (``crossing_runs`` without the run ends).

    Parameters
    ----------
    rectified : array_like
        The rectified signal, codes.
    threshold_codes : float
        Z_xt, the threshold, codes.
    count : int
        Z_c, consecutive samples below the threshold that make a crossing.
    merge_gap_samples : float
        Runs separated by fewer samples above the threshold are merged, samples.
    """
    return crossing_runs(rectified, threshold_codes, count, merge_gap_samples)[0]


def crossing_runs(rectified, threshold_codes: float, count: int,
                  merge_gap_samples: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """(positions, ends): the sub-sample positions (in samples) of the zero crossings of a
    rectified signal, and for each the index of the first sample back above the threshold
    (where the signal rises again after the crossing).

    A crossing is a run of at least ``count`` consecutive samples below ``threshold_codes``
    (Fig. 4.7). Qualifying runs separated by fewer than ``merge_gap_samples`` samples above the
    threshold are merged into one (noise splits the region around a crossing). Each crossing is
    placed midway between the interpolated instants at which the signal goes below the
    threshold and comes back above it: ``|A sin|`` is symmetric about its zero, so this is the
    zero to within the noise. Runs touching the first or last sample are truncated and dropped.

    One compiled pass over the samples (numba; ``tests/test_demod_algorithms.py`` checks it
    bit for bit against a vectorised numpy formulation).

    Parameters
    ----------
    rectified : array_like
        The rectified signal, codes.
    threshold_codes : float
        Z_xt, the threshold, codes.
    count : int
        Z_c, consecutive samples below the threshold that make a crossing.
    merge_gap_samples : float
        Runs separated by fewer samples above the threshold are merged, samples.
    """
    x = np.asarray(rectified, dtype=float)
    check_nonnegative("threshold", threshold_codes, "codes")
    check_int_at_least("count", count, 1)
    check_nonnegative("merge_gap_samples", merge_gap_samples)
    return _runs(x.ravel(), float(threshold_codes), int(count), float(merge_gap_samples))


@numba.njit(cache=True)
def _runs(x, t, count, gap):
    n = x.size
    centres = np.empty(n // 2 + 1)
    ends = np.empty(n // 2 + 1, np.int64)
    found = 0
    g_start = g_end = -1                # the group of runs being merged
    i = 0
    while i <= n:
        if i < n and x[i] < t:
            s = i
            while i < n and x[i] < t:
                i += 1
            if i - s < count:
                continue
            if g_start >= 0 and s - g_end < gap:
                g_end = i
                continue
        elif i < n:
            i += 1
            continue
        else:
            i += 1                      # past the end: close the last group
            s = -1
        if g_start > 0 and g_end < n:   # complete: touches neither end of the frame
            centres[found] = _centre(x, t, g_start, g_end)
            ends[found] = g_end
            found += 1
        g_start, g_end = s, i
    return centres[:found], ends[:found]


@numba.njit(cache=True)
def _centre(x, t, g_start, g_end):
    """The crossing of the run x[g_start:g_end] below t."""
    if g_end - g_start <= 2:
        # Runs of 1-2 samples (coarse sampling: the V of |A sin| drops by more than the
        # threshold per sample, e.g. D = 8 at the largest amplitude) may have the zero
        # between an edge sample and its neighbour, where interpolating |x| is wrong. There
        # the zero lies between the lowest sample m and its lower neighbour n (true for a
        # V), and unfolding the sign gives it at m + (n - m) x_m / (x_m + x_n). For runs of
        # >= 3 samples the edges are provably on the correct branches and the edge centre
        # (4 samples) is less noisy.
        m = g_start
        if g_end - g_start == 2 and x[g_start + 1] < x[g_start]:
            m = g_start + 1
        nb = m - 1 if x[m - 1] < x[m + 1] else m + 1
        return m + (nb - m) * _safe_frac(x[m], x[m] + x[nb])
    # Going down: between sample s-1 (>= t) and s (< t).
    hi, lo = x[g_start - 1], x[g_start]
    t_in = (g_start - 1) + _safe_frac(hi - t, hi - lo)
    # Coming back up: between sample e-1 (< t) and e (>= t).
    lo, hi = x[g_end - 1], x[g_end]
    t_out = (g_end - 1) + _safe_frac(t - lo, hi - lo)
    return 0.5 * (t_in + t_out)


@numba.njit(cache=True)
def _safe_frac(num, den):
    # den > 0 by construction (one sample >= t, the other < t); the clip guards round-off.
    return min(max(num / (den if den > 0 else 1.0), 0.0), 1.0)


def half_wave_segments(rectified, threshold_codes: float, count: int,
                       merge_gap_samples: float = 0.0) -> list[np.ndarray]:
    """The complete half-waves of a rectified signal (views), between consecutive crossings.

    The samples before the first and after the last crossing are incomplete half-waves and are
    discarded (Figs. 4.8, 4.9). A sample belongs to the half-wave whose interval
    ``[c_i, c_{i+1})`` contains its index.

    Parameters
    ----------
    rectified : array_like
        The rectified signal, codes.
    threshold_codes : float
        Z_xt, the threshold, codes.
    count : int
        Z_c, consecutive samples below the threshold that make a crossing.
    merge_gap_samples : float
        Runs separated by fewer samples above the threshold are merged, samples.
    """
    x = np.asarray(rectified, dtype=float)
    bounds = np.ceil(zero_crossings(x, threshold_codes, count, merge_gap_samples)).astype(int)
    return [x[i0:i1] for i0, i1 in zip(bounds[:-1], bounds[1:])]


def crossings(codes: np.ndarray, spec: FrameSpec, params: ZeroCrossingParams,
              with_ends: bool = False):
    """(rectified codes, crossing positions) of one channel's (decimated) window, and with
    ``with_ends`` the index after each crossing's run: ``rectify`` and ``crossing_runs`` in
    one compiled pass (``spec`` and ``params`` are checked when they are made; a test
    compares the two formulations bit for bit).

    Parameters
    ----------
    codes : np.ndarray
        One channel's (decimated) window, codes.
    spec : FrameSpec
        The frame (its digital offset, carrier and sample rate).
    params : ZeroCrossingParams
        The zero-crossing detection.
    with_ends : bool
        Also return the index after each crossing's run.
    """
    rect, c, ends = _rectified_runs(np.asarray(codes, dtype=float), float(spec.offset_code),
                                    float(params.zero_cross_threshold_codes),
                                    params.count(spec), float(params.merge_gap_samples(spec)))
    return (rect, c, ends) if with_ends else (rect, c)


@numba.njit(cache=True)
def _rectified_runs(codes, offset, t, count, gap):
    rect = np.empty(codes.size)
    for i in range(codes.size):
        rect[i] = abs(codes[i] - offset)        # eqs. 4.8, 4.13, as ``rectify``
    centres, ends = _runs(rect, t, count, gap)
    return rect, centres, ends


def whole_window(crossings: np.ndarray, params: ZeroCrossingParams) -> bool:
    """True if the channel has no complete half-wave and is measured over the whole window.

    Parameters
    ----------
    crossings : np.ndarray
        The channel's crossing positions, samples.
    params : ZeroCrossingParams
        The zero-crossing detection (its ``missing_crossings``).
    """
    return crossings.size < 2 and params.missing_crossings == "whole_window"


def crossing_flops(params: ZeroCrossingParams, spec: FrameSpec, n: int) -> tuple[int, int]:
    """(float operations, expected crossings) of ``crossings`` on one channel of ``n``
    samples: the subtraction and absolute value of the rectification and the threshold
    comparison per sample, and ten operations to place each crossing (two interpolations and
    their mean); a noise-free window has one crossing per half cycle.

    Parameters
    ----------
    params : ZeroCrossingParams
        The zero-crossing detection.
    spec : FrameSpec
        The frame.
    n : int
        Samples of the channel (after decimation).
    """
    c = int(n // spec.samples_per_half_cycle(params.decimation))
    return 3 * n + 10 * c, c
