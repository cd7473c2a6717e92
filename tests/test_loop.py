"""The closed loop: calibration band, both dissertation demodulators close it, determinism,
integrator convergence, and bad input refused before any simulation."""

import dataclasses

import numpy as np
import pytest

from drake_lvdt.control.pid import PidParams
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


def test_loop_log_grid_matches_a_periodic_logger():
    # LoopLog logs the rod at every step (Hermite-interpolated onto the 1 ms grid) and the held
    # signals every 2 ms (the first log at or after each grid time). Against Drake's own 1 ms
    # periodic loggers on the same ports of the same diagram: held signals identical, rod
    # within 1e-6 in.
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from drake_lvdt.actuator.servo_actuator import add_servo_actuator, set_initial_state
    from drake_lvdt.actuator.kinematics import rod_in_from_surface_deg
    from drake_lvdt.control.command import SurfaceCommand, command_deg
    from drake_lvdt.control.pid import DiscretePid
    from drake_lvdt.loop import LoopLog

    cfg = LoopConfig(sensor="ideal", duration_s=0.6)
    b = DiagramBuilder()
    cmd = b.AddSystem(SurfaceCommand(cfg.command, end_s=cfg.duration_s))
    pid = b.AddSystem(DiscretePid())
    act = add_servo_actuator(b, cfg.actuator, "exact")
    b.Connect(cmd.GetOutputPort("rod_position_command"), pid.GetInputPort("rod_position_command"))
    b.Connect(act["rod_position"], pid.GetInputPort("measured_rod_position"))
    b.Connect(pid.GetOutputPort("servo_current"), act["servo_current"])
    held = {"current": pid.GetOutputPort("servo_current")}
    log = LoopLog(b, cmd, held, act["mechanical_outputs"], 2e-3, 1e-3, cfg.actuator.kinematics,
                  measured_is_rod=True)
    periodic = {name: LogVectorOutput(port, b, 1e-3) for name, port in
                [("current", held["current"]), ("rod", act["rod_position"])]}
    pid_reads = LogVectorOutput(cmd.GetOutputPort("rod_position_command"), b, 2e-3)
    sim = Simulator(b.Build())
    hydraulics = sim.get_system().GetSubsystemByName("hydraulics")
    set_initial_state(hydraulics.GetMyMutableContextFromRoot(sim.get_mutable_context()),
                      cfg.actuator)
    sim.AdvanceTo(cfg.duration_s)
    ctx = sim.get_context()
    got = log.read(ctx)
    for name, sink in periodic.items():
        ref = sink.FindLog(ctx)
        np.testing.assert_allclose(got[name][0], ref.sample_times(), rtol=0, atol=1e-12)
        tol = 1e-6 if name == "rod" else 0.0
        np.testing.assert_allclose(got[name][1], ref.data(), rtol=0, atol=tol, err_msg=name)
    # The command: by hand, a reader at tau sees the 500 Hz sample of the last t_k < tau ...
    grid, logged = got["command"][0], got["command"][1][0]
    k = np.ceil(grid / 2e-3 - 1e-9).astype(int) - 1
    hand = [command_deg(2e-3 * j, cfg.command) if j >= 0 else 0.0 for j in k]
    np.testing.assert_array_equal(logged, hand)
    # ... which is what the PID read at its updates (every other grid point).
    reads = pid_reads.FindLog(ctx)
    np.testing.assert_allclose(reads.data()[0], rod_in_from_surface_deg(
        logged[::2][:reads.data().shape[1]], cfg.actuator.kinematics), rtol=0, atol=1e-12)


def test_fast_formulation_matches_the_plain_one():
    # Issue 5: the default loop (closed-form first stage, C++ PID and command, loop log) against
    # the plain formulation (7-state continuous actuator): same step metrics at their printed
    # precision (settling to the ms, errors to 0.001 %), surface within 1e-3 deg, for the ideal
    # sensor and for the acquisition chain with noise and the non-ideal quantizer.
    for cfg in (LoopConfig(sensor="ideal"),
                LoopConfig(noise_vrms=0.238, decimation=2)):
        fast = simulate(cfg)
        plain = simulate(dataclasses.replace(cfg, first_stage="continuous"))
        mf, mp = fast.step_metrics(), plain.step_metrics()
        assert round(mf.settling_time_s, 3) == round(mp.settling_time_s, 3)
        assert round(mf.steady_state_error_pct, 3) == round(mp.steady_state_error_pct, 3)
        assert abs(mf.overshoot_pct - mp.overshoot_pct) < 1e-3
        assert np.max(np.abs(fast.surface_deg - plain.surface_deg)) < 1e-3
        assert plain.steps > 2 * fast.steps        # what it saves


def test_held_signals_are_logged_at_every_control_instant():
    # The held-signal logger runs at the gcd of the PID and frame periods (by hand: 3 ms and
    # 2 ms -> 1 ms; the ideal sensor has no frames), and a PID period off the loop's 1 us
    # time base is refused by name.
    from drake_lvdt.loop import control_instants_period_s

    assert control_instants_period_s(LoopConfig(sensor="ideal")) == pytest.approx(2e-3)
    slow = PidParams(period_s=3e-3)
    assert control_instants_period_s(LoopConfig(sensor="ideal", pid=slow)) == pytest.approx(3e-3)
    assert control_instants_period_s(LoopConfig(pid=slow)) == pytest.approx(1e-3)
    with pytest.raises(ValueError, match="pid.period_s"):
        LoopConfig(pid=PidParams(period_s=1.0 / 3000.0))
