"""The closed loop: calibration band, both dissertation demodulators close it, determinism,
integrator convergence, and bad input refused before any simulation."""

import dataclasses

import numpy as np
import pytest

from drake_lvdt.control.command import CommandProfile
from drake_lvdt.loop import ACCURACY, LoopConfig, build_loop, make_simulator, simulate
from drake_lvdt.sensor.frame_front_end import FaultParams


def test_ideal_sensor_step_in_calibration_band():
    # Issue 3: settles (1 %) in 0.60-0.75 s, < 0.5 % overshoot, steady-state error near 0.1 %
    # (dissertation: 651 ms, 0.12 %, no overshoot).
    m = simulate(LoopConfig(sensor="ideal")).step_metrics()
    assert 0.60 <= m.settling_time_s <= 0.75
    assert m.overshoot_pct < 0.5
    assert 0.05 <= abs(m.steady_state_error_pct) <= 0.2


def test_integrator_accuracy_is_converged():
    # The loop's default accuracy (loop.ACCURACY) against 1e-7: same surface angle to 1e-4 deg
    # (the printed steady-state error has 0.001 % of 30 deg = 3e-4 deg).
    def surface(acc):
        cfg = LoopConfig(sensor="ideal", duration_s=1.0)
        diagram, logs = build_loop(cfg)
        sim = make_simulator(cfg, diagram)
        sim.get_mutable_integrator().set_target_accuracy(acc)
        sim.AdvanceTo(cfg.duration_s)
        return logs.read(sim.get_context())["surface"][1][0]
    assert np.max(np.abs(surface(ACCURACY) - surface(1e-7))) < 1e-4


@pytest.mark.parametrize("algorithm", ["peak_detector", "oversampling_averaging"])
def test_dissertation_demodulators_close_the_loop(algorithm):
    # Table 4.5: both algorithms position the surface within the 1 % requirement.
    m = simulate(LoopConfig(algorithm=algorithm)).step_metrics()
    assert abs(m.steady_state_error_pct) < 1.0
    assert m.settling_time_s is not None and m.settling_time_s < 1.0


def test_same_seed_same_numbers_other_seed_differs():
    cfg = LoopConfig(algorithm="synchronous", noise_vrms=0.238, duration_s=0.4)
    a, b = simulate(cfg), simulate(cfg)
    c = simulate(dataclasses.replace(cfg, seed=1))
    np.testing.assert_array_equal(a.surface_deg, b.surface_deg)
    assert np.max(np.abs(a.measured_rod_in - c.measured_rod_in)) > 1e-4


def test_short_to_ground_drives_hardover():
    # Appendix A: channel A shorted at 0.75 s -> ratio ~ -1 -> surface to the +33.29 deg stop.
    r = simulate(LoopConfig(fault=FaultParams("short_to_ground", "a", 0.75), duration_s=1.5))
    assert r.surface_deg[-1] > 33.0
    assert r.measured_rod_in[-1] < -9.0


@pytest.mark.parametrize("kwargs, name", [
    (dict(noise_vrms=-0.1), "noise_vrms"), (dict(decimation=0), "decimation"),
    (dict(sensor="laser"), "sensor"), (dict(duration_s=0.1), "duration_s"),
    (dict(algorithm="fft"), "algorithm"), (dict(adc_sample_rate_hz=5e6), "adc_sample_rate_hz")])
def test_bad_input_names_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        LoopConfig(**kwargs)
