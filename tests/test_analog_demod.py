"""Analog demodulators (``demod.analog``) against closed forms, a continuous integration of the
same circuit, and the phasor solution of the chain."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drake_lvdt.config_io import configure
from drake_lvdt.demod import DEMODULATORS, is_analog
from drake_lvdt.demod.analog import FullWave, HalfWaveRc, SynchronousAnalog, stage
from drake_lvdt.demod.frame import demodulate_frames
from drake_lvdt.open_loop import chain_codes
from drake_lvdt.validation import ParameterError

FC, H, A = 3000.0, 1e-6, 2.0
W = 2 * math.pi * FC


def settled(params, phase=0.0, v_phase=0.0, frames=12, n=2000):
    """Outputs of the last frame of a steady carrier A sin(w t + v_phase) on both channels."""
    state = np.zeros(2 * params.poles)
    for k in range(frames):
        t = k * n * H + H * np.arange(n)
        v = np.vstack([A * np.sin(W * t + v_phase)] * 2)
        out, state = stage(params, v, k * n * H, H, FC, state, phase)
    return t, out[0]


def harmonic(t, y, f):
    """Amplitude of y's component at f (whole periods: 2000 samples = 6 periods of 3 kHz)."""
    return 2 * abs(np.mean(y * np.exp(-2j * math.pi * f * t)))


def cascade_gain(params, f):
    fp = params.pole_hz(FC)
    return 1 / (1 + (f / fp) ** 2) ** (params.poles / 2)


@pytest.mark.parametrize("params, mean, ripple_f, ripple", [
    (FullWave(), 2 * A / math.pi, 2 * FC, 2 / 3 * 2 * A / math.pi),     # |sin| series
    (HalfWaveRc(), A / math.pi, FC, A / 2),                             # max(sin, 0) series
])
def test_mean_and_ripple_are_the_rectified_sines_series(params, mean, ripple_f, ripple):
    t, y = settled(params)
    g = params.output_gain
    assert np.mean(y) == pytest.approx(g * mean, rel=1e-4)
    assert harmonic(t, y, ripple_f) == pytest.approx(g * ripple * cascade_gain(
        params, ripple_f), rel=0.02)


def test_pole_placement_gives_the_bandwidth():
    p = FullWave()                        # two poles, -3 dB at a tenth of the carrier
    assert cascade_gain(p, 0.1 * FC) == pytest.approx(1 / math.sqrt(2), rel=1e-12)
    assert p.pole_hz(FC) == pytest.approx(466.1, abs=0.1)


@pytest.mark.parametrize("error_deg", [0.0, 10.0, 30.0])
def test_synchronous_switch_scales_by_the_cosine_of_the_phase_error(error_deg):
    p = SynchronousAnalog()
    _, y = settled(p, phase=0.3, v_phase=0.3 + math.radians(error_deg))
    expected = p.output_gain * 2 * A / math.pi * math.cos(math.radians(error_deg))
    assert np.mean(y) == pytest.approx(expected, rel=1e-3)


def test_stage_matches_a_continuous_integration_of_the_same_circuit():
    """Full-wave rectifier and two poles integrated by an adaptive solver with the continuous
    |A sin| input: the 1 us hold of the stage is a 0.5 us delay, far below the filter's."""
    p = FullWave()
    wp = 2 * math.pi * p.pole_hz(FC)

    def rhs(t, z):
        return [wp * (abs(A * math.sin(W * t)) - z[0]), wp * (z[0] - z[1])]

    n = 4000
    t = H * np.arange(n)
    ref = solve_ivp(rhs, (0, t[-1]), [0.0, 0.0], t_eval=t, rtol=1e-9, atol=1e-12,
                    max_step=2e-6).y[1] * p.output_gain
    out, _ = stage(p, np.vstack([A * np.sin(W * t)] * 2), 0.0, H, FC, np.zeros(4))
    assert np.max(np.abs(out[0] - ref)) < 2e-3 * np.max(ref)


def test_half_wave_reads_the_filter_dc_as_the_phasor_solution_predicts():
    """The converter's input current leaves a DC part d at the filter output; the half-wave
    mean is A/pi + d/2 per channel (the full wave's 2A/pi is unaffected to first order), so
    the ratio is (A - B) / (A + B + pi d): a closed-form error of the position."""
    acq = configure(acquisition__demod="half_wave_rc").acquisition
    x = 4.0
    ss = acq.transient_filter.steady_state(x / acq.lvdt.stroke_in, "converter", acq.lvdt,
                                           acq.range_converter)
    amp = np.abs(ss.filter_output_v)
    d = float(ss.filter_output_dc_v[0])
    r_full = (amp[0] - amp[1]) / (amp[0] + amp[1])
    r_half = (amp[0] - amp[1]) / (amp[0] + amp[1] + math.pi * d)
    predicted = (r_half - r_full) / acq.full_scale_ratio * acq.lvdt.stroke_in
    est = {}
    for name in ("half_wave_rc", "full_wave"):
        own = configure(acquisition__demod=name).acquisition
        codes, _ = chain_codes(own, x, 4)
        est[name] = np.mean(demodulate_frames(codes, own.frame_spec(), own.demod,
                                              own.frame_period_s, x)[1:])
    assert est["half_wave_rc"] - est["full_wave"] == pytest.approx(predicted, abs=1e-3)
    assert abs(est["full_wave"] - x) < 0.01       # 0.2 % of full scale


def test_registry_and_refusals():
    assert {"half_wave_rc", "full_wave", "synchronous_analog"} <= set(DEMODULATORS.names())
    assert is_analog("full_wave") and not is_analog("synchronous")
    with pytest.raises(ParameterError, match="analog_demodulator"):
        configure(acquisition__demod="full_wave", acquisition__front_end="continuous")
    with pytest.raises(ParameterError, match="monitors"):
        configure(acquisition__demod="full_wave", acquisition__monitors="MonitorParams")


@pytest.mark.parametrize("bandwidth_hz", [None, 1000.0])
def test_the_configured_bandwidth_reaches_the_small_signal_model(bandwidth_hz):
    """``--set acquisition.demod.bandwidth_hz=...`` moves the sensor model of ``analyze``:
    for the plant x' = u (ZOH input u), the reading is the mean over 60 instants
    tau_i = (i + 1/2) T_w / 60 of x_k + max(tau_i - d, 0) u_k, d = n / (2 pi f_p), f_p = BW /
    sqrt(2^(1/n) - 1): by hand, BW 300 Hz (a tenth of the carrier), d = 0.683 ms, D_m =
    111.4 us; BW 1000 Hz, d = 0.205 ms, D_m = 412.6 us (the window T_w = 1.2 ms)."""
    from drake_lvdt.studies.frequency_analysis import linear_models
    from drake_lvdt.config_io import update

    paths = {"acquisition.demod": "full_wave"}
    if bandwidth_hz is not None:
        paths["acquisition.demod.bandwidth_hz"] = bandwidth_hz
    cfg = update(configure(), paths)
    sensor = linear_models(cfg)[1]["acquisition"].sensor
    a, b, c, d = np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1))
    _, dm = sensor.measurement(a, b, c, d)
    expected_us = {None: 111.4, 1000.0: 412.6}[bandwidth_hz]
    assert float(np.ravel(dm)[0]) * 1e6 == pytest.approx(expected_us, abs=0.1)
