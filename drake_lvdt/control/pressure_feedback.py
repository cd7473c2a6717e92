"""PID with digital dynamic pressure feedback (DPF): the load pressure, high-passed, fed back
to the servo current at the control rate.

    u = PID(r - y) - K_p HP(z) (P1 - P2),    HP(s) = s / (s + w_c), Tustin at Ts

Design reasoning: ``docs/controllers.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drake_lvdt.control.controller import Controller
from drake_lvdt.control.discrete_law import P, add_discrete_law
from drake_lvdt.control.pid import RATED_CURRENT_MA, PidParams, TunedPidParams
from drake_lvdt.control.pid import linear_model as pid_law
from drake_lvdt.numerics import lti
from drake_lvdt.validation import check_instance, check_nonnegative, check_open_range


@dataclass(frozen=True)
class PressureFeedbackParams(Controller, name="pid_dpf", label="PID + dynamic pressure feedback",
                             color="tab:green", doc="PID with the load pressure high-passed "
                             "and fed back to the current"):
    """The PID (eq. 3.45; its own gains) plus the pressure feedback's gain and corner.

    Parameters
    ----------
    pid : PidParams
        The PID (eq. 3.45; its own gains).
    gain_ma_per_psi : float
        Pressure feedback gain K_p, mA/psi.
    corner_hz : float
        Corner of the high-pass HP, Hz.
    """

    pid: PidParams = field(default_factory=TunedPidParams)
    gain_ma_per_psi: float = 0.00175         # 1.75 mA per 1000 psi of load pressure
    corner_hz: float = 15.0                  # high-pass corner w_c / 2 pi

    def __post_init__(self):
        check_instance("pid", self.pid, PidParams)
        check_nonnegative("gain_ma_per_psi", self.gain_ma_per_psi, "mA/psi")
        check_open_range("corner_hz", self.corner_hz, 0.0, 0.5 / self.pid.period_s, "Hz")

    @property
    def period_s(self) -> float:
        return self.pid.period_s

    def linear_model(self, current_limit_ma: float = RATED_CURRENT_MA):
        """The PID's law plus -K_p HP(z) on the load-pressure input (``discrete_law.INPUTS``):
        states [PID 3, high-pass 1]."""
        pid = pid_law(self.pid, current_limit_ma)
        hp = high_pass(self.corner_hz, self.period_s)
        # Inputs [r, y, p, w] -> [PID's inputs; p]; outputs [u_pid, hp] -> u_pid - K_p hp.
        fan_out = np.vstack([np.eye(4), np.eye(4)[P]])
        law = lti.series(lti.gain(fan_out), lti.append(pid, hp))
        return lti.series(law, lti.gain([[1.0, -self.gain_ma_per_psi]]))

    def add(self, builder, prefix: str, current_limit_ma: float) -> dict:
        return add_discrete_law(builder, self.linear_model(current_limit_ma), self.period_s,
                                current_limit_ma, prefix)


def high_pass(corner_hz: float, period_s: float):
    """HP(z): s / (s + w_c) by Tustin, as a one-state model (A, B, C, D).

    Parameters
    ----------
    corner_hz : float
        Corner w_c / 2 pi, Hz.
    period_s : float
        Sample period, s.
    """
    num, den = lti.tustin([1.0, 0.0], [1.0, 2.0 * math.pi * corner_hz], period_s)
    # y[k] = -den1 y[k-1] + num0 p[k] + num1 p[k-1]; state: [num1 p - den1 y] of the last sample
    # (direct form II transposed).
    a = np.array([[-den[1]]])
    b = np.array([[num[1] - den[1] * num[0]]])
    return a, b, np.array([[1.0]]), np.array([[num[0]]])
