"""A random surface command with a turbulence-like spectrum (registry ``COMMANDS``:
``turbulence``).

The surface command of a flight-control law flying through turbulence follows the gusts; its
spectrum is modelled on the Dryden vertical-gust form (MIL-F-8785C, MIL-HDBK-1797):

    H(s) = (1 + sqrt(3) tau s) / (1 + tau s)^2,      tau = 1 / (2 pi corner_hz)

(tau = L / V for a scale length L at airspeed V), driven by white Gaussian noise from
``seed``, discretised at ``sample_period_s`` (zero-order hold, ``numerics.lti.zoh``), scaled
to ``rms_deg`` by the discrete filter's exact variance (its Lyapunov equation, not the
sample's), and clipped to the +-30 deg command range. The sequence is a function of its
parameters alone (the prefix of a longer draw is the shorter draw), held between samples,
zero before ``start_s``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_lyapunov
from scipy.signal import lfilter

from drake_lvdt.control.command import SURFACE_LIMIT_DEG, Command
from drake_lvdt.numerics.lti import zoh
from drake_lvdt.validation import check_int_at_least, check_nonnegative, check_positive, \
    check_range

#: Samples generated at a time (the sequence grows in blocks of this many).
_BLOCK = 5000


@dataclass(frozen=True)
class TurbulenceCommand(Command, name="turbulence", label="random (Dryden spectrum)",
                        doc="white noise through the Dryden vertical-gust form, scaled to "
                            "rms_deg"):
    """Dryden-shaped random command (module docstring).

    Parameters
    ----------
    rms_deg : float
        RMS of the command before the clipping, deg.
    corner_hz : float
        Corner frequency of the Dryden form, Hz.
    start_s : float
        Time the command starts, s.
    seed : int
        Seed of the white noise.
    sample_period_s : float
        Sample period of the sequence, s.
    """

    rms_deg: float = 5.0
    corner_hz: float = 0.5
    start_s: float = 0.2
    seed: int = 0
    sample_period_s: float = 0.002

    def __post_init__(self):
        check_range("rms_deg", self.rms_deg, 0.0, SURFACE_LIMIT_DEG / 3.0, "deg")
        check_range("corner_hz", self.corner_hz, 1e-3, 50.0, "Hz")
        check_nonnegative("start_s", self.start_s, "s")
        check_int_at_least("seed", self.seed, 0)
        check_positive("sample_period_s", self.sample_period_s, "s")

    def surface_deg(self, tau: float) -> float:
        k = int(math.floor(tau / self.sample_period_s + 1e-9))
        blocks = k // _BLOCK + 1
        return float(_sequence(self.rms_deg, self.corner_hz, self.seed, self.sample_period_s,
                               blocks)[k])


def dryden_filter(corner_hz: float, period_s: float):
    """(b, a) of the ZOH-discretised H(s) of the module docstring, and its output variance for
    unit white input.

    Parameters
    ----------
    corner_hz : float
        Corner frequency, Hz.
    period_s : float
        Sample period, s.
    """
    tau = 1.0 / (2.0 * math.pi * corner_hz)
    # controllable form of (1 + sqrt(3) tau s) / (tau^2 s^2 + 2 tau s + 1)
    a = np.array([[0.0, 1.0], [-1.0 / tau ** 2, -2.0 / tau]])
    b = np.array([[0.0], [1.0 / tau ** 2]])
    c = np.array([[1.0, math.sqrt(3.0) * tau]])
    phi, gamma = zoh(a, b, period_s)
    variance = (c @ solve_discrete_lyapunov(phi, gamma @ gamma.T) @ c.T).item()
    # the same system as a difference equation: (b_z, a_z) from its state space
    den = np.poly(phi)
    num = np.poly(phi - gamma @ c) - den        # C (zI - Phi)^-1 Gamma, strictly proper
    return num, den, variance


@functools.lru_cache(maxsize=32)
def _sequence(rms_deg: float, corner_hz: float, seed: int, period_s: float,
              blocks: int) -> np.ndarray:
    num, den, variance = dryden_filter(corner_hz, period_s)
    white = np.random.default_rng(seed).standard_normal(blocks * _BLOCK)
    y = lfilter(num, den, white) * (rms_deg / math.sqrt(variance))
    return np.clip(y, -SURFACE_LIMIT_DEG, SURFACE_LIMIT_DEG)

