"""The model-based monitor: its actuator model against the linearised plant (a second
formulation), the oscillation counter on signals with a known count, the critical values
against the step functions, a large OFC's detection latency in a short closed-loop run, the
failure blocks' coefficients and the rod jam."""

import math
from dataclasses import replace

import numpy as np
import pytest

from drake_lvdt.actuator import failures as F
from drake_lvdt.actuator.params import ActuatorParams
from drake_lvdt.analysis.linearize import closed_form_hydraulic_hz, linearize_actuator
from drake_lvdt.monitoring.actuator_model import (MODEL_SIZE, ModelParams,
                                                  ReducedActuatorModel, model_state_at_rest)
from drake_lvdt.monitoring.decision import (DecisionParams, Thresholds, excess, ofc_critical,
                                            ofc_first, persistence_critical,
                                            persistence_step)
from drake_lvdt.numerics.lti import zoh

T = 0.002


def _model_response(p, freq_hz):
    """The model's small-signal rod/current response at z = e^{jwT}: its step function
    linearised by central differences at rest (no correction)."""
    m = ReducedActuatorModel(ModelParams(actuator=p, correction_hz=0.0), T)
    pc = m.at_condition(p.condition.q_pa, p.condition.airspeed_m_s)
    x0, h = model_state_at_rest(), 1e-6
    a = np.column_stack([(m.step(x0 + h * e, 0.0, pc) - m.step(x0 - h * e, 0.0, pc)) / (2 * h)
                         for e in np.eye(MODEL_SIZE)])
    b = (m.step(x0, h, pc) - m.step(x0, -h, pc)) / (2 * h)
    z = np.exp(2j * np.pi * freq_hz * T)
    return np.linalg.solve(z * np.eye(MODEL_SIZE) - a, b)[3]


def _plant_response(p, freq_hz):
    """Drake's Linearize of the 7-state actuator at rest, zero-order held at T."""
    a, b, c, _ = linearize_actuator(p, 0.0, "none").rod_output()
    phi, gamma = zoh(a, b, T)
    z = np.exp(2j * np.pi * freq_hz * T)
    return (c @ np.linalg.solve(z * np.eye(a.shape[0]) - phi, gamma))[0, 0]


def test_model_matches_the_linearised_actuator():
    """Up to 5 Hz within 1.5 % and 0.5 deg; at 10 Hz the model lacks the hydraulic mode's
    rise, 1 / (1 - (f / f_h)^2) (f_h of Merritt's closed form): that ratio within 1 %."""
    p = replace(ActuatorParams(), coulomb_friction_lbf=0.0)    # both small-signal, no stick
    for f in (0.2, 1.0, 5.0):
        ratio = _model_response(p, f) / _plant_response(p, f)
        assert abs(abs(ratio) - 1.0) < 0.015, f
        assert abs(math.degrees(np.angle(ratio))) < 0.5, f
    ratio = abs(_model_response(p, 10.0) / _plant_response(p, 10.0))
    expected = 1.0 - (10.0 / closed_form_hydraulic_hz(p, 0.0)) ** 2
    assert ratio == pytest.approx(expected, rel=0.01)


def test_model_follows_the_flight_condition():
    """The model's hinge load comes from its inputs: on the ground (no airflow) the rod moves
    further for the same current than at the sizing condition's hinge moment, by the load
    pressure's share of the valve's drop (the square-root flow law)."""
    p = ActuatorParams()
    m = ReducedActuatorModel(ModelParams(), T)
    ground, sizing = m.at_condition(0.0, 0.0), m.at_condition(p.condition.q_pa, 250.0)
    assert ground.hinge_stiffness_inlb_per_rad == 0.0
    assert sizing.hinge_stiffness_inlb_per_rad == pytest.approx(
        p.hinge_stiffness_inlb_per_rad)
    s = model_state_at_rest()
    s[3] = s[4] = 2.0                 # 2 in out, as if held there
    v_ground = m.rod_velocity_in_per_s(0.01, m.load_pressure_psi(2.0, 0.0, ground), 2.0,
                                       ground)
    v_sizing = m.rod_velocity_in_per_s(0.01, m.load_pressure_psi(2.0, 0.0, sizing), 2.0,
                                       sizing)
    load = m.load_pressure_psi(2.0, 0.0, sizing)
    drop = p.supply_pressure_psi - p.return_pressure_psi
    assert v_sizing / v_ground == pytest.approx(math.sqrt(1.0 - load / drop), rel=0.01)


