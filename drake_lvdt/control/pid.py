"""Discrete PID of Ballesteros (2015), eq. 3.45, Table 3.9.

    U(z) = ( Kp + Ki Ts/2 (z+1)/(z-1) + Kd N / (1 + N Ts/2 (z+1)/(z-1)) ) E(z)      (eq. 3.45)

Units: the error is in inches of ROD travel (rod command minus measured rod position) and the
output is servovalve current in mA, so Kp is in mA/in, Ki in mA/(in s), Kd in mA s/in, N in
1/s. (With Kp = 60 mA/in, 10 mA saturates for errors above 0.17 in, about 1.5 deg of surface:
the step response is rate-limited for most of its travel, which is what the dissertation's
651 ms settling implies; an error in degrees would give a loop an order of magnitude faster.)

Both the integrator and the derivative filter use the trapezoidal (Tustin) operator exactly as
written. The derivative term, D(z) = Kd N (z-1) / ((1+a) z - (1-a)) with a = N Ts/2, is the
recursion

    (1+a) d[k] = (1-a) d[k-1] + Kd N (e[k] - e[k-1]).

Anti-windup (Section 3.5.2, "decreases the integral term when the control variable surpasses
the actuator limits") is back-calculation (Astrom & Hagglund, "Advanced PID Control", ISA 2006,
Sec. 3.5): the integrator also integrates Kb (u_sat - u). To avoid the algebraic loop a
trapezoidal rule would create, the correction uses the previous sample's excess (forward
Euler). Kb = 1/Tt with the tracking time Tt = sqrt(Ti Td) (their rule of thumb, Ti = Kp/Ki,
Td = Kd/Kp), unless given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder

from drake_lvdt.control.controller import Controller
from drake_lvdt.control.discrete_law import add_discrete_law
from drake_lvdt.validation import ParameterError, check_nonnegative, check_positive

PID_STATE_SIZE = 4
#: The servo amplifier's rated current (Ballesteros 2015): the default output limit. In the
#: loop the limit is the actuator's ``current_limit_ma`` (one source, passed in by the loop).
RATED_CURRENT_MA = 10.0


@dataclass(frozen=True)
class PidParams(Controller, name="pid", label="PID, eq. 3.45 (Table 3.9)", color="k",
                doc="the dissertation's discrete PID with filtered derivative"):
    """Table 3.9 gains; error in inches of rod travel, output in mA. The dissertation's
    controller and the reproduction default (``Ki = 1e-6`` is an integral time of 6e7 s: no
    integral action, as printed).

    Parameters
    ----------
    kp_ma_per_in : float
        Proportional gain Kp, mA/in.
    ki : float
        Integral gain Ki, mA/(in s).
    kd : float
        Derivative gain Kd, mA s/in.
    derivative_filter_n : float
        Derivative filter N, 1/s (N period_s < 2).
    period_s : float
        Sample period Ts, s.
    back_calculation_gain_per_s : float | None
        Back-calculation anti-windup gain Kb, 1/s; None: sqrt(Ki / Kd).
    """

    kp_ma_per_in: float = 60.0
    ki: float = 1e-6                         # mA / (in s)
    kd: float = 0.5                          # mA s / in
    derivative_filter_n: float = 100.0       # N, 1/s
    period_s: float = 0.002                  # Ts, 500 Hz (CLAW_rate, Section 3.4)
    # Back-calculation gain Kb [1/s]; None -> 1/sqrt(Ti Td) = sqrt(Ki/Kd) (Astrom & Hagglund).
    back_calculation_gain_per_s: float | None = None

    def __post_init__(self):
        check_nonnegative("kp_ma_per_in", self.kp_ma_per_in, "mA/in")
        check_nonnegative("ki", self.ki, "mA/(in s)")
        check_nonnegative("kd", self.kd, "mA s/in")
        check_positive("derivative_filter_n", self.derivative_filter_n, "1/s")
        check_positive("period_s", self.period_s, "s")
        if self.back_calculation_gain_per_s is not None:
            check_nonnegative("back_calculation_gain_per_s",
                              self.back_calculation_gain_per_s, "1/s")
        if self.derivative_filter_n * self.period_s >= 2.0:
            raise ParameterError("derivative_filter_n", self.derivative_filter_n,
                                 f"is invalid: N * period_s must be < 2 for a stable Tustin "
                                 f"derivative filter (period_s = {self.period_s} s)", "1/s")

    @property
    def back_calculation_gain(self) -> float:
        """Kb [1/s]."""
        if self.back_calculation_gain_per_s is not None:
            return self.back_calculation_gain_per_s
        if self.ki == 0.0 or self.kd == 0.0:
            return 0.0
        return math.sqrt(self.ki / self.kd)

    def linear_model(self, current_limit_ma: float = RATED_CURRENT_MA):
        return linear_model(self, current_limit_ma)

    def add(self, builder, prefix: str, current_limit_ma: float) -> dict:
        return add_discrete_pid(builder, self, prefix, current_limit_ma)


def pid_initial_state() -> np.ndarray:
    """Zero integrator, zero previous error, derivative and excess."""
    return np.zeros(PID_STATE_SIZE)


def pid_step(state, error_in: float, params: PidParams = PidParams(),
             current_limit_ma: float = RATED_CURRENT_MA):
    """One controller sample. Returns ``(new_state, current_ma)``.

    ``state`` is [integrator mA, previous error in, previous derivative term mA, previous
    saturation excess u_sat - u mA].

    Parameters
    ----------
    state : array_like
        [integrator mA, previous error in, previous derivative term mA, previous saturation excess
        mA].
    error_in : float
        This sample's error r - y, in.
    params : PidParams
        The PID.
    current_limit_ma : float
        The output limit, mA.
    """
    *new_state, u_sat = PidCoefficients(params, current_limit_ma).step(
        *(float(v) for v in state), float(error_in))
    return np.array(new_state), u_sat


class PidCoefficients:
    """Eq. 3.45's constants, computed once: used by ``pid_step``, the Drake blocks
    (``add_discrete_pid``) and the sampled-data model (``linear_model``).

    ``ki_half`` = Ki Ts / 2 (Tustin integrator), ``d_pole`` = (1 - a) / (1 + a) and
    ``d_gain`` = Kd N / (1 + a) with a = N Ts / 2 (Tustin-filtered derivative), ``kb_ts`` =
    Kb Ts (back-calculation), ``lim`` the output limit [mA].

    Parameters
    ----------
    params : PidParams
        The PID.
    current_limit_ma : float
        The output limit, mA.
    """

    def __init__(self, params: PidParams, current_limit_ma: float = RATED_CURRENT_MA):
        check_positive("current_limit_ma", current_limit_ma, "mA")
        ts, n = params.period_s, params.derivative_filter_n
        a = n * ts / 2.0
        self.kp = params.kp_ma_per_in
        self.ki_half = params.ki * ts / 2.0
        self.kb_ts = params.back_calculation_gain * ts
        self.d_pole = (1.0 - a) / (1.0 + a)
        self.d_gain = params.kd * n / (1.0 + a)
        self.lim = current_limit_ma

    def step(self, integ, e_prev, d_prev, excess_prev, e):
        # Tustin integral, plus back-calculation of last sample's excess.
        """One sample of eq. 3.45: (integrator mA, error in, derivative term mA, saturation excess
        mA, saturated current mA).

        Parameters
        ----------
        integ : float
            Integrator after the previous sample, mA.
        e_prev : float
            Previous error, in.
        d_prev : float
            Previous derivative term, mA.
        excess_prev : float
            Previous saturation excess u_sat - u, mA.
        e : float
            This sample's error, in.
        """
        integ = integ + self.ki_half * (e + e_prev) + self.kb_ts * excess_prev
        # Tustin-filtered derivative, eq. 3.45: (1+a) d[k] = (1-a) d[k-1] + Kd N (e[k]-e[k-1]).
        d = self.d_pole * d_prev + self.d_gain * (e - e_prev)
        u = self.kp * e + integ + d
        u_sat = min(max(u, -self.lim), self.lim)
        return integ, e, d, u_sat - u, u_sat


def add_discrete_pid(builder, params: PidParams = PidParams(), prefix: str = "",
                     current_limit_ma: float = RATED_CURRENT_MA) -> dict:
    """Eq. 3.45 sampled every ``period_s`` (offset 0), as Drake C++ blocks added to
    ``builder`` (names prefixed by ``prefix``), so the 500 Hz event costs no Python: the law
    :func:`linear_model` through ``discrete_law.add_discrete_law`` (its state [integrator,
    e[k-1], d[k-1]] and the last unsaturated output u[k-1]; the saturation excess of the last
    sample feeds the back-calculation).

    Returns the ports ``{"rod_position_command": in [in], "measured_rod_position": in [in],
    "servo_current": out [mA]}``; the current is held between samples (no direct
    feedthrough).

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the blocks are added to.
    params : PidParams
        The PID.
    prefix : str
        Prefix of the blocks' names.
    current_limit_ma : float
        The output limit, mA.
    """
    return add_discrete_law(builder, linear_model(params, current_limit_ma), params.period_s,
                            current_limit_ma, prefix)


class DiscretePid(Diagram):
    """``add_discrete_pid`` as a Diagram with those ports (the loop adds the blocks itself).

    Parameters
    ----------
    params : PidParams
        The PID.
    current_limit_ma : float
        The output limit, mA.
    """

    def __init__(self, params: PidParams = PidParams(),
                 current_limit_ma: float = RATED_CURRENT_MA):
        super().__init__()
        self._params = params
        builder = DiagramBuilder()
        ports = add_discrete_pid(builder, params, current_limit_ma=current_limit_ma)
        for name in ("rod_position_command", "measured_rod_position"):
            builder.ExportInput(ports[name], name)
        builder.ExportOutput(ports["servo_current"], "servo_current")
        builder.BuildInto(self)

    @property
    def params(self) -> PidParams:
        return self._params


def linear_model(params: PidParams = PidParams(), current_limit_ma: float = RATED_CURRENT_MA):
    """Eq. 3.45 as the discrete law of ``discrete_law`` (inputs r, y, p, w; e = r - y):
    state [integrator mA, previous error in, previous derivative mA], output current [mA]:

        I[k]  = I[k-1] + c (e[k] + e[k-1]) + Kb Ts w[k],    c = Ki Ts / 2
        d[k]  = p d[k-1] + g (e[k] - e[k-1]),                p = (1-a)/(1+a), g = Kd N / (1+a)
        u[k]  = Kp e[k] + I[k] + d[k]

    (w the previous sample's saturation excess; the load pressure is not used). The same
    numbers as ``pid_step``, summed in the same order.

    Parameters
    ----------
    params : PidParams
        The PID.
    current_limit_ma : float
        The output limit, mA.
    """
    k = PidCoefficients(params, current_limit_ma)
    c, g, r, kb = k.ki_half, k.d_gain, k.d_pole, k.kb_ts
    a = np.array([[1.0, c, 0.0], [0.0, 0.0, 0.0], [0.0, -g, r]])
    b = np.array([[c, -c, 0.0, kb], [1.0, -1.0, 0.0, 0.0], [g, -g, 0.0, 0.0]])
    out = np.array([[1.0, c - g, r]])
    du = c + g + k.kp
    d = np.array([[du, -du, 0.0, kb]])
    return a, b, out, d


@dataclass(frozen=True)
class TunedPidParams(PidParams, name="pid_tuned", label="PID, Kd 0.095", color="tab:blue",
                     doc="eq. 3.45 with the derivative gain lowered for the load resonance"):
    """Eq. 3.45 with a lower derivative gain, Kd = 0.095 mA s/in (Table 3.9: 0.5): the PID's
    high-frequency gain Kp + Kd N falls from 110 to 69.5 mA/in, which at the 45 Hz load
    resonance is what sets the gain margin; the phase margin at the 6 Hz crossover barely
    moves (``docs/controllers.md``)."""

    kd: float = 0.095
