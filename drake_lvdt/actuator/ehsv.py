"""The EHSV first stage, written once: torque motor, armature-flapper and spool.

    servo amplifier   i = sat(i_cmd, +-10 mA)
    torque motor      T = Kt i - K_fw x_s                       (the feedback wire)
    armature/flapper  J x_f'' + B x_f' + K x_f = T              (eq. 3.40)
    spool             A_s x_s' = K_f x_f                         (eq. 3.42)

Linear in z = [x_f, x_f', x_s] once the current is limited. The continuous actuator
integrates :func:`first_stage_derivatives`; the exact first stage solves it in closed form
with :func:`first_stage_matrices` (read off the same function); the dissertation's Tustin
first stage discretises the transfer functions :func:`armature_flapper_tf` and
:func:`spool_tf` of the same coefficients.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pydrake.math as dm

from drake_lvdt.actuator.params import ActuatorParams


def clamp(x, lo, hi):
    """min(max(x, lo), hi) for floats, AutoDiffXd and symbolic expressions.

    Parameters
    ----------
    x : float, AutoDiffXd or Expression
        The value.
    lo : float
        Lower bound.
    hi : float
        Upper bound (>= ``lo``).
    """
    return dm.min(dm.max(x, lo), hi)


def limited_current(current_ma, p: ActuatorParams):
    """The servo amplifier's saturation at the rated current.

    Parameters
    ----------
    current_ma : float, AutoDiffXd or Expression
        The commanded servo current, mA.
    p : ActuatorParams
        The actuator (its ``current_limit_ma``).
    """
    return clamp(current_ma, -p.current_limit_ma, p.current_limit_ma)


def motor_torque(current_ma, spool, p: ActuatorParams):
    """Torque motor minus the feedback wire [in lb] for an already limited current.

    Parameters
    ----------
    current_ma : float, AutoDiffXd or Expression
        The servo current, already limited, mA.
    spool : float, AutoDiffXd or Expression
        Spool position x_s, in.
    p : ActuatorParams
        The actuator (torque-motor gain, feedback-wire stiffness).
    """
    return (p.torque_motor_gain_inlb_per_ma * current_ma
            - p.feedback_wire_stiffness_inlb_per_in * spool)


def first_stage_derivatives(flapper, flapper_rate, spool, current_ma, p: ActuatorParams):
    """[x_f', x_f'', x_s'] of the first stage with the amplifier saturation. Generic
    arithmetic (floats, AutoDiffXd, symbolic). Linear in the state: with the current limited
    the spool stays within its rated travel (``ActuatorParams.rated_spool_travel_in``).

    Parameters
    ----------
    flapper : float, AutoDiffXd or Expression
        Flapper displacement x_f, in.
    flapper_rate : float, AutoDiffXd or Expression
        Flapper velocity x_f', in/s.
    spool : float, AutoDiffXd or Expression
        Spool position x_s, in.
    current_ma : float, AutoDiffXd or Expression
        The commanded servo current (limited here), mA.
    p : ActuatorParams
        The actuator's first-stage parameters.
    """
    return _linear_derivatives(flapper, flapper_rate, spool, limited_current(current_ma, p), p)


def _linear_derivatives(flapper, flapper_rate, spool, current_ma, p: ActuatorParams):
    torque = motor_torque(current_ma, spool, p)
    flapper_acc = (torque - p.armature_damping_inlb_s_per_in * flapper_rate
                   - p.armature_stiffness_inlb_per_in * flapper) / p.armature_inertia_inlb_s2_per_in
    spool_rate = p.first_stage_flow_gain_in3_per_s_per_in * flapper / p.spool_end_area_in2
    return [flapper_rate, flapper_acc, spool_rate]


def first_stage_matrices(p: ActuatorParams = ActuatorParams()):
    """(A, b) of z' = A z + b i (i within the limits), z = [flapper in, flapper rate in/s,
    spool in], i in mA: the columns of :func:`first_stage_derivatives` (it is linear).

    Parameters
    ----------
    p : ActuatorParams
        The actuator's first-stage parameters.
    """
    a = np.column_stack([_linear_derivatives(*np.eye(3)[k], 0.0, p) for k in range(3)])
    b = np.array(_linear_derivatives(0.0, 0.0, 0.0, 1.0, p), dtype=float)
    return a.astype(float), b


@dataclass(frozen=True)
class TransferFunction:
    """num / den in s (``dt`` None) or z, highest power first; den[0] = 1 when discrete.

    Parameters
    ----------
    num : np.ndarray
        Numerator coefficients, highest power first.
    den : np.ndarray
        Denominator coefficients, highest power first (den[0] = 1 when discrete).
    dt : float | None
        Sample period, s; None: continuous (a polynomial in s).
    """

    num: np.ndarray
    den: np.ndarray
    dt: float | None = None

    def dc_gain(self) -> float:
        """G(s = 0) or G(z = 1)."""
        x = 0.0 if self.dt is None else 1.0
        return float(np.polyval(self.num, x) / np.polyval(self.den, x))


def armature_flapper_tf(p: ActuatorParams = ActuatorParams()) -> TransferFunction:
    """Eq. 3.40: flapper displacement [in] per net torque [in lb],
    (1/K) / (J/K s^2 + B/K s + 1).

    Parameters
    ----------
    p : ActuatorParams
        The actuator (armature stiffness, damping and inertia).
    """
    k = p.armature_stiffness_inlb_per_in
    return TransferFunction(
        np.array([1.0 / k]),
        np.array([p.armature_inertia_inlb_s2_per_in / k, p.armature_damping_inlb_s_per_in / k,
                  1.0]))


def spool_tf(p: ActuatorParams = ActuatorParams()) -> TransferFunction:
    """Eq. 3.42: spool position [in] per first-stage flow [in^3/s], 1 / (A_s s).

    Parameters
    ----------
    p : ActuatorParams
        The actuator (its spool end area).
    """
    return TransferFunction(np.array([1.0]), np.array([p.spool_end_area_in2, 0.0]))