def test_ofc_counter_on_a_sine():
    """A sine of amplitude A at threshold A/2 overshoots at phases 1/12, 7/12, 13/12, 19/12
    of a period: the fourth alternating overshoot confirms, the third does not."""
    f, amp = 2.0, 0.01
    t = np.arange(3000) * T
    onset = 1.0
    r = np.where(t >= onset, amp * np.sin(2 * np.pi * f * (t - onset)), 0.0)
    d = DecisionParams(ofc_count=4)
    k = ofc_first(r, amp / 2, d)
    expected = onset + 19.0 / 12.0 / f
    assert t[k] == pytest.approx(expected, abs=T)
    assert t[ofc_first(r, amp / 2, replace(d, ofc_count=3))] == pytest.approx(
        onset + 13.0 / 12.0 / f, abs=T)
    assert ofc_first(r, 1.01 * amp, d) is None


def test_ofc_counter_times_out():
    """Two bursts of two alternating overshoots each, further apart than the time-out, never
    reach four; closer together they do."""
    d = DecisionParams(ofc_count=4, ofc_timeout_frames=100)
    r = np.zeros(1000)
    r[[10, 20]] = [1.0, -1.0]
    far, near = r.copy(), r.copy()
    far[[200, 210]] = [1.0, -1.0]        # 180 frames after the last counted overshoot
    near[[90, 100]] = [1.0, -1.0]
    assert ofc_first(far, 0.5, d) is None
    assert ofc_first(near, 0.5, d) == 100


def test_critical_values_bracket_the_decision():
    """Just below a record's critical value the test fires, just above it does not."""
    rng = np.random.default_rng(1)
    t = np.arange(5000) * T
    r = 0.002 * rng.standard_normal(t.size) + np.where(t > 5, 0.006 * np.sin(6 * t), 0.0)
    d = DecisionParams()
    c = ofc_critical(r, d)
    assert c > 0
    assert ofc_first(r, 0.995 * c, d) is not None and ofc_first(r, 1.005 * c, d) is None
    s = np.abs(r)
    c = persistence_critical(s, 3)

    def fires(threshold):
        run = 0.0
        for x in s:
            run, hit = persistence_step(run, x, threshold, 3)
            if hit:
                return True
        return False

    assert fires(0.999 * c) and not fires(1.001 * c)


def test_excess_removes_the_motion_share():
    assert excess(0.05, 0.2, 0.1) == pytest.approx(0.03)
    assert excess(-0.05, 0.2, 0.1) == pytest.approx(-0.03)
    assert excess(0.01, 0.2, 0.1) == 0.0
    assert np.allclose(excess(np.array([0.05, -0.01]), np.array([0.2, 0.2]), 0.1), [0.03, 0.0])


def test_signal_failure_coefficients():
    """Liquid adds the sine, solid replaces the signal about its onset value, the driver's
    hardover sits at the limit, the core disconnect freezes, the drift scales."""
    ofc = F.LiquidPositionOscillation(onset_s=1.0, frequency_hz=2.0, amplitude_in=0.1)
    t = 1.0 + 1.0 / 16.0                # an eighth of a period: sin = 1/sqrt(2)
    assert F.coefficients(ofc, t, 0.5, 10.0) == pytest.approx((1.0, 0.1 / math.sqrt(2)))
    solid = F.SolidPositionOscillation(onset_s=1.0, frequency_hz=2.0, amplitude_in=0.1)
    assert F.coefficients(solid, t, 0.5, 10.0) == pytest.approx((0.0, 0.5 + 0.1 / math.sqrt(2)))
    assert F.coefficients(ofc, 0.999, 0.5, 10.0) == (1.0, 0.0)
    assert F.coefficients(F.DriverHardover(1.0, -1), 2.0, 3.0, 10.0) == (0.0, -10.0)
    assert F.coefficients(F.CoreDisconnect(1.0), 2.0, 0.7, 10.0) == (0.0, 0.7)
    assert F.coefficients(F.GainDrift(1.0, 0.01), 3.0, 0.0, 10.0) == pytest.approx((1.02, 0.0))
    with pytest.raises(ValueError, match="amplitude_in"):
        F.LiquidPositionOscillation(amplitude_in=-1.0)


