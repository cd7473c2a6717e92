"""The parts of the structured servo laws (``dpf_analog``, ``dpf_digital``, ``degraded``):
each a small discrete (or, for an analog pressure feedback, continuous) state-space model, so
the Drake block (``control.supervised``) steps the same matrices the analysis composes
(``compose_law``: the ``discrete_law`` form, inputs r, y, p, w).

Position path, on the error e = r_lim - y (r_lim the rate-limited rod command):

    e_f = LP(z) e         second-order low-pass (Tustin of w^2 / (s^2 + 2 zeta w s + w^2)),
                          or e_f = e; it lowers the loop gain at the load resonance
    u_pd = PD(z) e_f      eq. 3.45 without its integrator: Kp + Kd N / (1 + N Ts/2 (z+1)/(z-1))
    u_l = dKp (e - sat(e))  a large-error gain beyond |e| = ``large_error_in`` (a dead zone:
                          zero in the small-signal regime, so not in the linear law)
    u_i = I(z) e_f        eq. 3.45's Tustin integrator, I[k] = I[k-1] + Ki Ts/2 (e[k] + e[k-1]),
                          a part of its own so the block can gate its input (conditional
                          integration, the anti-windup: ``control.supervised``); its
                          back-calculation input w (Kb Ts w[k]) is kept for eq. 3.45's form,
                          with Kb = 0 in these laws

Pressure path (``PressureFeedbackPath``), on the reading p of P1 - P2 [psi]:

    u_p = -K s(y) F p,    F(s) = HP(s) LP(s),  HP s/(s + w_h) or s^2/(s^2 + sqrt2 w_h s + w_h^2)

F by Tustin for a digital feedback (at the law's sampling instant, after the transducers'
anti-alias filter), or as it is for an analog one (``analog_law``: continuous, in the servo
amplifier). s(y) = 1 - (y / y_0)^2 schedules the gain on the measured rod: the pressure loop's
gain is proportional to beta (1/V1 + 1/V2) = 2 beta V0 / (V0^2 - A^2 y^2), so s(y) with
y_0 = V0 / A keeps it independent of the stroke (y_0 = 4.489 in for B15's 10.45 in^3 and
2.328 in^2; None: no schedule).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import tf2ss

from drake_lvdt.control.discrete_law import P, R, W, Y
from drake_lvdt.control.pid import PidParams
from drake_lvdt.control.pid import linear_model as pid_law
from drake_lvdt.numerics import lti
from drake_lvdt.validation import (ParameterError, check_instance, check_positive,
                                   check_range)


@dataclass(frozen=True)
class PositionPath:
    """The position part of a structured law (module docstring).

    Parameters
    ----------
    pid : PidParams
        The PID (eq. 3.45) of the position path.
    error_lowpass_hz : float | None
        Natural frequency of the second-order low-pass LP on the error, Hz; None: no low-pass.
    error_lowpass_damping : float
        Damping ratio of LP.
    integrator_band_in : float | None
        The integrator integrates only while |e| is within this band, in; None: always.
    command_rate_limit_in_per_s : float | None
        Rate limit on the rod command, in/s; None: none.
    large_error_gain_ma_per_in : float
        The extra gain dKp beyond |e| = ``large_error_in``, mA/in (0: none).
    large_error_in : float
        Error beyond which the large-error gain acts, in.
    """

    pid: PidParams = field(default_factory=lambda: PidParams(
        kd=0.095, ki=60.0, back_calculation_gain_per_s=0.0))
    error_lowpass_hz: float | None = None
    error_lowpass_damping: float = 0.7
    integrator_band_in: float | None = 0.02        # 0.17 deg of surface at mid stroke
    command_rate_limit_in_per_s: float | None = None
    # Large-error gain: Kp + dKp for the part of |e| beyond ``large_error_in`` (a dead-zone
    # gain, inactive in the small-signal regime): a faster approach out of a saturated slew.
    large_error_gain_ma_per_in: float = 0.0
    large_error_in: float = 0.05

    def __post_init__(self):
        check_instance("pid", self.pid, PidParams)
        if self.error_lowpass_hz is not None:
            check_range("error_lowpass_hz", self.error_lowpass_hz, 1e-3,
                        0.45 / self.pid.period_s, "Hz")
        check_range("error_lowpass_damping", self.error_lowpass_damping, 0.1, 2.0)
        if self.integrator_band_in is not None:
            check_positive("integrator_band_in", self.integrator_band_in, "in")
        if self.command_rate_limit_in_per_s is not None:
            check_positive("command_rate_limit_in_per_s", self.command_rate_limit_in_per_s,
                           "in/s")
        check_range("large_error_gain_ma_per_in", self.large_error_gain_ma_per_in, 0.0, 500.0,
                    "mA/in")
        check_positive("large_error_in", self.large_error_in, "in")


@dataclass(frozen=True)
class PressureFeedbackPath:
    """Dynamic pressure feedback, -K s(y) HP LP on the load-pressure reading.

    Parameters
    ----------
    gain_ma_per_psi : float
        Feedback gain K, mA/psi.
    highpass_hz : float
        Corner w_h of the high-pass HP, Hz.
    highpass_order : int
        Order of HP, 1 or 2.
    lowpass_hz : float | None
        Corner of the first-order low-pass LP, Hz; None: none.
    schedule_rod_in : float | None
        y_0 of the gain schedule s(y) = 1 - (y / y_0)^2, in; None: no schedule.
    """

    gain_ma_per_psi: float = 0.00175
    highpass_hz: float = 15.0
    highpass_order: int = 1
    lowpass_hz: float | None = None
    schedule_rod_in: float | None = 4.489

    def __post_init__(self):
        check_range("gain_ma_per_psi", self.gain_ma_per_psi, 0.0, 1.0, "mA/psi")
        check_range("highpass_hz", self.highpass_hz, 1e-3, 1e3, "Hz")
        if self.highpass_order not in (1, 2):
            raise ParameterError("highpass_order", self.highpass_order, "is invalid: 1 or 2")
        if self.lowpass_hz is not None:
            check_range("lowpass_hz", self.lowpass_hz, 1.0, 1e4, "Hz")
        if self.schedule_rod_in is not None:
            check_positive("schedule_rod_in", self.schedule_rod_in, "in")

    def schedule(self, rod_in: float) -> float:
        """s(y) = 1 - (y / y_0)^2, kept >= 0.05 (module docstring).

        Parameters
        ----------
        rod_in : float
            Measured rod position y, in.
        """
        if self.schedule_rod_in is None:
            return 1.0
        return max(0.05, 1.0 - (rod_in / self.schedule_rod_in) ** 2)

    def filter_tf(self):
        """F(s) = HP(s) LP(s) as (num, den), highest power first."""
        w = 2.0 * math.pi * self.highpass_hz
        if self.highpass_order == 1:
            num, den = np.array([1.0, 0.0]), np.array([1.0, w])
        else:
            num, den = np.array([1.0, 0.0, 0.0]), np.array([1.0, math.sqrt(2.0) * w, w * w])
        if self.lowpass_hz is not None:
            wl = 2.0 * math.pi * self.lowpass_hz
            num, den = num * wl, np.polymul(den, [1.0, wl])
        return num, den


def _ss(num, den) -> tuple:
    return tuple(np.atleast_2d(np.asarray(m, dtype=float)) for m in tf2ss(num, den))


def error_lowpass(path: PositionPath, period_s: float):
    """LP(z), or a unit gain.

    Parameters
    ----------
    path : PositionPath
        The position path.
    period_s : float
        Sample period, s.
    """
    if path.error_lowpass_hz is None:
        return lti.gain([[1.0]])
    w = 2.0 * math.pi * path.error_lowpass_hz
    return _ss(*lti.tustin([w * w], [1.0, 2.0 * path.error_lowpass_damping * w, w * w],
                           period_s))


def pd_part(path: PositionPath, current_limit_ma: float):
    """Eq. 3.45 without its integrator: input e_f, output [mA], states [e previous,
    derivative] (``pid.linear_model`` with Ki = 0, its constant integrator state dropped).

    Parameters
    ----------
    path : PositionPath
        The position path (its PID).
    current_limit_ma : float
        The output limit, mA.
    """
    from dataclasses import replace
    a, b, c, d = pid_law(replace(path.pid, ki=0.0, back_calculation_gain_per_s=0.0),
                         current_limit_ma)
    return a[1:, 1:], b[1:, :1], c[:, 1:], d[:, :1]


def integrator_part(path: PositionPath):
    """I(z): inputs [e_f, w], state [I, e_f previous], output I[k] (module docstring).

    Parameters
    ----------
    path : PositionPath
        The position path (its PID's Ki, Kb and period).
    """
    ts, ki = path.pid.period_s, path.pid.ki
    c, kb = ki * ts / 2.0, path.pid.back_calculation_gain * ts
    a = np.array([[1.0, c], [0.0, 0.0]])
    b = np.array([[c, kb], [1.0, 0.0]])
    return a, b, np.array([[1.0, c]]), np.array([[c, kb]])


def digital_pressure_part(path: PressureFeedbackPath, period_s: float):
    """-K F(z) (Tustin) on the (scheduled) reading: input p [psi], output [mA].

    Parameters
    ----------
    path : PressureFeedbackPath
        The pressure feedback.
    period_s : float
        Sample period, s.
    """
    a, b, c, d = _ss(*lti.tustin(*path.filter_tf(), period_s))
    return a, b, -path.gain_ma_per_psi * c, -path.gain_ma_per_psi * d


def analog_law(path: PressureFeedbackPath, rod_in: float = 0.0):
    """-K s(y) F(s), continuous: the reading [psi] in, the current it adds [mA] out.

    Parameters
    ----------
    path : PressureFeedbackPath
        The pressure feedback.
    rod_in : float
        Rod position the schedule s(y) is taken at, in.
    """
    a, b, c, d = _ss(*path.filter_tf())
    k = -path.gain_ma_per_psi * path.schedule(rod_in)
    return a, b, k * c, k * d


def compose_law(position: PositionPath, current_limit_ma: float, pressure=None):
    """The whole law in the ``discrete_law`` form: inputs [r, y, p, w], states [LP, PD,
    integrator, (pressure)], output the current [mA] (``pressure``: a part from p, e.g.
    ``digital_pressure_part``, or None). The rate limit and the integrator's gate are
    inactive in the small-signal regime.

    Parameters
    ----------
    position : PositionPath
        The position path.
    current_limit_ma : float
        The output limit, mA.
    pressure : tuple or None
        A part from the load pressure p, (A, B, C, D) with p [psi] in and mA out (e.g.
        ``digital_pressure_part``), or None.
    """
    lp = error_lowpass(position, position.pid.period_s)
    # [r, y, p, w] -> [e, w, p]
    pick = np.array([[1.0, -1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 1.0, 0.0]])
    # [e, w, p] -> [e_f, w, p]
    law = lti.series(lti.gain(pick), lti.append(lp, lti.gain(np.eye(2))))
    # [e_f, w, p] -> [u_pd, u_i, u_p]
    split = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    parts = lti.append(pd_part(position, current_limit_ma), integrator_part(position))
    parts = lti.append(parts, pressure if pressure is not None else lti.gain([[0.0]]))
    law = lti.series(law, lti.series(lti.gain(split), parts))
    return lti.series(law, lti.gain([[1.0, 1.0, 1.0]]))


def with_numbers(law, numbers: dict):
    """A structured DPF law (``DpfLawFields``) with the seven numbers the design tunes:
    ``kp_ma_per_in``, ``kd``, ``ki`` [mA/in, mA s/in, mA/(in s)], ``gain_ma_per_kpsi``
    [mA / 1000 psi], ``highpass_hz``, ``lowpass_hz``, ``error_lowpass_hz`` [Hz].

    Parameters
    ----------
    law : DpfLawFields
        The structured DPF law.
    numbers : dict
        The seven numbers by name (above).
    """
    from dataclasses import replace
    pid = replace(law.position.pid, kp_ma_per_in=numbers["kp_ma_per_in"], kd=numbers["kd"],
                  ki=numbers["ki"])
    position = replace(law.position, pid=pid, error_lowpass_hz=numbers["error_lowpass_hz"])
    pressure = replace(law.pressure, gain_ma_per_psi=numbers["gain_ma_per_kpsi"] * 1e-3,
                       highpass_hz=numbers["highpass_hz"], lowpass_hz=numbers["lowpass_hz"])
    return replace(law, position=position, pressure=pressure)


@dataclass(frozen=True)
class DpfLawFields:
    """The fields a structured DPF law's parameters share (each controller's dataclass derives
    from it with its own defaults): the digital position law, the pressure feedback, the
    transducers, the computation delay (nominal; the robustness set varies it) and the
    fallback law.

    Parameters
    ----------
    position : PositionPath
        The digital position law.
    pressure : PressureFeedbackPath
        The pressure feedback.
    transducer : PressureTransducerParams
        The chamber-pressure transducers.
    computation_delay_s : float
        Delay from the sampling of the inputs to the change of the current, s, below the period.
    fallback : PositionPath
        The position law used once the transducers' monitor has failed.
    """

    position: PositionPath = field(default_factory=PositionPath)
    pressure: PressureFeedbackPath = field(default_factory=PressureFeedbackPath)
    transducer: object = None
    computation_delay_s: float = 0.5e-3
    fallback: PositionPath = field(default_factory=PositionPath)

    def __post_init__(self):
        from drake_lvdt.sensor.pressure_transducer import PressureTransducerParams
        check_instance("position", self.position, PositionPath)
        check_instance("pressure", self.pressure, PressureFeedbackPath)
        check_instance("transducer", self.transducer, PressureTransducerParams)
        check_instance("fallback", self.fallback, PositionPath)
        check_range("computation_delay_s", self.computation_delay_s, 0.0,
                    0.999 * self.period_s, "s")

    @property
    def period_s(self) -> float:
        return self.position.pid.period_s
