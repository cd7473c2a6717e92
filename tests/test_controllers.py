"""The controller variants (control/): their laws against closed forms, their Drake blocks
against a plain recursion, and the loop broken at the plant input against a hand assembly."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import TrajectorySource, VectorLogSink
from pydrake.trajectories import PiecewisePolynomial
from scipy.signal import cont2discrete

from drake_lvdt.actuator.params import ActuatorParams
from drake_lvdt.analysis.linearize import linearize_actuator
from drake_lvdt.analysis.sampled_data import SensorModel, build_sampled_loop, pid_transfer
from drake_lvdt.control import CONTROLLERS
from drake_lvdt.control.discrete_law import add_discrete_law, check_law
from drake_lvdt.control.notch import NotchParams, notch_filter
from drake_lvdt.control.pid import PidParams, TunedPidParams
from drake_lvdt.control.pressure_feedback import PressureFeedbackParams, high_pass
from drake_lvdt.numerics.lti import frequency_response

T = 0.002
FREQS = (0.5, 5.0, 45.0, 120.0)


def response(law, column, f):
    a, b, c, d = check_law(law)
    return frequency_response(a, b[:, column:column + 1], c, d[:, column:column + 1], [f], T)[0]


def tustin_s(f):
    z = np.exp(2j * np.pi * f * T)
    return 2.0 / T * (z - 1.0) / (z + 1.0)


def test_every_controller_is_registered_with_a_valid_law():
    assert set(CONTROLLERS.names()) >= {"pid", "pid_tuned", "pid_notch", "pid_dpf"}
    for cls in CONTROLLERS:
        a, b, c, d = check_law(cls().linear_model())
        assert b.shape[1] == d.shape[1] == 4 and cls().period_s == T


@pytest.mark.parametrize("f", FREQS)
def test_pressure_feedback_law_is_pid_and_minus_k_high_pass(f):
    p = PressureFeedbackParams()
    law = p.linear_model()
    s, wc = tustin_s(f), 2 * math.pi * p.corner_hz
    # Rod command and measurement: eq. 3.45 on r - y; load pressure: -K s / (s + w_c).
    assert response(law, 0, f) == pytest.approx(pid_transfer(p.pid, np.exp(2j * np.pi * f * T)),
                                                 rel=1e-12)
    assert response(law, 1, f) == pytest.approx(-response(law, 0, f), rel=1e-12)
    assert response(law, 2, f) == pytest.approx(-p.gain_ma_per_psi * s / (s + wc), rel=1e-10)
    hp = frequency_response(*high_pass(p.corner_hz, T), [f], T)[0]
    assert hp == pytest.approx(s / (s + wc), rel=1e-10)


def test_notch_filter_nulls_its_centre_and_passes_dc():
    a, b, c, d = notch_filter(45.6, 1.0, T)
    assert abs(frequency_response(a, b, c, d, [45.6], T)[0]) < 1e-9
    assert abs(frequency_response(a, b, c, d, [1e-4], T)[0]) == pytest.approx(1.0, abs=1e-6)
    # -3 dB edges of a second-order notch: f_n (sqrt(1 + 1/(4 Q^2)) -+ 1/(2Q)), warped by the
    # bilinear transform only slightly at these frequencies (about 1 Hz).
    edge = 45.6 * (math.sqrt(1.25) - 0.5)
    assert abs(frequency_response(a, b, c, d, [edge], T)[0]) == pytest.approx(
        1 / math.sqrt(2), abs=0.03)


@pytest.mark.parametrize("f", FREQS)
def test_notch_law_filters_the_measurement_only(f):
    p = NotchParams()
    law = p.linear_model()
    z = np.exp(2j * np.pi * f * T)
    n = frequency_response(*notch_filter(p.notch_hz, p.quality, T), [f], T)[0]
    assert response(law, 0, f) == pytest.approx(pid_transfer(p.pid, z), rel=1e-10)
    assert response(law, 1, f) == pytest.approx(-pid_transfer(p.pid, z) * n, rel=1e-9)
    assert abs(response(law, 2, f)) == 0.0


def test_tuned_pid_is_eq_3_45_with_its_own_gain():
    p = TunedPidParams()
    assert p.kd == 0.095 and p.kp_ma_per_in == PidParams().kp_ma_per_in
    law = p.linear_model()
    z = np.exp(2j * np.pi * 45.0 * T)
    assert response(law, 0, 45.0) == pytest.approx(pid_transfer(p, z), rel=1e-12)


def _drake_law_run(law, inputs, limit):
    """The law's Drake blocks driven by sample-and-hold inputs [r, y, p] (rows of ``inputs``
    change half-way between samples); the current logged at each sample."""
    n = inputs.shape[0]
    breaks = np.concatenate([[0.0], (np.arange(1, n) - 0.5) * T, [n * T]])
    builder = DiagramBuilder()
    ports = add_discrete_law(builder, law, T, limit)
    for k, name in enumerate(("rod_position_command", "measured_rod_position", "load_pressure")):
        if name not in ports:
            continue
        values = np.concatenate([inputs[:, k], inputs[-1:, k]])[None, :]
        src = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(breaks,
                                                                                   values)))
        builder.Connect(src.get_output_port(), ports[name])
    log = builder.AddSystem(VectorLogSink(1, T))
    builder.Connect(ports["servo_current"], log.get_input_port())
    sim = Simulator(builder.Build())
    sim.AdvanceTo(n * T)
    return log.FindLog(sim.get_context()).data()[0][1:]


@pytest.mark.parametrize("name", ["pid_notch", "pid_dpf"])
def test_drake_blocks_are_the_law_with_saturation_and_back_calculation(name):
    # A plain recursion of x+ = A x + B v, u = C x + D v, v = [r, y, p, w], w = sat(u[k-1]) -
    # u[k-1], against the C++ blocks, on inputs that saturate the 10 mA limit both ways.
    entry = CONTROLLERS[name]
    params = entry()
    params = type(params)(**{**params.__dict__, "pid": PidParams(
        kd=0.095, ki=60.0, back_calculation_gain_per_s=20.0)})
    law = check_law(params.linear_model())
    rng = np.random.default_rng(11)
    n = 150
    inputs = np.column_stack([np.concatenate([rng.normal(0, 0.3, 70), rng.normal(0, 0.01, 80)]),
                              rng.normal(0, 0.005, n), rng.normal(0, 300.0, n)])
    a, b, c, d = law
    x, u_prev, usat_prev, expected = np.zeros(a.shape[0]), 0.0, 0.0, []
    for k in range(n):
        v = np.append(inputs[k], usat_prev - u_prev)
        u = float((c @ x + d @ v)[0])
        x = a @ x + b @ v
        u_prev, usat_prev = u, min(max(u, -10.0), 10.0)
        expected.append(usat_prev)
    expected = np.array(expected)
    assert np.sum(np.abs(expected) == 10.0) > 10
    np.testing.assert_allclose(_drake_law_run(law, inputs, 10.0), expected, rtol=0, atol=1e-9)


@pytest.fixture(scope="module")
def ground_plant():
    from drake_lvdt.actuator.aero import CONDITIONS
    import dataclasses
    return linearize_actuator(dataclasses.replace(ActuatorParams(), condition=CONDITIONS["ground"]),
                              15.0)


@pytest.mark.parametrize("f", (1.0, 20.0, 45.0, 90.0))
def test_loop_at_the_plant_input_is_assembled_by_hand(ground_plant, f):
    # L = K_y(z) G_rod(z) + K_p(z) G_PL(z) ... with the minus signs of negative feedback:
    # u = K_r r + K_y y + K_p p, so the loop broken at u is L = -(K_y G_rod + K_p G_PL),
    # G the ZOH plant from scipy, ideal sensor.
    p = PressureFeedbackParams()
    loop = build_sampled_loop(ground_plant, p, SensorModel("ideal"))
    A, B, C, D = ground_plant.A, ground_plant.B, ground_plant.C, ground_plant.D
    ad, bd, cd, dd, _ = cont2discrete((A, B, C, D), T, method="zoh")
    z = np.exp(2j * np.pi * f * T)
    g = (cd @ np.linalg.solve(z * np.eye(A.shape[0]) - ad, bd))[:, 0]
    law = p.linear_model()
    hand = -(response(law, 1, f) * g[0] + response(law, 2, f) * g[2])
    # (Drake's ZOH differs from scipy's by ~3e-8, amplified near the resonance.)
    assert loop.L([f])[0] == pytest.approx(hand, rel=1e-5)
