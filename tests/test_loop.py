"""The closed loop: calibration band, both dissertation demodulators close it, determinism,
integrator convergence, the Drake conventions (default context, exported ports, an external
command), and bad input refused before any simulation."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource

from drake_lvdt.config import LoopConfig, SimulationConfig
from drake_lvdt.config_io import configure, update
from drake_lvdt.control.command import CommandSamples, ExternalCommand
from drake_lvdt.loop import OUTPUT_PORTS, build_loop, make_simulator, simulate
from drake_lvdt.sensor.faults import FaultParams

IDEAL = LoopConfig(acquisition=None)

loop = configure


def test_ideal_sensor_step_in_calibration_band():
    # Settles (1 %) in 0.60-0.75 s, < 0.5 % overshoot, steady-state error near 0.1 %
    # (dissertation: 651 ms, 0.12 %, no overshoot).
    m = simulate(IDEAL).step_metrics()
    assert m.settled
    assert 0.60 <= m.settling_time_s <= 0.75
    assert m.overshoot_pct < 0.5
    assert 0.05 <= abs(m.steady_state_error_pct) <= 0.2


def test_integrator_accuracy_is_converged():
    # The loop's default accuracy (SimulationConfig.accuracy) against 1e-7: same surface
    # angle to 1e-4 deg (the printed steady-state error has 0.001 % of 30 deg = 3e-4 deg).
    def surface(acc):
        cfg = dataclasses.replace(IDEAL, simulation=SimulationConfig(duration_s=1.0,
                                                                     accuracy=acc))
        built = build_loop(cfg)
        sim = make_simulator(built)
        sim.AdvanceTo(1.0)
        return built.log.read(sim.get_context())["surface"][1][0]
    assert np.max(np.abs(surface(SimulationConfig().accuracy) - surface(1e-7))) < 1e-4


@pytest.mark.parametrize("algorithm", ["peak_detector", "oversampling_averaging"])
def test_dissertation_demodulators_close_the_loop(algorithm):
    # Table 4.5: both algorithms position the surface within the 1 % requirement.
    m = simulate(loop(acquisition__demod=algorithm)).step_metrics()
    assert abs(m.steady_state_error_pct) < 1.0
    assert m.settling_time_s is not None and m.settling_time_s < 1.0


def test_same_seed_same_numbers_other_seed_differs():
    cfg = loop(acquisition__demod="synchronous", acquisition__noise__rms_v=0.238,
               simulation__duration_s=0.4)
    a, b = simulate(cfg), simulate(cfg)
    c = simulate(update(cfg, {"simulation.seed": 1}))
    np.testing.assert_array_equal(a.surface_deg, b.surface_deg)
    assert np.max(np.abs(a.measured_rod_in - c.measured_rod_in)) > 1e-4


def test_short_to_ground_drives_hardover():
    # Appendix A: channel A shorted at 0.75 s -> ratio ~ -1 -> surface to the +33.29 deg stop.
    r = simulate(loop(acquisition__fault=FaultParams("short_to_ground", "a", 0.75),
                      simulation__duration_s=1.5))
    assert r.surface_deg[-1] > 33.0
    assert r.measured_rod_in[-1] < -9.0


@pytest.mark.parametrize("path, value, message", [
    ("acquisition.noise.rms_v", -0.1, "acquisition.noise.rms_v = -0.1 Vrms is invalid: must "
                                      "be >= 0"),
    ("acquisition.demod.decimation", 0, "acquisition.demod.decimation = 0 is invalid: must be "
                                        "an integer >= 1"),
    ("acquisition.demod", "fft", "acquisition.demod = 'fft' is unknown: choose one of "
                                 "'peak_detector'"),
    ("simulation.duration_s", 0.1, "simulation.duration_s = 0.1 s is invalid: must be longer "
                                   "than the command's start"),
    ("acquisition.adc.sample_rate_hz", 5e6, "acquisition.adc.0.sample_rate_hz = 5000000.0 Hz "
                                            "is outside the valid range"),
    ("acquisition.adc.1.sample_rate_hz", 5e5, "acquisition.adc.1.sample_rate_hz = 500000.0 Hz is "
                                              "invalid: both converters share one clock"),
    ("acquisition.lvdt.excitation_hz", 6e5, "acquisition.lvdt.excitation_hz = 600000.0 Hz is "
                                            "invalid: the carrier must be below the ADC's "
                                            "Nyquist"),
    ("acquisition.lvdt.coil", 1.0, "acquisition.lvdt.coil = 1.0 is not a parameter"),
    ("controller.period_s", 3e-3, "controller.period_s = 0.003 s is invalid: the controller "
                                  "runs once per ADC frame"),
    ("controller.period_s", 1.0 / 3000.0, "whole number of microseconds"),
    ("simulation.seed", True, "simulation.seed = True is not a number: must be an integer >= 0"),
])
def test_bad_input_names_the_parameter(path, value, message):
    with pytest.raises(ValueError, match=message):
        update(LoopConfig(), {path: value})


def test_the_default_context_is_the_rest_state():
    # A plain Simulator on the diagram, default context, gives what simulate() gives.
    cfg = dataclasses.replace(IDEAL, simulation=SimulationConfig(duration_s=0.5))
    ref = simulate(cfg)
    built = build_loop(cfg)
    sim = make_simulator(built)                  # only the integrator settings differ
    plain = Simulator(built.diagram)
    from pydrake.systems.analysis import ApplySimulatorConfig
    from drake_lvdt.loop import simulator_config
    ApplySimulatorConfig(simulator_config(cfg), plain)
    plain.AdvanceTo(0.5)
    got = built.log.read(plain.get_context())["surface"][1][0]
    np.testing.assert_array_equal(got, ref.surface_deg)
    del sim


def test_exported_ports_and_their_values():
    built = build_loop(IDEAL)
    d = built.diagram
    names = [d.get_output_port(k).get_name() for k in range(d.num_output_ports())]
    assert names == list(OUTPUT_PORTS)
    assert d.num_input_ports() == 0
    sim = make_simulator(built)
    sim.AdvanceTo(1.0)
    ctx = sim.get_context()
    rod = d.GetOutputPort("rod_position").Eval(ctx)[0]
    assert d.GetOutputPort("measured_rod_position").Eval(ctx)[0] == rod   # ideal sensor
    from drake_lvdt.actuator.kinematics import surface_deg_from_rod_in
    assert d.GetOutputPort("surface_angle").Eval(ctx)[0] == pytest.approx(
        surface_deg_from_rod_in(rod), abs=1e-12)
    assert abs(d.GetOutputPort("servo_current").Eval(ctx)[0]) <= 10.0


def test_external_command_port_reproduces_the_internal_profile():
    # The loop with ExternalCommand takes the surface command from its input port; fed the
    # internal profile (the 500 Hz samples, held as the internal source holds them), it must
    # give the same surface trajectory as the loop's own command.
    cfg = dataclasses.replace(IDEAL, simulation=SimulationConfig(duration_s=0.8))
    ref = simulate(cfg)
    samples = CommandSamples(cfg.command, 2e-3, cfg.actuator.kinematics, 0.8)
    t, half = samples.times_s, 1e-3
    from pydrake.trajectories import PiecewisePolynomial
    breaks = np.concatenate([[0.0], t[1:] - half, [t[-1] + 2e-3]])
    values = np.concatenate([[0.0], samples.surface_deg[:-1], samples.surface_deg[-2:-1]])
    ext = build_loop(dataclasses.replace(cfg, command=ExternalCommand()))
    builder = DiagramBuilder()
    loop_sys = builder.AddSystem(ext.diagram)
    src = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        breaks, values[None, :])))
    builder.Connect(src.get_output_port(), loop_sys.GetInputPort("surface_command"))
    log = LogVectorOutput(loop_sys.GetOutputPort("surface_angle"), builder, 2e-3)
    sim = Simulator(builder.Build())
    from pydrake.systems.analysis import ApplySimulatorConfig
    from drake_lvdt.loop import simulator_config
    ApplySimulatorConfig(simulator_config(cfg), sim)
    sim.AdvanceTo(0.8)
    got = log.FindLog(sim.get_context())
    on_grid = np.searchsorted(ref.t, got.sample_times())
    np.testing.assert_allclose(got.data()[0], ref.surface_deg[on_grid], rtol=0, atol=2e-3)
    with pytest.raises(ValueError, match="command = 'external' needs an input"):
        simulate(dataclasses.replace(cfg, command=ExternalCommand()))


def test_loop_log_grid_matches_a_periodic_logger():
    # LoopLog logs the rod at every step (Hermite-interpolated onto the 1 ms grid) and the held
    # signals every 2 ms (the first log at or after each grid time). Against Drake's own 1 ms
    # periodic loggers on the same ports of the same diagram: held signals identical, rod
    # within 1e-6 in.
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from drake_lvdt.actuator.servo_actuator import add_servo_actuator
    from drake_lvdt.actuator.kinematics import rod_in_from_surface_deg
    from drake_lvdt.control.command import SurfaceCommand, command_deg
    from drake_lvdt.control.pid import DiscretePid
    from drake_lvdt.loop import LoopLog

    cfg = dataclasses.replace(IDEAL, simulation=SimulationConfig(duration_s=0.6))
    b = DiagramBuilder()
    cmd = b.AddSystem(SurfaceCommand(cfg.command, end_s=0.6))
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
    sim = Simulator(b.Build())                   # the default context: at rest
    sim.AdvanceTo(0.6)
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
    # The default loop (closed-form first stage, C++ PID and command, loop log) against
    # the plain formulation (7-state continuous actuator): same step metrics at their printed
    # precision (settling to the ms, errors to 0.001 %), surface within 1e-3 deg, for the ideal
    # sensor and for the acquisition chain with noise and the non-ideal quantizer.
    for cfg in (IDEAL, loop(acquisition__noise__rms_v=0.238, acquisition__demod__decimation=2)):
        fast = simulate(cfg)
        plain = simulate(update(cfg, {"first_stage": "continuous"}))
        mf, mp = fast.step_metrics(), plain.step_metrics()
        assert round(mf.settling_time_s, 3) == round(mp.settling_time_s, 3)
        assert round(mf.steady_state_error_pct, 3) == round(mp.steady_state_error_pct, 3)
        assert abs(mf.overshoot_pct - mp.overshoot_pct) < 1e-3
        assert np.max(np.abs(fast.surface_deg - plain.surface_deg)) < 1e-3
        assert plain.steps > 2 * fast.steps        # what it saves


def test_held_signals_are_logged_at_every_control_instant():
    # With the ideal sensor the controller may run at another period (whole microseconds):
    # at 3 ms the held current changes every 3 ms, and the log holds it between (by hand:
    # the grid point 1 ms after an update shows that update's value).
    cfg = update(IDEAL, {"controller.period_s": 3e-3, "simulation.duration_s": 0.4})
    r = simulate(cfg)
    k = np.round(r.t / 1e-3).astype(int)
    changes = np.flatnonzero(np.diff(r.servo_current_ma) != 0.0) + 1
    assert np.all((k[changes] - 1) % 3 == 0)          # values change just after t = 3j ms


def test_step_metrics_report_the_sensors_own_error():
    # Ideal sensor: the measurement is the rod, exactly. Acquisition chain without injected
    # noise: at rest the error is the demodulator's static bias, dominated by eq. 4.9's
    # r_max = 0.5 against the modelled LVDT's 0.50070: the sensor reads 0.14 % high (so the
    # loop holds the surface 0.14 % short), about +0.0014 x 3.40 in = +0.0048 in at 30 deg.
    ideal = simulate(LoopConfig(acquisition=None)).step_metrics()
    assert ideal.sensor_error_mean_in == 0.0 and ideal.sensor_error_std_in == 0.0
    run = simulate(LoopConfig())
    acq = run.step_metrics()
    assert acq.sensor_error_mean_in == pytest.approx(0.0014 * 3.40, abs=0.002)
    assert acq.sensor_error_std_in < 1e-3
    # Second formulation: the open-loop chain with the rod held at the loop's final position
    # (``open_loop.estimates_at_rest``, no simulation) reads the same error, to within the
    # ADC's internal noise: 4.3e-5 in rms per frame, so 50 frames against the loop's last
    # 150 (FINAL_WINDOW_S) give a standard error of 7e-6 in; the bound is 3e-5 in (0.6 % of
    # the error).
    from drake_lvdt.open_loop import estimates_at_rest

    from drake_lvdt.metrics import FINAL_WINDOW_S

    rod = float(np.mean(run.rod_in[run.t >= run.t[-1] - FINAL_WINDOW_S]))
    chain = LoopConfig().acquisition
    held = estimates_at_rest(chain, [rod], 50, [0], {"oversampling_averaging": chain.demod})
    assert acq.sensor_error_mean_in == pytest.approx(
        float(np.mean(held["oversampling_averaging"])) - rod, abs=3e-5)
