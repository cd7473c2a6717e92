"""Surface command (Section 3.5, block 1 of Fig. 3.36) and the rod command it implies.

Ballesteros' command generator, modified in the dissertation to update at the control-law
rate (500 Hz). Profiles are pure functions of time; the Drake system samples them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_lvdt.actuator.kinematics import KinematicsParams, rod_in_from_surface_deg
from drake_lvdt.validation import check_choice, check_nonnegative, check_positive, check_range

SURFACE_LIMIT_DEG = 30.0      # commanded deflection range, Table 4.2
PROFILE_KINDS = ("step", "ramp", "sine", "doublet")


@dataclass(frozen=True)
class CommandProfile:
    """A surface command.

    step:    0 before ``start_s``, ``amplitude_deg`` after (default: 30 deg at 0.202 s, the
             dissertation's test).
    ramp:    from 0 at ``start_s`` at ``rate_deg_per_s`` (signed by the amplitude), holding at
             ``amplitude_deg``.
    sine:    amplitude_deg sin(2 pi f (t - start_s)) after ``start_s``.
    doublet: +amplitude for ``duration_s``, then -amplitude for ``duration_s``, then 0.
    """

    kind: str = "step"
    amplitude_deg: float = 30.0
    start_s: float = 0.202
    rate_deg_per_s: float = 40.0
    frequency_hz: float = 1.0
    duration_s: float = 0.5

    def __post_init__(self):
        check_choice("kind", self.kind, PROFILE_KINDS)
        check_range("amplitude_deg", self.amplitude_deg,
                    -SURFACE_LIMIT_DEG, SURFACE_LIMIT_DEG, "deg")
        check_nonnegative("start_s", self.start_s, "s")
        check_positive("rate_deg_per_s", self.rate_deg_per_s, "deg/s")
        check_positive("frequency_hz", self.frequency_hz, "Hz")
        check_positive("duration_s", self.duration_s, "s")


def command_deg(t: float, profile: CommandProfile = CommandProfile()) -> float:
    """Surface command [deg] at time ``t`` [s]."""
    tau = t - profile.start_s
    a = profile.amplitude_deg
    if tau < 0.0:
        return 0.0
    if profile.kind == "step":
        return a
    if profile.kind == "ramp":
        return math.copysign(min(profile.rate_deg_per_s * tau, abs(a)), a)
    if profile.kind == "sine":
        return a * math.sin(2.0 * math.pi * profile.frequency_hz * tau)
    # doublet
    if tau < profile.duration_s:
        return a
    if tau < 2.0 * profile.duration_s:
        return -a
    return 0.0


class SurfaceCommand(Diagram):
    """Samples ``command_deg`` every ``period_s`` (offset 0) and holds it, as the rod travel it
    needs (eq. 4.5 solved for x_p), so that the PID compares rod positions.

    Output ``rod_position_command`` [in]. A consumer updated at a sample instant t_k (the PID)
    sees the sample of t_(k-1), held since the previous tick, so a step at 0.202 s reaches
    the current command at 0.204 s: one frame of transport delay, as in a latched command
    bus. Before t = T the output is zero.

    One C++ block, so the 500 Hz command costs no Python and no event: a TrajectorySource of
    the samples as a piecewise-constant trajectory that takes the sample of t_(k-1) half-way
    into the interval before t_k (readers at t_k never sit on a break). Samples run to
    ``end_s``; a longer simulation holds the last one. ``held_surface_deg(t)`` gives the
    surface command [deg] a reader at ``t`` sees (what the loop logs as ``command``).
    """

    def __init__(self, profile: CommandProfile = CommandProfile(), period_s: float = 0.002,
                 kinematics: KinematicsParams = KinematicsParams(), end_s: float = 10.0):
        super().__init__()
        check_positive("period_s", period_s, "s")
        check_positive("end_s", end_s, "s")
        self._profile = profile
        self._period = period_s
        t = np.arange(int(np.ceil(end_s / period_s)) + 2) * period_s
        self._surface = np.array([command_deg(tk, profile) for tk in t])
        rod = rod_in_from_surface_deg(self._surface, kinematics)
        # [0, T/2): nothing sampled yet; [t_k - T/2, t_k + T/2) for k >= 1: sample k - 1.
        breaks = np.concatenate([[0.0], t[1:] - 0.5 * period_s, [t[-1] + period_s]])
        values = np.concatenate([[0.0], rod[:-1], rod[-2:-1]])[None, :]
        samples = PiecewisePolynomial.ZeroOrderHold(breaks, values)
        builder = DiagramBuilder()
        source = builder.AddNamedSystem("profile_samples", TrajectorySource(samples))
        builder.ExportOutput(source.get_output_port(), "rod_position_command")
        builder.BuildInto(self)

    def held_surface_deg(self, t):
        """Surface command [deg] seen by a reader at time(s) ``t`` [s]: the sample of the last
        instant t_k < t (zero before the first), held to the end of the samples."""
        k = np.ceil(np.asarray(t, dtype=float) / self._period - 1e-9).astype(int) - 1
        k = np.minimum(k, len(self._surface) - 2)      # the trajectory's last sample
        return np.where(k >= 0, self._surface[np.maximum(k, 0)], 0.0)

    @property
    def profile(self) -> CommandProfile:
        return self._profile
