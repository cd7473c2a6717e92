"""The robustness study's parts: the sampling instant, the transducers, the disk margin, the
modal open loop against the state-space one, the dynamic stiffness against a closed form,
the structured laws against their matrices, the uncertainty set, the supply pressure with the
same valve, the degraded mode in the hybrid loop."""

import dataclasses
import math

import numpy as np
import pytest

from drake_lvdt.actuator.aero import CONDITIONS
from drake_lvdt.actuator.kinematics import moment_arm_in
from drake_lvdt.actuator.params import ActuatorParams, SupplyRipple
from drake_lvdt.analysis.linearize import linearize_actuator
from drake_lvdt.analysis.sampled_data import (LoopIo, ModalLoop, SensorModel,
                                              acquisition_sensor, build_sampled_loop,
                                              controller_law, disk_margin, dynamic_stiffness,
                                              frequency_grid, loop_io, sampled_rows)
from drake_lvdt.config import AcquisitionConfig
from drake_lvdt.control import CONTROLLERS
from drake_lvdt.control.pid import PidParams
from drake_lvdt.control.servo_law import (PositionPath, PressureFeedbackPath, compose_law,
                                          digital_pressure_part)
from drake_lvdt.control.supervised import StructuredLaw
from drake_lvdt.numerics.lti import frequency_response
from drake_lvdt.sensor.pressure_transducer import (PressureTransducerParams, analog_model,
                                                   quantize, readings_valid, sample_readings)
from drake_lvdt.studies import uncertainty
from drake_lvdt.validation import ParameterError

T = 0.002


@pytest.fixture(scope="module")
def ground_plant():
    return linearize_actuator(dataclasses.replace(ActuatorParams(),
                                                  condition=CONDITIONS["ground"]), 30.0)


# --- the sampling instant ------------------------------------------------------------------------

@pytest.mark.parametrize("delay", [0.0, 0.4e-3, 1.3e-3])
def test_delayed_sample_of_an_integrator_is_the_closed_form(delay):
    # x' = u held over T: x_k = x_(k-1) + T u_(k-1); read at t_k - d: x_(k-1) + (T - d) u_(k-1),
    # so G_d(z) = T / (z (z - 1)) + (T - d) / z (and T / (z - 1) at d = 0).
    a, b, c = np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1))
    cw, dw, extra = sampled_rows(a, b, c, T, delay)
    f = np.array([0.7, 13.0, 90.0])
    z = np.exp(2j * np.pi * f * T)
    got = frequency_response(np.ones((1, 1)), T * np.ones((1, 1)), cw, dw, f, T) * z ** -extra
    want = T / (z - 1.0) if delay == 0.0 else T / (z * (z - 1.0)) + (T - delay) / z
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_computation_delay_costs_360_f_d_at_low_frequency(ground_plant):
    # Well below the sampling rate the delay is a pure delay: phase -360 f d.
    law = controller_law(PidParams())
    f = np.array([0.5, 2.0])
    ideal = SensorModel("ideal")
    l0 = ModalLoop(ground_plant, ideal, LoopIo(), T).open_loop(law, f)
    l1 = ModalLoop(ground_plant, ideal, LoopIo(computation_delay_s=1e-3), T).open_loop(law, f)
    np.testing.assert_allclose(np.degrees(np.angle(l1 / l0)), -360.0 * f * 1e-3, atol=0.02)
    assert np.all(np.abs(np.abs(l1 / l0) - 1.0) < 1e-3)


def test_a_delay_of_a_whole_period_is_refused(ground_plant):
    with pytest.raises(ParameterError, match="computation_delay_s"):
        build_sampled_loop(ground_plant, PidParams(), SensorModel("ideal"),
                           LoopIo(computation_delay_s=T))


# --- transducers --------------------------------------------------------------------------

def _response(sys, f):
    a, b, c, d = sys
    s = 2j * np.pi * f
    return (c @ np.linalg.solve(s * np.eye(a.shape[0]) - a, b) + d)[0, 0]