def _run(failure, t_end, thresholds, cfg_updates=None):
    from drake_lvdt.config_io import configure
    from drake_lvdt.monitoring.monitor import FdiParams
    from drake_lvdt.monitoring.splice import FdiSetup
    from drake_lvdt.studies.fdi import simulate_case

    cfg = configure(acquisition="none", controller="pid_dpf", command="step",
                    command__amplitude_deg=2.0, command__start_s=2.05,
                    simulation__duration_s=t_end, **(cfg_updates or {}))
    return simulate_case(cfg, FdiSetup(failure=failure, monitor=FdiParams(
        thresholds=thresholds)), t_end)


def test_large_ofc_detected_within_two_periods():
    """A 0.1 in liquid OFC at 5 Hz on the measured position, the OFC threshold at 0.02 in
    (the others out of reach): the counter confirms at the fourth overshoot, 1.5 periods
    after the first (at 0.03 periods), behind the OFC band-pass and a frame: between 1.5 and
    2 periods; the monitor passivates there."""
    f, onset = 5.0, 2.2
    th = Thresholds((0.0,), (0.02,), (10.0,), 100.0)
    run = _run(F.LiquidPositionOscillation(onset, f, 0.1), onset + 2.5 / f, th)
    mode, bits, first, t_pass, _ = run["status"]
    assert bits == 1 and mode == 2
    assert 1.5 < (first - onset) * f < 2.0
    assert t_pass == first


def test_no_failure_no_detection():
    th = Thresholds((0.0,), (0.02,), (0.1,), 1.0)
    run = _run(None, 3.0, th)
    assert run["status"][2] == -1.0


def test_rod_jam_stops_the_rod():
    """From the jam on the rod stays where it was within the attachment's compliance: at most
    the largest net piston force over the stiffness, A (Ps - Pr) / k, plus the kinetic
    overshoot v sqrt(M / k); and, as the controller pushes against it, at least half the
    former. Without the jam the command would have moved it by half an inch."""
    from drake_lvdt.actuator.hydraulics import reflected_inertia
    from drake_lvdt.config_io import configure
    from drake_lvdt.loop import build_loop, make_simulator
    from drake_lvdt.monitoring.splice import FdiSetup

    cfg = configure(acquisition="none", command="sine", command__amplitude_deg=5.0,
                    command__frequency_hz=1.0, command__start_s=0.0,
                    simulation__duration_s=0.6)
    loop = build_loop(cfg, FdiSetup(failure=F.RodJam(onset_s=0.2), monitor=None).splice())
    sim = make_simulator(loop)
    sim.AdvanceTo(0.6)
    log = loop.log.read(sim.get_context())
    t, rod = log["rod"][0], log["rod"][1][0]
    p = cfg.actuator
    k = p.stop_stiffness_lbf_per_in
    static = p.piston_area_in2 * (p.supply_pressure_psi - p.return_pressure_psi) / k
    k0 = np.searchsorted(t, 0.2)
    speed = abs(np.gradient(rod, t)[k0])
    kinetic = speed * math.sqrt(reflected_inertia(rod[k0], p)[0] / k)
    deviation = np.max(np.abs(rod[k0:] - rod[k0]))
    assert 0.5 * static < deviation <= static + kinetic
    free = 0.6 * math.sin(2 * math.pi * 0.6)          # about where the command goes
    assert abs(rod[-1] - rod[k0]) < 0.1 < abs(free - rod[k0])


def test_driver_hardover_caught_by_the_current_test():
    """The driver's output at its limit: the current test sees |commanded - coil| of about
    10 mA from the onset's frame, confirms on the second (4 ms) and cuts the coil; the rod
    can have travelled at most its no-load speed for those frames and the valve's closing
    (a few ms): well under 1 deg of surface."""
    from drake_lvdt.actuator.kinematics import moment_arm_in

    onset = 2.2
    th = Thresholds((0.0,), (1.0,), (10.0,), 1.0)
    run = _run(F.DriverHardover(onset, 1), onset + 0.3, th)
    mode, bits, first, t_pass, _ = run["status"]
    assert bits == 8 and mode == 2
    assert 0.0 <= first - onset <= 2 * T + 1e-9
    t, y = run["t_s"], run["surface_deg"]
    p = ActuatorParams()
    bound = math.degrees((first - onset + 0.01) * p.no_load_velocity_in_per_s
                         / moment_arm_in(0.0, p.kinematics))
    excursion = np.max(np.abs(y[t >= onset] - y[np.searchsorted(t, onset)]))
    assert excursion < bound < 1.0


