"""Surface command (Section 3.5, block 1 of Fig. 3.36) and the rod command it implies.

Ballesteros' command generator, modified in the dissertation to update at the control-law
rate (500 Hz). Profiles are pure functions of time; the Drake system samples them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, TrajectorySource, ZeroOrderHold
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
    """Samples ``command_deg`` every ``period_s`` (offset 0) and holds it, with the rod travel
    it needs (eq. 4.5 solved for x_p), so that the PID compares rod positions.

    Outputs ``surface_command`` [deg] and ``rod_position_command`` [in]. A consumer updated
    at the same instant (the PID) sees the value held since the previous tick, so a step at
    0.202 s reaches the current command at 0.204 s: one frame of transport delay, as in a
    latched command bus.

    C++ blocks, so the 500 Hz event costs no Python: the profile and its rod travel at the
    sample instants t_k = k T, as a piecewise-constant trajectory that changes half-way
    between samples (so the hold never samples it at a break), and a ZeroOrderHold at T.
    Samples run to ``end_s``; a longer simulation holds the last one. Before the first
    sample (the PID's update at t = 0) the outputs are zero.
    """

    def __init__(self, profile: CommandProfile = CommandProfile(), period_s: float = 0.002,
                 kinematics: KinematicsParams = KinematicsParams(), end_s: float = 10.0):
        super().__init__()
        check_positive("period_s", period_s, "s")
        check_positive("end_s", end_s, "s")
        self._profile = profile
        t = np.arange(int(np.ceil(end_s / period_s)) + 2) * period_s
        surface = np.array([command_deg(tk, profile) for tk in t])
        rod = rod_in_from_surface_deg(surface, kinematics)
        breaks = np.concatenate([[0.0], t[1:] - 0.5 * period_s, [t[-1] + period_s]])
        values = np.vstack([surface, rod])
        samples = PiecewisePolynomial.ZeroOrderHold(breaks, np.hstack([values, values[:, -1:]]))
        builder = DiagramBuilder()
        source = builder.AddNamedSystem("profile_samples", TrajectorySource(samples))
        hold = builder.AddNamedSystem("command_hold", ZeroOrderHold(period_s, 2))
        split = builder.AddNamedSystem("commands", Demultiplexer([1, 1]))
        builder.Connect(source.get_output_port(), hold.get_input_port())
        builder.Connect(hold.get_output_port(), split.get_input_port(0))
        builder.ExportOutput(split.get_output_port(0), "surface_command")
        builder.ExportOutput(split.get_output_port(1), "rod_position_command")
        builder.BuildInto(self)

    @property
    def profile(self) -> CommandProfile:
        return self._profile