def test_transducer_and_anti_alias_phases_at_their_corners():
    p = PressureTransducerParams(bandwidth_hz=2000.0, anti_alias_hz=None)
    assert math.degrees(np.angle(_response(analog_model(p), 2000.0))) == pytest.approx(-45.0)
    # first order at 300 Hz with the 2 kHz pole: -45 - atan(300 / 2000)
    p1 = PressureTransducerParams(anti_alias_hz=300.0, anti_alias_order=1)
    assert math.degrees(np.angle(_response(analog_model(p1), 300.0))) == pytest.approx(
        -45.0 - math.degrees(math.atan(0.15)))
    # second-order Butterworth: -90 deg and 1/sqrt(2) at its cutoff (2 kHz pole aside)
    p2 = PressureTransducerParams(bandwidth_hz=1e6, anti_alias_hz=250.0, anti_alias_order=2)
    h = _response(analog_model(p2), 250.0)
    assert math.degrees(np.angle(h)) == pytest.approx(-90.0, abs=0.03)
    assert abs(h) == pytest.approx(1 / math.sqrt(2), rel=1e-3)
    assert abs(_response(analog_model(dataclasses.replace(p2, gain=1.3)), 1.0)) == \
        pytest.approx(1.3, rel=1e-6)


def test_adc_codes_span_and_noise_are_reproducible():
    p = PressureTransducerParams()
    assert p.lsb_psi == pytest.approx(1.25 * 5000.0 / 4095.0)
    assert quantize(np.array([-1e4, 1e5]), p).tolist() == [-625.0, 5625.0]
    assert abs(quantize(1575.3, p) - 1575.3) <= 0.5 * p.lsb_psi
    a = sample_readings([10.0, -10.0], 0.01, 5, p, 3, 1575.0)
    b = sample_readings([10.0, -10.0], 0.01, 5, p, 3, 1575.0)
    c = sample_readings([10.0, -10.0], 0.01, 6, p, 3, 1575.0)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_monitor_band_and_sum_check():
    p = PressureTransducerParams()
    assert readings_valid(2000.0, 1150.0, p, 3000.0, 150.0)
    assert not readings_valid(-625.0, 1575.0, p, 3000.0, 150.0)      # open: below the band
    assert not readings_valid(0.0, 1575.0, p, 3000.0, 150.0)         # stuck at zero: sum
    assert readings_valid(1075.0, 1075.0, p, 2000.0, 150.0)          # a 2000 psi supply
    failed = dataclasses.replace(p, failure_time_s=0.5, failure_channel=2)
    assert sample_readings([0, 0], 0.6, 1, dataclasses.replace(failed, noise_rms_psi=0.0), 0,
                           1575.0)[1] == -625.0


# --- margins -------------------------------------------------------------------------------

def test_disk_margin_of_a_known_loop_is_python_control_s():
    control = pytest.importorskip("control")
    loop = control.tf([0.5, 0.2], [1.0, -1.2, 0.4], 0.1)      # a stable discrete loop
    f = np.logspace(-3, math.log10(4.999), 4000)
    L = control.frequency_response(loop, 2 * np.pi * f).complex.ravel()
    alpha = control.disk_margins(loop, 2 * np.pi * f, skew=0.0)[0]
    assert disk_margin(L) == pytest.approx(float(np.min(alpha)), rel=1e-6)
    # and by hand: 1 / max |S - 1/2|
    assert disk_margin(L) == pytest.approx(1.0 / np.max(np.abs(1 / (1 + L) - 0.5)))


@pytest.mark.parametrize("name", ["pid_dpf", "pid_dpf_analog", "pid_dpf_digital",
                                  "pid_lowpass"])
