"""Oversampling/Averaging (Section 4.3, eqs. 4.12-4.14, Fig. 4.9): the mean of the rectified
samples between the first and last zero crossings.

Between the crossings c_first and c_last (sample indices ``ceil(c_first) .. floor(c_last)``)
the window spans an integer number of half cycles, over which the mean of ``|A sin|`` is
``2 A / pi``. By default exactly eq. 4.12: the sum divided by the integer number N of samples
between the crossings (``fractional_window=False``); ``fractional_window=True`` divides by the
sub-sample length ``c_last - c_first`` of the window instead, which removes the
+-1-sample quantisation of N (up to 1/N ~ 0.1 %; not in the dissertation). The samples at the
window's edges are ~0, so the sum itself is insensitive to where exactly it is cut. Noise
biases both upward: E|A sin + n| > E|A sin| (folded normal).

A channel without a complete half-wave (``missing_crossings="whole_window"``) is averaged over
the whole window (eq. 4.12 with all N samples): what the dissertation's implementation did for
a shorted channel (Appendix A). A dead channel gives E|n| ~ 0.8 sigma of its noise, a few
codes, so r ~ +-1 and the position ~ +-2 S_max = +-10 in: the surface goes hard over.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_lvdt.demod.frame import RATIO_FLOPS, FrameSpec, as_codes
from drake_lvdt.demod.zero_crossings import (ZeroCrossingParams, crossing_flops, crossings,
                                             whole_window)
from drake_lvdt.validation import check_bool


@dataclass(frozen=True)
class OversamplingAveraging(ZeroCrossingParams, name="oversampling_averaging",
                            label="Oversampling/Averaging", color="tab:blue",
                            doc="mean of the rectified samples between zero crossings "
                                "(Section 4.3)"):
    """``fractional_window``: divide by the sub-sample window length (True) instead of the
    integer sample count of eq. 4.12 (False, default).

    Parameters
    ----------
    fractional_window : bool
        Divide by the sub-sample window length (True) or by the sample count of eq. 4.12 (False).
    """

    fractional_window: bool = False

    def __post_init__(self):
        super().__post_init__()
        check_bool("fractional_window", self.fractional_window)

    def amplitudes(self, codes_a, codes_b, spec: FrameSpec):
        return _amplitude(codes_a, spec, self), _amplitude(codes_b, spec, self)

    def position_weights(self, carrier_hz: float, window_s: float, per_half_wave: int = 16):
        """The small-signal sensor model (``analysis.sampled_data``): the mean of the rectified
        samples between the first and last zero crossing weighs the position at each sample by
        the carrier's |sin| there (the window taken to start at a crossing), over whole
        half-waves; a midpoint grid of ``per_half_wave`` points per half-wave.

        Parameters
        ----------
        carrier_hz : float
            Carrier frequency, Hz.
        window_s : float
            Length of the window, s.
        per_half_wave : int
            Points of the midpoint grid per half-wave.
        """
        half_waves = int(math.floor(2.0 * carrier_hz * window_s))
        n = half_waves * per_half_wave
        taus = (np.arange(n) + 0.5) * half_waves / (2.0 * carrier_hz * n)
        w = np.abs(np.sin(2.0 * math.pi * carrier_hz * taus))
        return taus, w / w.sum()

    def operations_per_frame(self, spec: FrameSpec, n: int) -> dict:
        """Float operations per frame of ``n`` samples per channel: per channel the crossings
        (``crossing_flops``), one addition per sample between them and the division (eq. 4.12);
        then eqs. 4.1 and 4.9."""
        flops, _ = crossing_flops(self, spec, n)
        return {"flops": 2 * (flops + n + 1) + RATIO_FLOPS, "transcendental": 0}


def amplitude(codes, spec: FrameSpec, params: OversamplingAveraging) -> float:
    """Mean of ``|x - offset|`` between the first and last zero crossings [codes] (eq. 4.12).
    ``codes`` are at the effective rate (already decimated). NaN if there are crossings but
    fewer than ``params.min_half_waves`` complete half-waves.

    Parameters
    ----------
    codes : array_like
        One channel's window at the effective rate (decimated), codes.
    spec : FrameSpec
        The frame.
    params : OversamplingAveraging
        The Oversampling/Averaging estimator.
    """
    return _amplitude(as_codes("codes", codes), spec, params)


def _amplitude(codes: np.ndarray, spec: FrameSpec, params: OversamplingAveraging) -> float:
    rect, c = crossings(codes, spec, params)
    if whole_window(c, params):
        return float(rect.mean())
    if c.size - 1 < params.min_half_waves:
        return math.nan
    i0, i1 = int(math.ceil(c[0])), int(math.floor(c[-1]))
    total = rect[i0:i1 + 1].sum()
    if params.fractional_window:
        return float(total / (c[-1] - c[0]))
    return float(total / (i1 - i0 + 1))  # eq. 4.12: N samples between the crossings
