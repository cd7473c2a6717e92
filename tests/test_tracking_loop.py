"""The tracking-loop demodulator on synthetic consecutive frames, against closed forms."""

import math

import numpy as np
import pytest

from drake_lvdt.demod.synchronous import Synchronous
from drake_lvdt.demod.frame import FrameSpec, demodulate_frames, ratio_to_position_in
from drake_lvdt.demod.tracking_loop import BANDWIDTH_PER_NATURAL, TrackingLoop

FS, FC, N, T = 1e6, 3000.0, 1200, 2e-3
OFFSET, SUM = 2012.4, 1400.0            # codes: offset and the sum amplitude a + b
SPEC = FrameSpec(carrier_hz=FC, sample_rate_hz=FS, offset_code=OFFSET)


def frames_for(position_of_t, n_frames):
    """Frame k's window starts at k T: a = S (1 + r(t)) / 2 sin(w t), b = S (1 - r(t)) / 2
    sin(w t) with r = x / 5 in * 0.5 (eqs. 4.1, 4.9)."""
    out = []
    for k in range(n_frames):
        t = k * T + np.arange(N) / FS
        r = position_of_t(t) / 5.0 * 0.5
        s = np.sin(2 * math.pi * FC * t)
        out.append([OFFSET + 0.5 * SUM * (1 + r) * s, OFFSET + 0.5 * SUM * (1 - r) * s])
    return np.array(out)


def test_bandwidth_constant_is_the_minus_3_db_point():
    """(2 wn s + wn^2) / (s + wn)^2 at s = j u wn has magnitude 1/sqrt(2)."""
    s = 1j * BANDWIDTH_PER_NATURAL
    assert abs((2 * s + 1) / (s + 1) ** 2) == pytest.approx(1 / math.sqrt(2), rel=1e-12)
    assert TrackingLoop(bandwidth_hz=100.0).natural_rad_s == pytest.approx(
        2 * math.pi * 100.0 / BANDWIDTH_PER_NATURAL)


def test_static_position_is_exact():
    x = demodulate_frames(frames_for(lambda t: np.full_like(t, 2.0), 10), SPEC,
                          TrackingLoop(), T, 0.0)
    assert np.all(np.isfinite(x[3:]))
    np.testing.assert_allclose(x[-3:], 2.0, atol=1e-4)


def test_type_two_loop_has_no_lag_to_a_ramp():
    """A ramp of 5 in/s: the output of frame k is the rod at the frame's end, (k + 1) T."""
    v = 5.0
    frames = frames_for(lambda t: -1.0 + v * t, 40)
    x = demodulate_frames(frames, SPEC, TrackingLoop(), T, -1.0)
    truth = -1.0 + v * (np.arange(40) + 1) * T
    np.testing.assert_allclose(x[20:], truth[20:], atol=2e-3)
    # a stateless estimate of the same frames reads the window's centre, 1.4 ms earlier
    sync = demodulate_frames(frames, SPEC, Synchronous(), T)
    np.testing.assert_allclose(truth[20:] - sync[20:], v * (T - 0.5 * N / FS), atol=2e-3)


def test_a_jump_loses_track_then_reacquires():
    frames = frames_for(lambda t: np.where(t < 10 * T, 0.5, 3.5), 14)
    x = demodulate_frames(frames, SPEC, TrackingLoop(bandwidth_hz=45.0), T, 0.5)
    assert np.isnan(x[10])                       # the frame after the jump: lost
    np.testing.assert_allclose(x[11:], 3.5, atol=1e-3)   # re-acquired from the frame
    assert ratio_to_position_in(1.0 + 0.35, 1.0 - 0.35) == pytest.approx(3.5)


def test_compiled_loop_is_the_python_loop_bit_for_bit():
    # Second formulation: the per-sample loop in plain Python floats.
    from drake_lvdt.demod.tracking_loop import _loop

    rng = np.random.default_rng(3)
    p, q = rng.normal(0.1, 1.0, 900), rng.normal(1.0, 0.2, 900)
    r, v, kp_h, ki_h, h = 0.3, -2.0, 2e-3, 3e-4, 1e-6
    error_sum = 0.0
    for pk, qk in zip(p.tolist(), q.tolist()):
        e = pk - r * qk
        error_sum += e
        v += ki_h * e
        r += kp_h * e + v * h
    assert _loop(p, q, 0.3, -2.0, kp_h, ki_h, h) == (r, v, error_sum)


