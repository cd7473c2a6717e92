"""Surface command (Section 3.5, block 1 of Fig. 3.36) and the rod command it implies.

Ballesteros' command generator, modified in the dissertation to update at the control-law
rate (500 Hz). Profiles are pure functions of time; the Drake system samples them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pydrake.systems.framework import LeafSystem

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


class SurfaceCommand(LeafSystem):
    """Samples ``command_deg`` every ``period_s`` (offset 0) into discrete state, with the rod
    travel it needs (eq. 4.5 solved for x_p), so that the PID compares rod positions.

    Outputs ``surface_command`` [deg] and ``rod_position_command`` [in], both that state. A
    consumer updated at the same instant (the PID) sees the value held since the previous
    tick, so a step at 0.202 s reaches the current command at 0.204 s: one frame of transport
    delay, as in a latched command bus.
    """

    def __init__(self, profile: CommandProfile = CommandProfile(), period_s: float = 0.002,
                 kinematics: KinematicsParams = KinematicsParams()):
        super().__init__()
        check_positive("period_s", period_s, "s")
        self._profile = profile
        self._kinematics = kinematics
        surface = self.DeclareDiscreteState([command_deg(0.0, profile)])
        rod = self.DeclareDiscreteState([self._rod_in(command_deg(0.0, profile))])
        self.DeclareStateOutputPort("surface_command", surface)
        self.DeclareStateOutputPort("rod_position_command", rod)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

    @property
    def profile(self) -> CommandProfile:
        return self._profile

    def _rod_in(self, theta_deg: float) -> float:
        return float(rod_in_from_surface_deg(theta_deg, self._kinematics))

    def _update(self, context, discrete_state):
        theta = command_deg(context.get_time(), self._profile)
        discrete_state.get_mutable_vector(0).SetAtIndex(0, theta)
        discrete_state.get_mutable_vector(1).SetAtIndex(0, self._rod_in(theta))
