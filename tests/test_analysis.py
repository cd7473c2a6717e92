"""Linearisation, sampled-data loop and frequency-analysis tools against independent results:
scipy's ZOH, eq. 3.45 by hand, closed forms of the hydraulic resonance and the valve velocity
gain, a textbook loop's margins, and one short hybrid simulation."""

import dataclasses
import json
import math

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LinearSystem, Linearize
from scipy.optimize import brentq
from scipy.signal import cont2discrete, dlsim

from drake_lvdt.actuator.aero import CONDITIONS
from drake_lvdt.actuator.kinematics import moment_arm_in, surface_deg_from_rod_in
from drake_lvdt.actuator.params import ActuatorParams
from drake_lvdt.analysis.linearize import (
    coulomb_describing_damping, find_trim, linearize_actuator, summarize)
from drake_lvdt.analysis.sampled_data import (
    SensorModel, bandwidth_hz, build_sampled_loop, discretize_plant, frequency_grid, margins)
from drake_lvdt.cli import main
from drake_lvdt.config import LoopConfig
from drake_lvdt.control.pid import PidParams, pid_initial_state, pid_step
from drake_lvdt.control.pid import linear_model
from drake_lvdt.studies.hybrid_frequency_response import fit_sine, measure_point, sine_config


def pid_state_space(p):
    """The PID's law from its rod-command input (e = r - y with y = 0): error -> current."""
    A, B, C, D = linear_model(p)
    return A, B[:, :1], C, D[:, :1]
from drake_lvdt.loop import build_loop
from drake_lvdt.numerics.lti import frequency_response
from drake_lvdt.numerics.lti import window_average as window_average_output
from drake_lvdt.numerics.lti import zoh

P = ActuatorParams()
T = 0.002


@pytest.fixture(scope="module")
def plant0():
    return linearize_actuator(P, 0.0, "none")


# --- discretisation -------------------------------------------------------------------------