def test_surrogate_gain_is_the_lvdt_ratio():
    """The chain's static gain, measured open loop by ``chain_characteristics``, is the
    LVDT's own full-stroke ratio over eq. 4.9's 0.5 (0.50070 / 0.5), within 0.02 %."""
    from drake_lvdt.config import AcquisitionConfig
    from drake_lvdt.demod.synchronous import Synchronous
    from drake_lvdt.monitoring.surrogate import chain_characteristics

    acq = AcquisitionConfig(demod=Synchronous())
    sur = chain_characteristics(acq)
    expected = acq.lvdt.full_stroke_ratio / acq.full_scale_ratio - 1.0
    assert sur.gain_error == pytest.approx(expected, abs=2e-4)
    assert abs(sur.offset_in) < 2e-3 and sur.noise_sd_in < 1e-3      # no noise source


def test_tail_quantile_of_an_exponential_sample():
    """For an exponential sample of scale beta the fitted tail gives the exact quantile,
    beta ln(1 / p), within the scale's sampling error (10,000 excesses: 1 %)."""
    from drake_lvdt.studies.fdi import tail_quantile

    x = np.random.default_rng(3).exponential(2.0, 20000)
    for p in (1e-3, 1e-6, 1e-9):
        assert tail_quantile(x, p) == pytest.approx(2.0 * math.log(1.0 / p), rel=0.03)
    assert tail_quantile(np.full(10, 0.3), 1e-6) == 0.3


def test_false_alarm_bound():
    """No alarm in H hours: 3 / H (the rule of three); one: the exact Poisson 95 % bound,
    chi2(0.95, 4) / 2 = 4.744 events, over H."""
    from drake_lvdt.studies.fdi import false_alarm_summary

    rows = [dict(error="", duration_s=3600.0, false_alarm=False) for _ in range(4)]
    s = false_alarm_summary(rows)
    assert (s["runs"], s["flight_hours"], s["false_alarms"]) == (4, 4.0, 0)
    assert s["false_alarm_rate_upper95_per_fh"] == pytest.approx(0.75)
    rows[0]["false_alarm"] = True
    assert false_alarm_summary(rows)["false_alarm_rate_upper95_per_fh"] == pytest.approx(
        4.744 / 4.0, rel=1e-3)


def test_spool_jam_runs_at_its_opening():
    """A spool stuck at 20 % of its rated travel passes 20 % of the rated flow whatever the
    current: right after the jam the rod moves at 0.2 x the no-load velocity, slowed by the
    load pressure's square root, sqrt(1 - P_L / (Ps - Pr)), within 3 %."""
    from drake_lvdt.config_io import configure
    from drake_lvdt.loop import build_loop, make_simulator
    from drake_lvdt.monitoring.splice import FdiSetup

    cfg = configure(acquisition="none", command="step", command__amplitude_deg=0.0,
                    simulation__duration_s=0.8)
    loop = build_loop(cfg, FdiSetup(failure=F.SpoolJam(0.5, 0.2), monitor=None).splice())
    sim = make_simulator(loop)
    sim.AdvanceTo(0.8)
    log = loop.log.read(sim.get_context())
    t, rod = log["rod"][0], log["rod"][1][0]
    sel = (t >= 0.55) & (t <= 0.6)
    speed = np.polyfit(t[sel], rod[sel], 1)[0]
    p = cfg.actuator
    m = ReducedActuatorModel(ModelParams(), T)
    load = m.load_pressure_psi(float(np.mean(rod[sel])), speed, m.at_condition(
        p.condition.q_pa, p.condition.airspeed_m_s))
    expected = 0.2 * p.no_load_velocity_in_per_s * math.sqrt(
        1.0 - load / (p.supply_pressure_psi - p.return_pressure_psi))
    assert speed == pytest.approx(expected, rel=0.03)
