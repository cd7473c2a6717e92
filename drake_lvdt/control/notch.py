"""PID with a discrete notch filter at the actuator's load resonance, on the measured position.

    u = PID(r - N(z) y),    N(z) = scipy.signal.iirnotch(f_n, Q, fs = 1 / Ts)

A structural-mode notch in the feedback path: the command is not filtered, the sensed
position is, so the loop gain at the hydraulic mode drops while the response to commands keeps
the PID's. Design reasoning and limits (the notch cannot add damping): ``docs/controllers.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.signal import iirnotch, tf2ss

from drake_lvdt.control.controller import Controller
from drake_lvdt.control.discrete_law import add_discrete_law
from drake_lvdt.control.pid import RATED_CURRENT_MA, PidParams
from drake_lvdt.control.pid import linear_model as pid_law
from drake_lvdt.numerics import lti
from drake_lvdt.validation import check_instance, check_open_range, check_range


@dataclass(frozen=True)
class NotchParams(Controller, name="pid_notch", label="PID + notch at the hydraulic mode",
                  color="tab:purple",
                  doc="PID with a discrete notch at the load resonance on the measurement"):
    """The PID (eq. 3.45; its own gains) and the notch's centre and quality factor. The
    default centre is the load resonance at mid stroke, 45.6 Hz (``analyze``: 45.57 Hz at the
    sizing condition, 45.4 Hz by Merritt's closed form, 44 Hz on the ground); Q = 1 makes it
    wide enough (-3 dB from 28 to 74 Hz) for the 41-56 Hz the mode spans over trim and flight
    condition.

    Parameters
    ----------
    pid : PidParams
        The PID (its own gains).
    notch_hz : float
        Centre of the notch, Hz.
    quality : float
        Quality factor Q of the notch.
    """

    pid: PidParams = field(default_factory=PidParams)
    notch_hz: float = 45.6
    quality: float = 1.0

    def __post_init__(self):
        check_instance("pid", self.pid, PidParams)
        check_open_range("notch_hz", self.notch_hz, 0.0, 0.5 / self.pid.period_s, "Hz")
        check_range("quality", self.quality, 0.1, 100.0)

    @property
    def period_s(self) -> float:
        return self.pid.period_s

    def linear_model(self, current_limit_ma: float = RATED_CURRENT_MA):
        """The PID's law with the notch on its measured-position input (``discrete_law.INPUTS``):
        states [notch 2, PID 3]."""
        notch = notch_filter(self.notch_hz, self.quality, self.period_s)
        # Inputs [r, y, p, w] -> [r, N y, p, w] -> PID.
        pre = lti.append(lti.append(lti.gain([[1.0]]), notch), lti.gain(np.eye(2)))
        return lti.series(pre, pid_law(self.pid, current_limit_ma))

    def add(self, builder, prefix: str, current_limit_ma: float) -> dict:
        return add_discrete_law(builder, self.linear_model(current_limit_ma), self.period_s,
                                current_limit_ma, prefix)


def notch_filter(notch_hz: float, quality: float, period_s: float):
    """N(z) as a state-space model (A, B, C, D): scipy's second-order IIR notch (unity gain
    at DC and Nyquist, zero at ``notch_hz``).

    Parameters
    ----------
    notch_hz : float
        Centre of the notch, Hz.
    quality : float
        Quality factor Q.
    period_s : float
        Sample period, s.
    """
    b, a = iirnotch(notch_hz, quality, fs=1.0 / period_s)
    return tuple(np.atleast_2d(m) for m in tf2ss(b, a))
