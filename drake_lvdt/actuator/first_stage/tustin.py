"""The dissertation's discretised EHSV first stage (Section 3.5.1, eqs. 3.39-3.43).

Ballesteros' continuous first stage was discretised with MATLAB's c2d (bilinear/Tustin,
eq. 3.39, Ts = 1e-5 s), integrators replaced by discrete ones and a unit delay inserted in the
feedback wire to break the algebraic loop (Fig. 3.41). Here scipy computes the coefficients
out of the continuous parameters: the printed 4-figure values of eq. 3.41 round from
them, but used as printed they lower the DC gain by about 10 % (the denominator's sum,
1 - 1.962 + 0.9643 = 0.0023, is a small difference of rounded numbers).

    ArmatureFlapper(s) = (1/K) / (J/K s^2 + B/K s + 1)        (eq. 3.40)
    Spool(s)           = 1 / (A_s s)                          (eq. 3.42, input: flapper flow)

The discrete first stage is built from C++ blocks updated every 1e-5 s:

    T[k]   = Kt sat(i[k]) - K_fw x_s[k-1]                     (unit delay in the feedback wire)
    x_f[k] = ArmatureFlapper_d(z) T                           (eq. 3.41, direct form II transposed)
    x_s[k] = sat(x_s[k-1] + g (Q[k] + Q[k-1]), travel)        (eq. 3.43, g = Ts/(2 A_s), Q = K_f x_f)

The travel saturation is the spool's stop at the rated travel (``rated_spool_travel_in``),
where the continuous first stage also stays; in this discretisation it catches the
delayed feedback's small overshoot. The unit delay holds x_s[k] after the update at t_k, so the hydraulics see a zero-order hold of
the spool samples and the output has no direct feedthrough.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pydrake.math as dm
from pydrake.systems.primitives import LinearSystem, Multiplexer, Saturation, ZeroOrderHold

from drake_lvdt.actuator.ehsv import TransferFunction, armature_flapper_tf, spool_tf
from drake_lvdt.actuator.first_stage.formulation import FirstStage
from drake_lvdt.actuator.hydraulics import add_hydraulics, set_hydraulic_state
from drake_lvdt.actuator.params import ActuatorParams
from drake_lvdt.numerics import lti
from drake_lvdt.validation import check_positive

FIRST_STAGE_PERIOD_S = 1e-5   # Ballesteros' fixed step, Section 3.5.1


@dataclass(frozen=True)
class TustinFirstStage(FirstStage, name="tustin", label="Tustin 1e-5 s (dissertation)",
                       color="tab:orange",
                       doc="the dissertation's Tustin-discretised first stage (eqs. 3.41, 3.43)"):
    """``period_s``: the discrete first stage's update period (the dissertation's 1e-5 s).

    Parameters
    ----------
    period_s : float
        Update period of the discrete first stage, s, > 0.
    """

    period_s: float = FIRST_STAGE_PERIOD_S

    def __post_init__(self):
        check_positive("period_s", self.period_s, "s")

    held_current = False

    def add(self, builder, p: ActuatorParams, hold_period_s: float, prefix: str = ""):
        return add_hydraulics(
            builder, p, lambda b: add_tustin_first_stage(b, p, self.period_s, prefix), prefix)

    def set_state(self, system, context, x0, p: ActuatorParams) -> None:
        set_hydraulic_state(context, x0, p, "tustin")


def tustin(tf: TransferFunction, dt: float = FIRST_STAGE_PERIOD_S) -> TransferFunction:
    """Bilinear (Tustin) discretisation, eq. 3.39, as MATLAB's c2d(sys, dt, 'tustin').

    Parameters
    ----------
    tf : TransferFunction
        The continuous transfer function.
    dt : float
        Sample period, s.
    """
    return TransferFunction(*lti.tustin(tf.num, tf.den, dt), dt)


def discrete_first_stage(p: ActuatorParams = ActuatorParams(),
                         dt: float = FIRST_STAGE_PERIOD_S):
    """Eqs. 3.41 and 3.43 computed from the continuous parameters.

    Returns ``(armature_flapper_d, spool_d)`` as TransferFunctions in z.

    Parameters
    ----------
    p : ActuatorParams
        The actuator's first-stage parameters.
    dt : float
        Sample period, s.
    """
    return tustin(armature_flapper_tf(p), dt), tustin(spool_tf(p), dt)


def first_stage_update(state, current_ma, p: ActuatorParams = ActuatorParams(),
                       dt: float = FIRST_STAGE_PERIOD_S):
    """Next discrete state of the first stage (generic arithmetic).

    ``state`` = [w1, w2 (armature-flapper, direct form II transposed), Q[k-1] in^3/s,
    x_s[k-1] in].

    Parameters
    ----------
    state : sequence
        [w1, w2 (armature-flapper, direct form II transposed), Q[k-1] in^3/s, x_s[k-1] in].
    current_ma : float, AutoDiffXd or Expression
        The commanded servo current (limited here), mA.
    p : ActuatorParams
        The actuator's first-stage parameters.
    dt : float
        Sample period, s.
    """
    af, sp = discrete_first_stage(p, dt)
    b0, b1, b2 = af.num
    _, a1, a2 = af.den
    g = sp.num[0]                      # Ts / (2 A_s), eq. 3.43
    w1, w2, q_prev, xs_prev = state
    lim_i = p.current_limit_ma
    i = dm.min(dm.max(current_ma, -lim_i), lim_i)
    torque = p.torque_motor_gain_inlb_per_ma * i - p.feedback_wire_stiffness_inlb_per_in * xs_prev
    xf = b0 * torque + w1
    w1_next = b1 * torque - a1 * xf + w2
    w2_next = b2 * torque - a2 * xf
    q = p.first_stage_flow_gain_in3_per_s_per_in * xf
    lim = p.rated_spool_travel_in
    xs = dm.min(dm.max(xs_prev + g * (q + q_prev), -lim), lim)
    return [w1_next, w2_next, q, xs]


def first_stage_linear_part(p: ActuatorParams = ActuatorParams(),
                            dt: float = FIRST_STAGE_PERIOD_S):
    """(A, B, C, D) of the linear part of ``first_stage_update``.

    State [w1, w2, Q[k-1]], input [sat(i[k]) mA, x_s[k-1] in], output the unsaturated spool
    sample x_s[k-1] + g (Q[k] + Q[k-1]).

    Parameters
    ----------
    p : ActuatorParams
        The actuator's first-stage parameters.
    dt : float
        Sample period, s.
    """
    af, sp = discrete_first_stage(p, dt)
    b0, b1, b2 = af.num
    _, a1, a2 = af.den
    g = sp.num[0]
    kt = p.torque_motor_gain_inlb_per_ma
    kfw = p.feedback_wire_stiffness_inlb_per_in
    kf = p.first_stage_flow_gain_in3_per_s_per_in
    # Row vectors over [w1, w2, q_prev | i, xs_prev].
    torque = np.array([0.0, 0.0, 0.0, kt, -kfw])
    xf = b0 * torque + np.array([1.0, 0.0, 0.0, 0.0, 0.0])
    q = kf * xf
    w1_next = b1 * torque - a1 * xf + np.array([0.0, 1.0, 0.0, 0.0, 0.0])
    w2_next = b2 * torque - a2 * xf
    xs = np.array([0.0, 0.0, g, 0.0, 1.0]) + g * q
    ab = np.vstack([w1_next, w2_next, q])
    return ab[:, :3], ab[:, 3:], xs[None, :3], xs[None, 3:]


def add_tustin_first_stage(builder, p: ActuatorParams = ActuatorParams(),
                           dt: float = FIRST_STAGE_PERIOD_S, prefix: str = ""):
    """Add the discrete first stage (C++ blocks, updated every ``dt``) to ``builder``:

        servo_amplifier (saturation) -> linear part (armature-flapper_d, Tustin spool sum)
        -> spool travel saturation -> unit delay -> back to the linear part

    The unit delay is a ZeroOrderHold: sampled at t_k, it outputs x_s[k] until t_{k+1}, where
    the linear part reads it as x_s[k-1]. (DiscreteTimeDelay(dt, 1) would delay one sample
    more: it outputs the input sampled at t_{k-1}.)

    Drake's simultaneous discrete updates read pre-update values, so the update at t_k
    reproduces ``first_stage_update`` exactly. (A SymbolicVectorSystem with a time period
    would be one block, but drake 1.51.1 aborts when it sits in a diagram with continuous
    state: its DoCalcTimeDerivatives asserts time_period == 0.)

    Returns ``(spool_position_output_port, servo_current_input_port)``.

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the blocks are added to.
    p : ActuatorParams
        The actuator's first-stage parameters.
    dt : float
        Update period of the blocks, s, > 0.
    prefix : str
        Prefix of the blocks' names.
    """
    check_positive("dt", dt, "s")
    lim_i, lim = p.current_limit_ma, p.rated_spool_travel_in
    amp = builder.AddNamedSystem(prefix + "servo_amplifier", Saturation([-lim_i], [lim_i]))
    a, b, c, d = first_stage_linear_part(p, dt)
    linear = builder.AddNamedSystem(prefix + "armature_flapper_and_spool_tustin",
                                    LinearSystem(a, b, c, d, dt))
    travel = builder.AddNamedSystem(prefix + "spool_travel", Saturation([-lim], [lim]))
    delay = builder.AddNamedSystem(prefix + "spool_sample", ZeroOrderHold(dt, 1))
    inputs = builder.AddNamedSystem(prefix + "first_stage_inputs", Multiplexer([1, 1]))
    builder.Connect(amp.get_output_port(), inputs.get_input_port(0))
    builder.Connect(delay.get_output_port(), inputs.get_input_port(1))
    builder.Connect(inputs.get_output_port(0), linear.get_input_port())
    builder.Connect(linear.get_output_port(), travel.get_input_port())
    builder.Connect(travel.get_output_port(), delay.get_input_port())
    return delay.get_output_port(), amp.get_input_port()
