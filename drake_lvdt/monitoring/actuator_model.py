"""The actuator model the monitor runs in the controller: discrete, at the control rate.

Analytical redundancy (Goupil, Control Engineering Practice, 2010: the A380's OFC detection
runs a nonlinear hydraulic actuator model in the flight-control computer, driven by the commanded
current and the aerodynamic load). This model is the plant's own physics reduced:

* first stage (torque motor, armature-flapper, spool; ``actuator.ehsv``): exact, its
  zero-order-hold discretisation over the control period (the commanded current is held),
  with the spool's mean over the period (``numerics.lti.window_average``);
* valve, chambers and rod, quasi-static: the hydraulic mode (45-60 Hz) is left out, so the
  chamber pressures sit where the flow balances, P1 + P2 = Ps + Pr (the symmetric critically
  centred valve) and P1 - P2 = P_L, and the rod moves at the velocity the valve's flow
  allows, v = (Q1(x_s, P_L) - C_l P_L) / A. The flow is read off the plant's own chamber
  equation, ``hydraulics.hydraulic_derivatives`` at v = 0 (dP1/dt V1 / beta = Q1 - C_l P_L);
* the load pressure from the hinge load at the model's position and the flow's velocity:
  A P_L = K_h theta(x) / r(x) + (B_h / r(x)^2 + b) v_f + F_c tanh(v_f / v_s), K_h and B_h
  from the flight condition's dynamic pressure and airspeed (``actuator.aero``, the inputs:
  the monitor follows the condition), v_f the flow's velocity with the previous step's P_L
  (a contraction, about 0.1 per step at full flow; the friction's sign follows the spool's,
  since its 64 psi cannot reverse the flow);
* the oil spring, which the quasi-static reduction drops as a dynamic, stays as a compliance:
  the chambers hold the load pressure by compressing the oil, so the rod is behind the
  position the flow alone would give by A P_L / K_oil, K_oil = beta A^2 (1/V1 + 1/V2)
  (Merritt, "Hydraulic Control Systems", 1967): x = x_f - A P_L / K_oil with
  x_f = int (Q1 - C_l P_L) / A dt. For the load's damping this is the low-frequency phase of
  the hydraulic mode, 2 zeta / omega_n (1.4 ms at the sizing condition, 0 on the ground); for
  the hinge moment at 30 deg, 0.020 in; the mode's ringing is what the model leaves out.
  Both positions stop at the end stops.

Against the plant (ideal sensor, pid_dpf, 3 deg sines at 0.5-5 Hz and 10-30 deg steps), the
model without the friction and the compliance was off by -1.5 to -2 % of the travel, a lag
of 0.6-2.5 ms and 0.011 in at 30 deg; ``tests/test_monitoring.py`` compares the model's
small-signal response with the linearised 7-state actuator (``analysis.linearize``).

The sensor the model is compared with reads the rod late: the acquisition chain's
window average, ``delay_samples`` frames after the window's start (``analysis.sampled_data.
SensorModel``: the controller at t_k reads the window [t_{k-2}, t_{k-2} + T_w]), so the
prediction is the model's position at t_k - 2T + T_w/2, interpolated in its history; the
ideal sensor reads x(t_k).

The estimate is pulled towards the measurement by a slow type-2 correction: the rod's
estimate by 2 w_c r and a velocity bias by w_c^2 r per second (a critically damped loop at
w_c = 2 pi ``correction_hz``), r the residual. The bias takes what the model cannot know and
the controller's integrator compensates: the servo driver's offset, the servovalve's null
bias, the leakage of an unmodelled load (0.17 mA of offset is 0.14 in/s of model drift: a
position-only correction at 0.1 Hz would leave 0.22 in of residual). The residual is
therefore high-passed twice at f_c, (s / (s + w_c))^2, far below the 0.5-20 Hz of an OFC
(0.96 at 0.5 Hz). After power-up the bias is unknown: for ``alignment_s`` the correction runs
at ``alignment_hz`` (the monitor's decisions are disarmed meanwhile, ``monitor``), then at
``correction_hz``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from drake_lvdt.actuator.aero import FlightCondition
from drake_lvdt.actuator.ehsv import first_stage_matrices
from drake_lvdt.actuator.hydraulics import hydraulic_derivatives
from drake_lvdt.actuator.kinematics import moment_arm_in, surface_angle_rad
from drake_lvdt.actuator.params import ActuatorParams
from drake_lvdt.analysis.sampled_data import SensorModel
from drake_lvdt.numerics.lti import window_average, zoh
from drake_lvdt.validation import ParameterError, check_nonnegative, check_positive

#: Layout of the model's state: first stage [flapper in, flapper rate in/s, spool in], rod
#: [in], rod velocity [in/s], the rod one and two periods ago [in].
MODEL_STATE = ("flapper_in", "flapper_rate_in_per_s", "spool_in", "rod_in", "flow_in",
               "flow_velocity_in_per_s", "rod_prev_in", "rod_prev2_in",
               "bias_velocity_in_per_s")
MODEL_SIZE = len(MODEL_STATE)
_ROD, _FLOW, _VEL, _PREV, _PREV2, _BIAS = 3, 4, 5, 6, 7, 8


@dataclass(frozen=True)
class ModelParams:
    """The monitor's model: the nominal actuator it believes (its flight condition is
    replaced by the inputs') and the slow correction's corner ``correction_hz``.

    Parameters
    ----------
    actuator : ActuatorParams
        The nominal actuator the model believes (its flight condition is replaced by the monitor's
        inputs).
    correction_hz : float
        Corner f_c of the slow type-2 correction once armed, Hz, >= 0.
    alignment_s : float
        Duration of the alignment after power-up (the decisions disarmed), s, >= 0.
    alignment_hz : float
        Corner of the correction during the alignment, Hz, >= 0.
    """

    actuator: ActuatorParams = ActuatorParams()
    correction_hz: float = 0.1
    alignment_s: float = 2.0
    alignment_hz: float = 2.0

    def __post_init__(self):
        check_nonnegative("correction_hz", self.correction_hz, "Hz")
        check_nonnegative("alignment_s", self.alignment_s, "s")
        check_nonnegative("alignment_hz", self.alignment_hz, "Hz")


class ReducedActuatorModel:
    """The model of the module docstring, for one control period and sensor model.

    ``step(state, current_ma, params_at_condition)`` advances it one period with the current
    held over it; ``predicted(state)`` is what the sensor should read; ``correct(state,
    residual)`` applies the slow correction. Plain floats, a numpy state of ``MODEL_SIZE``.

    Parameters
    ----------
    params : ModelParams
        The model's parameters.
    period_s : float
        The control period, s, > 0.
    sensor : SensorModel
        The small-signal model of the position sensor the prediction is compared with (its delay
        must stay within two periods).
    """

    def __init__(self, params: ModelParams, period_s: float,
                 sensor: SensorModel = SensorModel()):
        check_positive("period_s", period_s, "s")
        self.params, self.period_s = params, period_s
        p = params.actuator
        a, b = first_stage_matrices(p)
        self._phi, gamma = zoh(a, b[:, None], period_s)
        self._gamma = gamma[:, 0]
        spool_row = np.array([[0.0, 0.0, 1.0]])
        c_mean, d_mean = window_average(a, b[:, None], spool_row, np.zeros((1, 1)), period_s)
        self._c_mean, self._d_mean = c_mean[0], float(d_mean[0, 0])
        #: (position gain, velocity-bias gain [1/s]) of the correction per step, aligning and
        #: armed
        self._gains = tuple((2.0 * w * period_s, w * w * period_s) for w in (
            2.0 * math.pi * params.alignment_hz, 2.0 * math.pi * params.correction_hz))
        self._delay = _prediction_delay(sensor, period_s)
        self._conditions: dict = {}

    def at_condition(self, dynamic_pressure_pa: float, airspeed_m_s: float) -> ActuatorParams:
        """The nominal actuator at the flight condition (q, V) (cached).

        Parameters
        ----------
        dynamic_pressure_pa : float
            Dynamic pressure q (taken as 0 when the airspeed is 0), Pa.
        airspeed_m_s : float
            True airspeed, m/s.
        """
        key = (float(dynamic_pressure_pa), float(airspeed_m_s))
        if key not in self._conditions:
            q = key[0] if key[1] > 0.0 else 0.0
            self._conditions[key] = replace(self.params.actuator, condition=FlightCondition(
                airspeed_m_s=key[1], dynamic_pressure_pa=q))
        return self._conditions[key]

    def load_pressure_psi(self, rod_in: float, velocity_in_per_s: float,
                          p: ActuatorParams) -> float:
        """P_L holding the hinge load, its damping, the seal damping and the Coulomb friction
        at (x, v).

        Parameters
        ----------
        rod_in : float
            Rod position from mid stroke, in.
        velocity_in_per_s : float
            Rod velocity, in/s.
        p : ActuatorParams
            The actuator at the flight condition (``at_condition``).
        """
        arm = moment_arm_in(rod_in, p.kinematics)
        force = (p.hinge_stiffness_inlb_per_rad * surface_angle_rad(rod_in, p.kinematics) / arm
                 + (p.hinge_damping_inlb_s_per_rad / arm ** 2 + p.rod_damping_lbf_s_per_in)
                 * velocity_in_per_s
                 + p.coulomb_friction_lbf * math.tanh(velocity_in_per_s
                                                      / p.friction_velocity_in_per_s))
        return force / p.piston_area_in2

    def compliance_in_per_psi(self, rod_in: float, p: ActuatorParams) -> float:
        """A / K_oil: how far the rod is behind the flow per psi of load pressure.

        Parameters
        ----------
        rod_in : float
            Rod position from mid stroke, in.
        p : ActuatorParams
            The actuator (piston area, chamber volume, bulk modulus).
        """
        a = p.piston_area_in2
        return 1.0 / (p.bulk_modulus_psi * a * (1.0 / (p.chamber_volume_in3 + a * rod_in)
                                                + 1.0 / (p.chamber_volume_in3 - a * rod_in)))

    def rod_velocity_in_per_s(self, spool_in: float, load_psi: float, rod_in: float,
                              p: ActuatorParams) -> float:
        """(Q1 - C_l P_L) / A at the quasi-static pressures: the plant's chamber-1 equation
        at v = 0 times V1 / (beta A).

        Parameters
        ----------
        spool_in : float
            Spool position, in.
        load_psi : float
            Load pressure P_L = P1 - P2, psi.
        rod_in : float
            Rod position from mid stroke, in.
        p : ActuatorParams
            The actuator at the flight condition (``at_condition``).
        """
        mid = 0.5 * (p.supply_pressure_psi + p.return_pressure_psi)
        rates = hydraulic_derivatives(mid + 0.5 * load_psi, mid - 0.5 * load_psi, rod_in, 0.0,
                                      spool_in, p)
        v1 = p.chamber_volume_in3 + p.piston_area_in2 * rod_in
        return float(rates[0]) * v1 / (p.bulk_modulus_psi * p.piston_area_in2)

    def step(self, state: np.ndarray, current_ma: float, p: ActuatorParams) -> np.ndarray:
        """The state one period later, the current ``current_ma`` held over it.

        Parameters
        ----------
        state : np.ndarray
            The model's state (layout ``MODEL_STATE``).
        current_ma : float
            The commanded current held over the period (limited to the amplifier's), mA.
        p : ActuatorParams
            The actuator at the flight condition (``at_condition``).
        """
        i = min(max(float(current_ma), -p.current_limit_ma), p.current_limit_ma)
        z, rod = state[:3], state[_ROD]
        spool_mean = float(self._c_mean @ z) + self._d_mean * i
        v = self.rod_velocity_in_per_s(spool_mean, self.load_pressure_psi(rod, state[_VEL], p),
                                       rod, p)
        stroke = p.kinematics.stroke_in
        out = np.empty(MODEL_SIZE)
        out[:3] = self._phi @ z + self._gamma * i
        out[_FLOW] = min(max(state[_FLOW] + self.period_s * (v + state[_BIAS]), -stroke),
                         stroke)
        out[_BIAS] = state[_BIAS]
        out[_VEL] = v
        out[_ROD] = min(max(out[_FLOW] - self.compliance_in_per_psi(rod, p)
                            * self.load_pressure_psi(rod, v, p), -stroke), stroke)
        out[_PREV], out[_PREV2] = rod, state[_PREV]
        return out

    def predicted(self, state: np.ndarray) -> float:
        """What the sensor reads now: the rod ``delay`` periods ago (linear between the
        stored positions).

        Parameters
        ----------
        state : np.ndarray
            The model's state (layout ``MODEL_STATE``).
        """
        history = (state[_ROD], state[_PREV], state[_PREV2])
        k = int(math.floor(self._delay))
        frac = self._delay - k
        return (1.0 - frac) * history[k] + frac * history[k + 1] if frac > 0 else history[k]

    def aligning(self, t: float) -> bool:
        """Whether ``t`` [s] is within the alignment after power-up.

        Parameters
        ----------
        t : float
            Time since power-up, s.
        """
        return t < self.params.alignment_s - 1e-9

    def correction_gains(self, t: float) -> tuple[float, float]:
        """(position gain, velocity-bias gain [1/s]) per step at time ``t``.

        Parameters
        ----------
        t : float
            Time since power-up, s.
        """
        return self._gains[0 if self.aligning(t) else 1]

    def correct(self, state: np.ndarray, residual_in: float, t: float) -> np.ndarray:
        """The rod's estimate (and its history) and the velocity bias moved by the
        correction's gains at ``t`` times the residual.

        Parameters
        ----------
        state : np.ndarray
            The model's state (layout ``MODEL_STATE``).
        residual_in : float
            The residual r, measured minus predicted position, in.
        t : float
            Time since power-up, s.
        """
        out = state.copy()
        g_position, g_bias = self.correction_gains(t)
        out[[_ROD, _FLOW, _PREV, _PREV2]] += g_position * residual_in
        out[_BIAS] += g_bias * residual_in
        return out


def _prediction_delay(sensor: SensorModel, period_s: float) -> float:
    """How many periods before t_k the sensor's reading at t_k describes the rod: 0 for the
    ideal sensor; the window's centre, delay_samples - window / 2T, for the acquisition."""
    if sensor.kind == "ideal":
        return 0.0
    delay = sensor.delay_samples - 0.5 * sensor.window_s / period_s
    if not 0.0 <= delay < 2.0:
        raise ParameterError("sensor delay", delay * period_s, "is invalid: the model keeps "
                             f"two periods of history ({2 * period_s:g} s)", "s")
    return delay


def model_state_at_rest() -> np.ndarray:
    """At rest at mid stroke (the loop's rest state)."""
    return np.zeros(MODEL_SIZE)