def test_zoh_equals_scipy_and_drake(plant0):
    A, B, C, D = plant0.rod_output()
    Ad_s, Bd_s, *_ = cont2discrete((A, B, C, D), T, method="zoh")
    Ad, Bd = zoh(A, B, T)
    Ad_d, Bd_d, Cd_d, _ = discretize_plant(plant0, T)   # Drake DiscreteTimeApproximation
    np.testing.assert_allclose(Ad, Ad_s, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(Bd, Bd_s, rtol=1e-12, atol=1e-15)
    # Drake's matrix exponential differs in the last digits on this badly scaled matrix
    # (entries from 1e-8 to 1e4): 3e-8 relative.
    np.testing.assert_allclose(Ad_d, Ad_s, rtol=1e-6, atol=1e-9 * np.abs(Ad_s).max())
    np.testing.assert_allclose(Bd_d, Bd_s, rtol=1e-6, atol=1e-9 * np.abs(Bd_s).max())
    np.testing.assert_allclose(Cd_d, plant0.C)


def test_window_average_of_integrator_and_first_order_lag():
    tw = 1.2e-3
    # Integrator x' = u: mean of x0 + u tau over [0, Tw] = x0 + u Tw / 2.
    cw, dw = window_average_output([[0.0]], [[1.0]], [[1.0]], [[0.0]], tw)
    assert cw[0, 0] == pytest.approx(1.0)
    assert dw[0, 0] == pytest.approx(tw / 2)
    # x' = -a x + u: x = e^{-a tau} x0 + (1 - e^{-a tau}) u / a, averaged by hand.
    a = 300.0
    cw, dw = window_average_output([[-a]], [[1.0]], [[1.0]], [[0.0]], tw)
    e = (1 - math.exp(-a * tw)) / (a * tw)
    assert cw[0, 0] == pytest.approx(e, rel=1e-10)
    assert dw[0, 0] == pytest.approx((1 - e) / a, rel=1e-10)


# --- PID ------------------------------------------------------------------------------------

def test_pid_frequency_response_equals_eq_3_45_by_hand():
    # Eq. 3.45 with Table 3.9: U/E = 60 + 1e-6 Ts/2 (z+1)/(z-1) + 0.5*100/(1 + 100 Ts/2 (z+1)/(z-1)).
    # At 10 Hz, z = exp(j 2 pi 10 0.002) = exp(j 0.12566):
    #   (z+1)/(z-1) = -j cot(0.062832) = -15.8945 j, so the derivative term is
    #   50 / (1 - 1.58945 j) = 50 (1 + 1.58945 j) / 3.52635 = 14.179 + 22.537 j.
    p = PidParams()
    A, B, C, D = pid_state_space(p)
    got = frequency_response(A, B, C, D, [10.0], p.period_s)[0]
    assert got.real == pytest.approx(60.0 + 14.179, abs=2e-3)
    assert got.imag == pytest.approx(22.537 - 1e-6 * 0.001 * 15.8945, abs=2e-3)
    for f in (0.5, 45.0, 200.0):   # the same closed form at other frequencies
        w = 2 * math.pi * f * p.period_s
        q = -1j / math.tan(w / 2)                       # (z+1)/(z-1) on the unit circle
        hand = 60.0 + 1e-6 * 0.001 * q + 50.0 / (1.0 + 0.1 * q)
        assert frequency_response(A, B, C, D, [f], p.period_s)[0] == pytest.approx(hand, rel=1e-12)


def test_pid_state_space_reproduces_pid_step():
    p = PidParams()
    rng = np.random.default_rng(4)
    errors = 0.01 * rng.standard_normal(200)           # small: no saturation
    state, expected = pid_initial_state(), []
    for e in errors:
        state, u = pid_step(state, e, p)
        expected.append(u)
    A, B, C, D = pid_state_space(p)
    _, y, _ = dlsim((A, B, C, D, p.period_s), errors)
    np.testing.assert_allclose(y[:, 0], expected, rtol=1e-12, atol=1e-12)


# --- margins on a textbook loop ---------------------------------------------------------------

def test_margins_of_textbook_loop():
    # L(s) = 2 / (s (s+1) (s+2)): phase -180 deg at w = sqrt(2), where |L| = 1/3 -> GM 9.54 dB.
    f = np.logspace(-3, 1, 20000)
    s = 2j * np.pi * f
    L = 2.0 / (s * (s + 1) * (s + 2))
    m = margins(f, L)
    assert m["gain_margin_db"] == pytest.approx(20 * math.log10(3.0), abs=1e-3)
    assert m["phase_crossovers"][0]["freq_hz"] == pytest.approx(math.sqrt(2) / (2 * math.pi),
                                                                rel=1e-4)
    wc = brentq(lambda w: w * math.sqrt((w * w + 1) * (w * w + 4)) - 2.0, 0.1, 2.0)
    pm = 180.0 - 90.0 - math.degrees(math.atan(wc) + math.atan(wc / 2))
    assert m["crossover_hz"] == pytest.approx(wc / (2 * math.pi), rel=1e-4)
    assert m["phase_margin_deg"] == pytest.approx(pm, abs=0.01)   # 32.6 deg


def test_bandwidth_of_first_order_lag():
    # |1 / (1 + j f/fc)| = -3 dB exactly where (f/fc)^2 = 10^0.3 - 1: f = 0.99763 fc.
    f = np.logspace(-2, 3, 5000)
    expected = 7.0 * math.sqrt(10 ** 0.3 - 1)
    assert bandwidth_hz(f, 1.0 / (1.0 + 1j * f / 7.0)) == pytest.approx(expected, rel=1e-4)


# --- the actuator's linearisation -----------------------------------------------------------

def test_trim_holds_the_hinge_load_with_leakage_current():
    trim = find_trim(P, 30.0)
    k = P.kinematics
    theta = math.radians(surface_deg_from_rod_in(trim.rod_in, k))
    # Moment balance: A (P1 - P2) r = K_h theta (at rest).
    hand_dp = P.hinge_stiffness_inlb_per_rad * theta / moment_arm_in(trim.rod_in, k) / P.piston_area_in2
    assert trim.load_pressure_psi == pytest.approx(hand_dp, rel=1e-6)
    assert trim.surface_deg == 30.0
    # Leakage C_l (P1 - P2) must be fed through the valve, with the spool at the
    # feedback-wire balance x_s = Kt i / K_fw; both chambers at rest.
    x_s = trim.state[2]
    assert x_s == pytest.approx(P.torque_motor_gain_inlb_per_ma * trim.current_ma
                                / P.feedback_wire_stiffness_inlb_per_in, rel=1e-9)
    # At this small opening (x_s < e, the null clearance) both lands of chamber 1 pass flow,
    # openings (sqrt(x^2 + e^2) +- x) / 2: P -> 1 in, 1 -> T out.
    kv, e = P.orifice_coefficient, P.null_clearance_in
    p1 = trim.state[3]
    root = math.sqrt(x_s ** 2 + e ** 2)
    q_valve = kv * (0.5 * (root + x_s) * math.sqrt(P.supply_pressure_psi - p1)
                    - 0.5 * (root - x_s) * math.sqrt(p1 - P.return_pressure_psi))
    assert q_valve == pytest.approx(P.leakage_in3_per_s_per_psi * hand_dp, rel=0.02)


@pytest.mark.parametrize("surface_deg", [0.0, 15.0, -30.0])
def test_hydraulic_frequency_matches_closed_form(surface_deg):
    s = summarize(linearize_actuator(P, surface_deg, "none"))
    rod = s.rod_in
    a, v0, beta = P.piston_area_in2, P.chamber_volume_in3, P.bulk_modulus_psi
    k_oil = beta * a * a * (1 / (v0 + a * rod) + 1 / (v0 - a * rod))   # Merritt
    arm = moment_arm_in(rod, P.kinematics)
    k = k_oil + P.hinge_stiffness_inlb_per_rad / arm ** 2
    mass = P.piston_mass_lb / 386.088 + P.surface_inertia_lbf_in_s2 / arm ** 2
    assert s.hydraulic_natural_hz == pytest.approx(math.sqrt(k / mass) / (2 * math.pi), rel=0.01)
    # Damping: viscous terms (seals + aerodynamic hinge damping reflected through the arm)
    # plus Merritt's leakage term 4 K_ce beta / V_t, over 2 omega_n; K_ce = C_l + K_c, the
    # valve's pressure-flow coefficient. At null and no load it follows from the rated
    # figures, K_c0 = K_q0 / K_p0 (K_q0 = 15.4 in^3/s / 0.018519 in, K_p0 = 0.7 * 3000 psi
    # per 1 % of 0.018519 in); under load, from the orifice law at the trim: chamber i's
    # lands, open (r +- x) / 2 (r = sqrt(x^2 + e^2)), give -dQ_i/dP_i = Kv / 4 ((r + x) /
    # sqrt(Ps - P_i) + (r - x) / sqrt(P_i - Pr)) (sign of x per chamber), K_c = (K_1 + K_2) / 4.
    viscous = P.rod_damping_lbf_s_per_in + P.hinge_damping_inlb_s_per_rad / arm ** 2
    kc0 = (15.4 / 0.018519) / (0.7 * 3000.0 / (0.01 * 0.018519))
    trim = find_trim(P, surface_deg)
    x, e, kv = trim.state[2], P.null_clearance_in, P.orifice_coefficient
    ps, pr = P.supply_pressure_psi, P.return_pressure_psi
    r = math.hypot(x, e)
    k1, k2 = (kv / 4 * ((r + sx) / math.sqrt(ps - pi) + (r - sx) / math.sqrt(pi - pr))
              for sx, pi in ((x, trim.state[3]), (-x, trim.state[4])))
    kc = (k1 + k2) / 4
    if surface_deg == 0.0:
        assert kc == pytest.approx(kc0, rel=0.01)
    # 4 K_ce beta / V_t at mid-stroke; off centre K_ce beta (1 / V1 + 1 / V2).
    leak = (P.leakage_in3_per_s_per_psi + kc) * beta * (1 / (v0 + a * rod) + 1 / (v0 - a * rod))
    omega = 2 * math.pi * s.hydraulic_natural_hz
    assert s.hydraulic_damping == pytest.approx((viscous / mass + leak) / (2 * omega), rel=0.1)


def test_velocity_gain_is_kt_over_kfw_times_kq_over_a():
    # Without the hinge load (on the ground) and leakage the rod integrates the valve flow:
    # x/i = (Kt / K_fw) (Kq / A) / s, Kq = 15.4 in^3/s / (0.025 * 10 / 13.5 in): the rated
    # flow over the rated current and the area, 15.4 / 10 / 2.328 = 0.66151 in/s per mA.
    p = dataclasses.replace(P, condition=CONDITIONS["ground"], leakage_in3_per_s_per_psi=0.0)
    s = summarize(linearize_actuator(p, 0.0, "none"))
    assert s.velocity_gain_in_per_s_per_ma == pytest.approx(15.4 / 10.0 / 2.328, rel=2e-3)


def test_smoothed_friction_at_rest_locks_the_resonance():
    # The tanh slope F_c / v_s = 7500 lbf s/in overdamps the 45 Hz mode: no complex pole there.
    s = summarize(linearize_actuator(P, 0.0, "smoothed"))
    assert s.hydraulic_natural_hz is None


def test_coulomb_describing_function_is_the_fundamental_of_sign():
    # Fundamental of F sign(sin wt) by numerical Fourier integral: 4F/pi; b_eq = that / V.
    th = np.linspace(0, 2 * np.pi, 200001)[:-1]
    fundamental = 2 * np.mean(150.0 * np.sign(np.sin(th)) * np.sin(th))
    assert coulomb_describing_damping(150.0, 0.5) == pytest.approx(fundamental / 0.5, rel=1e-4)


# --- sampled-data loop ----------------------------------------------------------------------

def test_linearize_refuses_the_mixed_rate_loop_and_a_multi_group_discrete_diagram():
    diagram = build_loop(LoopConfig(acquisition=None)).diagram
    with pytest.raises((RuntimeError, SystemExit)):
        Linearize(diagram, diagram.CreateDefaultContext())
    b = DiagramBuilder()
    s1 = b.AddSystem(LinearSystem([[0.5]], [[1.0]], [[1.0]], [[0.0]], T))
    s2 = b.AddSystem(LinearSystem([[0.2]], [[1.0]], [[1.0]], [[0.0]], T))
    b.Connect(s1.get_output_port(), s2.get_input_port())
    b.ExportInput(s1.get_input_port(), "u")
    b.ExportOutput(s2.get_output_port(), "y")
    d = b.Build()
    ctx = d.CreateDefaultContext()
    d.get_input_port(0).FixValue(ctx, [0.0])
    with pytest.raises((RuntimeError, SystemExit)):     # same period, two state groups
        Linearize(d, ctx)


def test_open_loop_is_pid_times_zoh_plant(plant0):
    loop = build_sampled_loop(plant0, PidParams(), SensorModel("ideal"))
    A, B, C, D = plant0.rod_output()
    sysd = cont2discrete((A, B, C, D), T, method="zoh")
    p = PidParams()
    for f in (0.3, 3.0, 45.0):
        z = np.exp(2j * np.pi * f * T)
        g = (sysd[2] @ np.linalg.solve(z * np.eye(7) - sysd[0], sysd[1]))[0, 0]
        q = (z + 1) / (z - 1) * T / 2
        c = p.kp_ma_per_in + p.ki * q + p.kd * p.derivative_filter_n / (1 + p.derivative_filter_n * q)
        assert loop.L([f])[0] == pytest.approx(c * g, rel=1e-9)


def test_acquisition_lag_is_two_frames_minus_half_the_window(plant0):
    # y_k = mean of x over [t_{k-2}, t_{k-2} + 1.2 ms]: at low frequency a pure delay of
    # 2 T - T_w / 2 = 3.4 ms relative to the ideal sensor, with |window| ~ 1.
    ideal = build_sampled_loop(plant0, PidParams(), SensorModel("ideal"))
    acq = build_sampled_loop(plant0, PidParams(), SensorModel("acquisition"))
    for f in (1.0, 5.0):
        ratio = acq.L([f])[0] / ideal.L([f])[0]
        assert abs(ratio) == pytest.approx(1.0, abs=2e-3)
        assert math.degrees(np.angle(ratio)) == pytest.approx(-360 * f * (2 * T - 0.6e-3), abs=0.05)


def test_closed_loop_tracks_at_low_frequency(plant0):
    loop = build_sampled_loop(plant0, PidParams(), SensorModel("ideal"))
    t = loop.T([0.01])[0]
    assert abs(t) == pytest.approx(1.0, abs=1e-3)
    # Command latch z^-1 plus the loop: phase lag at 0.01 Hz well under a degree.
    assert abs(math.degrees(np.angle(t))) < 1.0


# --- validation helpers ----------------------------------------------------------------------

def test_fit_sine_recovers_a_known_phasor_with_drift_and_noise():
    t = np.arange(0.0, 2.0, 0.002)
    f = 3.0
    y = 0.4 * np.sin(2 * np.pi * f * t - 0.7) + 0.05 + 0.01 * t
    y += 1e-4 * np.random.default_rng(1).standard_normal(t.size)
    phasor, resid = fit_sine(t, y, f)
    assert abs(phasor) == pytest.approx(0.4, rel=1e-3)
    assert np.angle(phasor) == pytest.approx(-0.7, abs=1e-3)
    assert resid.std() == pytest.approx(1e-4, rel=0.1)


def test_one_simulated_point_matches_the_linear_model(plant0):
    # 0.5 deg at 1 Hz through the full mixed-rate Drake loop (ideal sensor, 1.3 s simulated).
    fit = measure_point(sine_config(LoopConfig(acquisition=None), 1.0, 0.5))
    T1 = build_sampled_loop(plant0, PidParams(), SensorModel("ideal")).T([1.0])[0]
    assert fit.gain_db == pytest.approx(20 * math.log10(abs(T1)), abs=0.1)
    assert fit.phase_deg == pytest.approx(math.degrees(np.angle(T1)), abs=1.0)
    assert fit.max_current_ma < 8.0            # below the spool stops: linear regime


# --- command line ------------------------------------------------------------------------------

def test_analyze_rejects_bad_parameters(capsys):
    assert main(["analyze", "--freqs", "300"]) == 2
    assert "--freqs" in capsys.readouterr().err
    assert main(["analyze", "--amplitude", "-1"]) == 2
    assert "--amplitude" in capsys.readouterr().err


def test_analyze_writes_exactly_the_issue_keys(tmp_path):
    assert main(["analyze", "--out", str(tmp_path), "--no-validation"]) == 0
    data = json.loads((tmp_path / "analysis.json").read_text())
    assert set(data) == {"gain_margin_db", "phase_margin_deg", "crossover_hz", "bandwidth_hz",
                         "sensitivity_peak_db", "hydraulic_natural_hz", "hydraulic_damping",
                         "validation"}
    assert data["hydraulic_natural_hz"] == pytest.approx(45.5, abs=0.2)
    for png in ("bode_open_loop.png", "bode_closed_loop.png", "nyquist.png"):
        assert (tmp_path / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_phase_crossover_at_the_nyquist_frequency_is_found():
    # L(z) = k / z: phase -w T reaches -180 deg only at the Nyquist frequency, |L| = k there:
    # GM = -20 log10 k (k = 0.5: 6.02 dB).
    f = frequency_grid(T)
    L = 0.5 * np.exp(-2j * np.pi * f * T)
    m = margins(f, L)
    assert m["gain_margin_db"] == pytest.approx(-20 * math.log10(0.5), abs=1e-9)
    assert m["phase_crossovers"][-1]["freq_hz"] == pytest.approx(0.5 / T)


@pytest.mark.filterwarnings("ignore::scipy.signal.BadCoefficients")   # its polynomial route
def test_exported_models_are_the_analysis_loop_in_scipy():
    # scipy's own discrete frequency response of the exported open loop against the loop's
    # (scipy evaluates it through polynomials: ~1e-6 relative at 0.5 Hz).
    from scipy.signal import dfreqresp

    from drake_lvdt.analysis.export import linear_models
    from drake_lvdt.config_io import configure

    cfg = configure(controller="pid_dpf", actuator__condition="ground", acquisition="none")
    models = linear_models(cfg)
    loop = build_sampled_loop(linearize_actuator(cfg.actuator, 0.0), cfg.controller)
    f = np.array([0.5, 6.0, 45.0, 200.0])
    _, h = dfreqresp(models["open_loop"].to_scipy(), w=2 * np.pi * f * T)
    np.testing.assert_allclose(h, loop.L(f), rtol=1e-5)
    _, h = dfreqresp(models["closed_loop"].to_scipy(), w=2 * np.pi * f * T)
    np.testing.assert_allclose(h, loop.T(f), rtol=1e-5)
    plant = models["plant"]
    assert plant.dt is None and plant.outputs == ("rod_position_in", "surface_angle_deg",
                                                  "load_pressure_psi")
    json.dumps(models["controller"].as_dict())          # plain data