@pytest.mark.parametrize("sensor", ["ideal", "full_wave", "synchronous"])
def test_modal_open_loop_is_the_state_space_one(ground_plant, name, sensor):
    c = CONTROLLERS.default(name)
    s = SensorModel("ideal") if sensor == "ideal" else acquisition_sensor(
        AcquisitionConfig(), sensor)
    io = dataclasses.replace(loop_io(c, ground_plant.trim.rod_in), computation_delay_s=0.7e-3)
    f = frequency_grid(T, points=300)
    state_space = build_sampled_loop(ground_plant, c, s, io)
    modal = ModalLoop(ground_plant, s, io, T)
    L = modal.open_loop(controller_law(c), f)
    np.testing.assert_allclose(L, state_space.L(f), rtol=0, atol=2e-5 * np.max(np.abs(L)))
    assert modal.stable(controller_law(c)) == state_space.is_stable()


def test_stiffness_without_control_is_the_oil_spring_against_the_inertia():
    # Zero gains: the valve stays at null; at 20 Hz on the ground (no hinge load) the surface
    # sees the trapped oil's spring through the arm against its inertia,
    # |H / theta| = K_oil r^2 - (J_s + m r^2) w^2 (the valve's and leakage's conductance,
    # corner ~5 rad/s, and the seal damping change it by < 0.2 %).
    p = dataclasses.replace(ActuatorParams(), condition=CONDITIONS["ground"])
    plant = linearize_actuator(p, 0.0)
    off = dataclasses.replace(CONTROLLERS.default("pid_lowpass"), position=PositionPath(
        pid=PidParams(kp_ma_per_in=0.0, ki=0.0, kd=0.0), integrator_band_in=None))
    loop = build_sampled_loop(plant, off, SensorModel("ideal"))
    r = moment_arm_in(0.0, p.kinematics)
    k_oil = p.bulk_modulus_psi * p.piston_area_in2 ** 2 * 2.0 / p.chamber_volume_in3
    w = 2 * math.pi * 20.0
    want = k_oil * r * r - (p.surface_inertia_lbf_in_s2 + p.piston_mass_lbf_s2_per_in * r * r) \
        * w * w
    assert dynamic_stiffness(loop, [20.0])[0] == pytest.approx(want, rel=4e-3)


@pytest.mark.parametrize("sensor", ["ideal", "oversampling_averaging"])
def test_integral_action_makes_the_static_stiffness_unbounded(sensor):
    # With an integrator in the law a constant hinge moment leaves no steady error: the
    # stiffness grows as 1/f below the integrator's corner (Ki / Kp ~ 0.5 Hz) and is
    # unbounded at DC, also when the law reads a delayed sample or the acquisition's window
    # (the moment acts between the samples those readings are made of).
    plant = linearize_actuator(ActuatorParams(), 0.0)
    s = SensorModel("ideal") if sensor == "ideal" else acquisition_sensor(AcquisitionConfig(),
                                                                          sensor)
    loop = build_sampled_loop(plant, CONTROLLERS.default("pid_dpf_analog"), s)
    k = dynamic_stiffness(loop, [0.0, 0.01, 0.1])
    assert k[0] > 1e15
    assert k[1] / k[2] == pytest.approx(10.0, rel=0.05)


def test_stiffness_of_the_envelope_pid_matches_the_independent_check():
    # An independent model (design notes): pid_tuned at sizing, 0 deg, 3.6e7 / 1.06e7 / 6.8e6
    # in lbf/rad at 1 / 5 / 10 Hz; the sampled loop with the acquisition chain's sensor model
    # within 3 % (with the ideal sensor 5 and 10 Hz are 6 and 14 % stiffer: less delay).
    plant = linearize_actuator(ActuatorParams(), 0.0)
    k = dynamic_stiffness(build_sampled_loop(plant, CONTROLLERS.default("pid_tuned"),
                                             acquisition_sensor(AcquisitionConfig())),
                          [1.0, 5.0, 10.0])
    np.testing.assert_allclose(k, [3.6e7, 1.06e7, 6.8e6], rtol=0.03)