def swept_response(params, freq_hz, r0=0.2, amp=0.01, n=1000):
    """Gain [dB] and phase [deg] of the loop's ratio state against a ratio r0 + amp sin(2 pi f
    t), from consecutive windows of n samples that overlap by the moving mean's span - 1 (so
    the loop sees every sample once: frame period = the means per window), each state read
    at the centre of the window's last mean."""
    from drake_lvdt.demod.frame import track_frame

    span = int(round(0.5 / (FC / FS)))
    period = (n - span + 1) / FS
    settle = 18.0 / params.natural_rad_s
    frames = int(math.ceil((settle + 4.0 / freq_hz) / period))
    state = params.initial_state(r0)
    ratio, times = [], []
    for k in range(frames):
        t = k * period + np.arange(n) / FS
        r = r0 + amp * np.sin(2 * math.pi * freq_hz * t)
        s = np.sin(2 * math.pi * FC * t)
        state, _ = track_frame(state, OFFSET + 700.0 * (1 + r) * s, OFFSET + 700.0 * (1 - r) * s,
                               SPEC, params, period)
        ratio.append(state[0])
        times.append((k + 1) * period + 0.5 * (span - 1) / FS)
    t, y = np.array(times), np.array(ratio)
    keep = t > settle
    w = 2 * math.pi * freq_hz
    basis = np.column_stack([np.sin(w * t[keep]), np.cos(w * t[keep]), np.ones(keep.sum())])
    (a, b, _), *_ = np.linalg.lstsq(basis, y[keep], rcond=None)
    h = complex(a, b) / amp
    return 20 * math.log10(abs(h)), math.degrees(math.atan2(h.imag, h.real)), span


def test_swept_bandwidth_and_damping_are_the_design():
    """The critically damped type-II loop K_p = 2 w_n, K_i = K_p^2 / 4 = w_n^2: closed loop
    (2 w_n s + w_n^2) / (s + w_n)^2, -3 dB at 2.4824 w_n = 2 pi bandwidth_hz, a +1.249 dB
    peak at w_n / sqrt(2) (damping 1; 0.5 would give +3.0 dB), times the half-cycle moving
    mean's sinc. Measured on a swept ratio at 5 frequencies: within 0.1 dB and 1 deg of it,
    the interpolated -3 dB point within 3 % of 200 Hz."""
    import cmath

    params = TrackingLoop()
    wn = params.natural_rad_s
    peak_hz = wn / math.sqrt(2) / (2 * math.pi)
    freqs = (peak_hz, 100.0, 150.0, 200.0, 250.0)
    gains = []
    for f in freqs:
        gain, phase, span = swept_response(params, f)
        s = 2j * math.pi * f
        x = math.pi * f * span / FS
        design = (2 * wn * s + wn ** 2) / (s + wn) ** 2 * math.sin(x) / x
        assert gain == pytest.approx(20 * math.log10(abs(design)), abs=0.1), f
        assert phase == pytest.approx(math.degrees(cmath.phase(design)), abs=1.0), f
        gains.append(gain)
    assert gains[0] == pytest.approx(1.249, abs=0.1)
    lo, hi = gains[2], gains[4]          # 150 and 250 Hz bracket -3 dB
    f3 = 150.0 * (250.0 / 150.0) ** ((lo + 3.0) / (lo - hi))
    assert f3 == pytest.approx(params.bandwidth_hz, rel=0.03)


def test_a_tracked_frame_is_valid_and_the_state_carries_its_rate():
    from drake_lvdt.demod.frame import track_frame

    frames = frames_for(lambda t: 1.0 + 2.0 * t, 6)
    state = TrackingLoop().initial_state(0.1)
    for a, b in frames:
        state, res = track_frame(state, a, b, SPEC, TrackingLoop(), T)
        assert res.valid is True
    # ratio rate: 2 in/s of rod is 2 / 5 * 0.5 = 0.2 per second
    assert state[1] == pytest.approx(0.2, rel=0.05)
