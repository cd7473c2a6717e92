"""Tracking-loop demodulator: a type-II, critically damped loop that tracks the ratio
r = (Va - Vb) / (Va + Vb) sample by sample over each frame's window (as a tracking converter
such as the AD2S93 tracks its input, but on the sampled frame).

Per frame (channel-0 windows of both converters, offset removed):

* each channel's offset, the phase and the sum amplitude S of the carrier from the sum a + b
  (least squares at the known carrier, ``numerics.carrier.fit_operator``), the reference
  c_k = sin(w t_k + phi);
* the ratio error of a ratio-tracking converter, e_k = 2 c_k [(a_k - b_k) - r (a_k + b_k)] / S,
  i.e. 2 sin^2 (w t_k + phi) (r_true - r): zero exactly at the true ratio, whatever part of a
  carrier cycle the window holds (an error built from the difference alone would be biased
  by the partial cycles), with a gain that ripples at twice the carrier;
* a moving mean of the error over half a carrier cycle (one period of that ripple), then
* the loop, per sample (forward Euler at the sample period: w_n h ~ 5e-4), r' = K_p e + v,
  v' = K_i e, with K_p = 2 w_n, K_i = w_n^2 (damping 1), w_n = 2 pi ``bandwidth_hz`` / 2.4824
  (the closed loop (2 w_n s + w_n^2) / (s + w_n)^2 is -3 dB at 2.4824 w_n);
* between windows it coasts at its velocity (no input); the output is its ratio extrapolated
  at that velocity to the frame boundary, where the demodulator outputs it: a type-II loop
  has no lag to a ramp.

Loss of tracking: the mean error over the window, relative to the mean gain, beyond
``lock_threshold`` (or no carrier
in the sum): the frame is invalid (the demodulator holds its last position, the monitors see
an invalid frame) and the loop re-acquires from the frame's own estimate, the least-squares
ratio of the window (also what :func:`amplitudes`, the stateless single-frame use, returns).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from drake_lvdt.demod.frame import RATIO_FLOPS, FrameSpec, TrackingDemodulator
from drake_lvdt.numerics.carrier import fit_operator
from drake_lvdt.validation import check_open_range, check_positive

#: w_3dB / w_n of the critically damped type-II loop: the root of u^4 - 6 u^2 - 1.
BANDWIDTH_PER_NATURAL = math.sqrt(3.0 + math.sqrt(10.0))
STATE_SIZE = 3             # [ratio, ratio rate 1/s, locked 0/1]


@dataclass(frozen=True)
class TrackingLoop(TrackingDemodulator, name="tracking_loop", label="Tracking loop (type II)",
                   color="tab:purple",
                   doc="type-II critically damped ratio tracking loop on the frame"):
    """``bandwidth_hz``: the loop's -3 dB bandwidth while it sees samples (the AD2S93 offers
    45 to 1250 Hz); ``lock_threshold``: largest mean ratio error over a window that counts as
    tracking.

    Parameters
    ----------
    bandwidth_hz : float
        The loop's -3 dB bandwidth while it sees samples, Hz.
    lock_threshold : float
        Largest mean ratio error over a window that counts as tracking, 0..2 (exclusive).
    """

    table_suffix = "t"

    bandwidth_hz: float = 200.0
    lock_threshold: float = 0.05

    def __post_init__(self):
        super().__post_init__()
        check_positive("bandwidth_hz", self.bandwidth_hz, "Hz")
        check_open_range("lock_threshold", self.lock_threshold, 0.0, 2.0)

    @property
    def natural_rad_s(self) -> float:
        return 2.0 * math.pi * self.bandwidth_hz / BANDWIDTH_PER_NATURAL

    def amplitudes(self, codes_a, codes_b, spec: FrameSpec):
        """The single-frame (acquisition) estimate: the least-squares ratio of the window, as
        amplitudes S (1 + r) / 2, S (1 - r) / 2."""
        _, _, s, r = _window(codes_a, codes_b, spec, self)
        return 0.5 * s * (1.0 + r), 0.5 * s * (1.0 - r)

    def initial_state(self, ratio: float = 0.0) -> np.ndarray:
        """At rest at ``ratio`` and locked."""
        return np.array([ratio, 0.0, 1.0])

    def track(self, state, codes_a, codes_b, spec: FrameSpec, frame_period_s: float):
        """One frame: (new state, va, vb) with va, vb giving the loop's ratio at the end of the
        frame period (NaN when it lost track)."""
        p, q, s, r_ls = _window(codes_a, codes_b, spec, self)
        if p is None:
            return np.array([state[0], 0.0, 0.0]), math.nan, math.nan
        h = 1.0 / spec.effective_sample_rate_hz(self.decimation)
        r, v = (float(state[0]), float(state[1])) if state[2] != 0.0 else (r_ls, 0.0)
        wn = self.natural_rad_s
        kp_h, ki_h = 2.0 * wn * h, wn * wn * h
        # The error's gain ripples at twice the carrier: a moving mean over one period of that
        # ripple (half a carrier cycle) removes it before the loop, at a delay of a quarter cycle.
        span = max(1, int(round(0.5 / (spec.carrier_hz * h))))
        kernel = np.full(span, 1.0 / span)
        p_mean, q_mean = np.convolve(p, kernel, "valid"), np.convolve(q, kernel, "valid")
        r, v, error_sum = _loop(p_mean, q_mean, r, v, kp_h, ki_h, h)
        locked = abs(error_sum / float(np.sum(q_mean))) < self.lock_threshold
        # The loop ran p_mean.size samples (the first mean is centred (span - 1) / 2 samples into
        # the window, the state after the last stands for the instant half a span before the
        # window's end): it coasts the rest of the frame, to the next window's first mean, and its
        # output is the ratio extrapolated to the frame's end.
        new = np.array([r + v * (frame_period_s - p_mean.size * h), v, 1.0 if locked else 0.0])
        out = r + v * (frame_period_s - (p.size - 0.5 * (span - 1)) * h)
        if not locked:
            return new, math.nan, math.nan
        return new, 0.5 * s * (1.0 + out), 0.5 * s * (1.0 - out)

    def position_weights(self, carrier_hz: float, window_s: float):
        """The small-signal sensor model (``analysis.sampled_data``): within its bandwidth the
        loop follows the rod, so its estimate is the position at the window's end. The
        extrapolation from there to the frame's end is a lead this model leaves out: the model is
        conservative by that delay (0.8 ms of a 2 ms frame with a 1.2 ms window, 5.8 deg at a
        20 Hz crossover)."""
        return np.array([window_s]), np.array([1.0])

    def operations_per_frame(self, spec: FrameSpec, n: int) -> dict:
        """Float operations per frame of ``n`` samples per channel, for the algorithm with the
        carrier's cos and sin tabulated (this implementation evaluates the reference's sin and cos
        per sample instead, 2 n transcendental functions): four three-row fits (both offsets, the
        sum, the difference: 24 n), the offsets removed, sum and difference (4 n), the reference
        (4 n), p and q (6 n), the half-cycle moving means as running sums (6 n), the loop per
        sample (9 n), the lock test (n); about twenty more per frame."""
        return {"flops": 54 * n + 20 + RATIO_FLOPS, "transcendental": 1}


def _window(a, b, spec: FrameSpec, params: TrackingLoop):
    """(p, q, sum amplitude S, LS ratio) of one window's codes ``a``, ``b`` (already
    decimated): the error is e_k = p_k - r q_k."""
    n = a.size
    cps = spec.carrier_hz / spec.effective_sample_rate_hz(params.decimation)
    op = fit_operator(n, cps, True)
    # each channel's offset from the fit (the ADCs' offset errors would otherwise leak into
    # the error over the window's partial carrier cycles)
    a = a - (op @ a)[0]
    b = b - (op @ b)[0]
    _, cs, sn = op @ (a + b)                       # sum = cs cos + sn sin
    s = math.hypot(cs, sn)
    if not s > 0.0:
        return None, None, 0.0, math.nan
    phase = 2 * np.pi * cps * np.arange(n)
    ref = (sn * np.sin(phase) + cs * np.cos(phase)) / s        # sin(w k + phi)
    _, dc, ds = op @ (a - b)
    ratio = (dc * cs + ds * sn) / (s * s)           # projection of the difference on the sum
    return 2.0 * (a - b) * ref / s, 2.0 * (a + b) * ref / s, s, ratio


@numba.njit(cache=True)
def _loop(p_mean, q_mean, r, v, kp_h, ki_h, h):
    """The loop, per sample, compiled with the same operations as the Python loop it
    replaced: (ratio, its rate, the sum of the errors)."""
    error_sum = 0.0
    for k in range(p_mean.size):
        e = p_mean[k] - r * q_mean[k]
        error_sum += e
        v += ki_h * e
        r += kp_h * e + v * h
    return r, v, error_sum