# --- the structured laws --------------------------------------------------------------------

def test_composed_law_is_eq_3_45_plus_minus_k_f_on_the_pressure():
    from drake_lvdt.analysis.sampled_data import pid_transfer
    pid = PidParams(kd=0.095, ki=60.0, back_calculation_gain_per_s=0.0)
    path = PressureFeedbackPath(gain_ma_per_psi=0.003, highpass_hz=15.0, highpass_order=2,
                                lowpass_hz=80.0)
    law = compose_law(PositionPath(pid=pid), 10.0, digital_pressure_part(path, T))
    f = np.array([0.3, 7.0, 60.0])
    z = np.exp(2j * np.pi * f * T)
    a, b, c, d = law
    r = frequency_response(a, b[:, :1], c, d[:, :1], f, T)
    np.testing.assert_allclose(r, pid_transfer(pid, z), rtol=1e-10)
    p = frequency_response(a, b[:, 2:3], c, d[:, 2:3], f, T)
    s = 2.0 / T * (z - 1) / (z + 1)
    wh, wl = 2 * math.pi * 15.0, 2 * math.pi * 80.0
    want = -0.003 * s * s / (s * s + math.sqrt(2) * wh * s + wh * wh) * wl / (s + wl)
    np.testing.assert_allclose(p, want, rtol=1e-9)


def test_block_step_is_the_composed_law_while_its_gates_are_open():
    position = PositionPath(pid=PidParams(kd=0.2, ki=80.0, back_calculation_gain_per_s=0.0),
                            error_lowpass_hz=30.0, integrator_band_in=None)
    path = PressureFeedbackPath(gain_ma_per_psi=0.002, highpass_order=2, lowpass_hz=100.0)
    law = StructuredLaw(position, 10.0, path)
    a, b, c, d = compose_law(position, 10.0, digital_pressure_part(path, T))
    rng = np.random.default_rng(4)
    x, xs = np.zeros(law.state_size), np.zeros(a.shape[0])
    for _ in range(60):
        r, y, p = rng.normal(0, 0.05), rng.normal(0, 0.05), rng.normal(0, 200)
        x, u = law.step(x, r - y, p, True)
        v = np.array([r, y, p, 0.0])
        want = float((c @ xs + d @ v)[0])
        xs = a @ xs + b @ v
        assert u == pytest.approx(want, rel=1e-10, abs=1e-12)


def test_every_new_law_is_registered_with_its_io():
    for name in ("pid_dpf_analog", "pid_dpf_digital", "pid_lowpass"):
        c = CONTROLLERS.default(name)
        io = loop_io(c, 1.0)
        assert io.computation_delay_s == c.computation_delay_s
    assert loop_io(CONTROLLERS.default("pid_dpf_analog")).analog_law is not None
    assert loop_io(CONTROLLERS.default("pid_dpf")) == LoopIo()


def test_schedule_keeps_the_pressure_loop_gain_over_the_stroke():
    # K s(y) beta (1/V1 + 1/V2) is the same at every rod position with y_0 = V0 / A.
    p = ActuatorParams()
    path = PressureFeedbackPath(schedule_rod_in=p.chamber_volume_in3 / p.piston_area_in2)
    a, v0 = p.piston_area_in2, p.chamber_volume_in3
    gains = [path.schedule(y) * (1 / (v0 + a * y) + 1 / (v0 - a * y)) for y in (0, 1.5, 3.4)]
    np.testing.assert_allclose(gains, gains[0], rtol=1e-12)


# --- the uncertainty set and the supply ------------------------------------------------------

def test_the_uncertainty_table_loads_and_has_a_source_per_row():
    u = uncertainty.load()
    assert set(u.names) == set(uncertainty.PARAMETERS)
    assert all(r.source for r in u.ranges)
    assert u.range("computation_delay_s").high >= 1e-3
    assert u.range("bulk_modulus_psi").low <= 1e5 and u.range("bulk_modulus_psi").high >= 2.5e5
    assert len(u.corners(u.linear_names())) == 2 ** 6


def test_a_bad_uncertainty_row_is_refused(tmp_path):
    text = uncertainty.DEFAULT_FILE.read_text().replace(
        "bulk_modulus_psi,100000,250000,150000", "bulk_modulus_psi,300000,250000,150000")
    bad = tmp_path / "u.csv"
    bad.write_text(text)
    with pytest.raises(ParameterError, match="bulk_modulus_psi"):
        uncertainty.load(bad)
    bad.write_text(text.replace("bulk_modulus_psi,300000", "bulk_modulus,100000"))
    with pytest.raises(ParameterError, match="not a parameter"):
        uncertainty.load(bad)


def test_another_supply_pressure_keeps_the_same_valve():
    p = ActuatorParams()
    q = dataclasses.replace(p, supply_pressure_psi=2000.0)
    assert q.orifice_coefficient == p.orifice_coefficient
    assert q.null_clearance_in == p.null_clearance_in
    # turbulent orifices: flow ~ sqrt(Ps - Pr); pressure gain ~ (Ps - Pr) / Ps of the same lands
    assert q.operating_rated_flow_gpm == pytest.approx(4.0 * math.sqrt(1850 / 2850), rel=1e-12)
    assert q.operating_rated_flow_gpm == pytest.approx(3.2228, abs=1e-4)
    assert q.operating_null_pressure_gain_ratio == pytest.approx(0.6816, abs=1e-4)
    assert p.operating_rated_flow_gpm == pytest.approx(4.0, rel=1e-12)


def test_actuator_at_a_point_scales_the_valve_only():
    p = uncertainty.actuator_at(ActuatorParams(), {"flow_gain_scale": 1.3,
                                                   "supply_pressure_psi": 2000.0})
    assert p.rated_flow_gpm == pytest.approx(5.2)
    assert p.operating_rated_flow_gpm == pytest.approx(5.2 * math.sqrt(1850 / 2850))


def test_supply_ripple_is_at_the_piston_frequency():
    from drake_lvdt.actuator.hydraulics import supply_pressure
    r = SupplyRipple()
    assert r.frequency_hz == pytest.approx(562.5)
    p = dataclasses.replace(ActuatorParams(), supply_ripple=r)
    assert supply_pressure(p, 0.25 / r.frequency_hz) == pytest.approx(3050.0)
    assert supply_pressure(ActuatorParams(), 1.0) == 3000.0
    with pytest.raises(ParameterError, match="amplitude_psi"):
        dataclasses.replace(ActuatorParams(), supply_ripple=SupplyRipple(amplitude_psi=4000.0))


# --- the loop ------------------------------------------------------------------------------

def test_a_failed_transducer_is_detected_and_the_fallback_holds():
    from drake_lvdt.config_io import configure, update
    from drake_lvdt.loop import build_loop, make_simulator

    cfg = configure(acquisition="none", controller="pid_dpf_digital",
                    command="trim_step", command__trim_deg=10.0, command__hold_s=0.6,
                    simulation__duration_s=1.4)
    cfg = update(cfg, {"controller.transducer.failure_time_s": 0.5})
    loop = build_loop(cfg)
    law = next(s for s in loop.diagram.GetSystems() if s.get_name() == "pid/law")
    sim = make_simulator(loop)
    sim.AdvanceTo(0.5 + 0.0045)          # 2 samples after the failure: not yet latched
    ctx = law.GetMyContextFromRoot(sim.get_context())
    assert law.GetOutputPort("pressure_valid").Eval(ctx)[0] == 1.0
    sim.AdvanceTo(0.5 + 0.0065)          # the third failing sample: latched
    ctx = law.GetMyContextFromRoot(sim.get_context())
    assert law.GetOutputPort("pressure_valid").Eval(ctx)[0] == 0.0
    sim.AdvanceTo(1.4)
    series = loop.log.read(sim.get_context())
    t, surface = series["surface"][0], series["surface"][1][0]
    tail = t > 1.2       # the fallback's slower approach to 9.5 deg, no oscillation
    assert abs(np.mean(surface[tail]) - 9.5) < 0.02 and np.ptp(surface[tail]) < 0.01
    assert np.all(np.diff(surface[tail]) <= 0.0)


def test_analog_dpf_needs_the_continuous_first_stage():
    from drake_lvdt.config_io import configure
    with pytest.raises(ParameterError, match="first_stage"):
        configure(controller="pid_dpf_analog")
    configure(controller="pid_dpf_analog", first_stage="continuous")


# --- the documentation ----------------------------------------------------------------------

def test_the_documented_tables_are_the_committed_summary_s():
    """docs/controllers.md's robustness tables are what the generator writes from the
    committed study summaries, merged (a number typed into them, or a stale summary, fails):
    the whole study's and the run of the scheduled law alone."""
    import json
    from pathlib import Path
    from drake_lvdt.studies.robustness_report import BLOCK, fill_blocks, merge

    root = Path(__file__).resolve().parents[1]
    doc = (root / "docs" / "controllers.md").read_text()
    summary = merge([json.loads((root / "docs" / "data" / name).read_text()) for name in
                     ("robustness_summary.json", "robustness_summary_scheduled.json")])
    assert "pid_dpf_scheduled" in summary["grid"]["controllers"]
    assert len(BLOCK.findall(doc)) == 6
    assert fill_blocks(doc, summary) == doc


def test_robustness_refuses_bad_inputs_before_work(tmp_path, capsys):
    from drake_lvdt.cli import main
    assert main(["robustness", "--out", str(tmp_path), "--jobs", "0"]) == 2
    assert "--jobs" in capsys.readouterr().err
    assert main(["robustness", "--out", str(tmp_path), "--uncertainty",
                 str(tmp_path / "missing.csv")]) == 2
    assert "is invalid: no such file" in capsys.readouterr().err
    assert main(["robustness", "--out", str(tmp_path), "--set",
                 "actuator.bulk_modulus_psi=-1"]) == 2
    assert not (tmp_path / "robustness.json").exists()


@pytest.mark.parametrize("freq_hz", [2.0, 8.0])
def test_hybrid_loop_follows_the_sampled_data_model(freq_hz):
    """The structured digital law with its transducers and computation delay in the Drake
    loop against the sampled-data model with the same LoopIo: closed-loop gain and phase of
    a 0.1 deg sine (small enough for the integrator's gate, |e| <= 0.02 in, to stay open;
    Coulomb friction removed, as in the linear model). Measured: within 0.03 dB, 0.2 deg."""
    from drake_lvdt.studies.hybrid_frequency_response import fit_sine, run_length_s
    from drake_lvdt.config_io import configure
    from drake_lvdt.loop import simulate

    duration, periods = run_length_s(freq_hz)
    cfg = configure(acquisition="none", controller="pid_dpf_digital", command="sine",
                    command__amplitude_deg=0.1, command__start_s=0.0,
                    command__frequency_hz=freq_hz, simulation__duration_s=duration,
                    actuator__coulomb_friction_lbf=0.0)
    r = simulate(cfg)
    at_samples = np.abs(r.t - np.round(r.t / T) * T) < 1e-9
    sel = at_samples & (r.t >= duration - periods / freq_hz - 1e-9)
    phasor, _ = fit_sine(r.t[sel], r.surface_deg[sel], freq_hz)
    model = build_sampled_loop(linearize_actuator(cfg.actuator, 0.0), cfg.controller,
                               SensorModel("ideal")).T([freq_hz])[0]
    sim = phasor / 0.1
    assert 20 * math.log10(abs(sim) / abs(model)) == pytest.approx(0.0, abs=0.1)
    assert math.degrees(np.angle(sim / model)) == pytest.approx(0.0, abs=1.0)
