"""Surface command (Section 3.5, block 1 of Fig. 3.36) and the rod command it implies.

Ballesteros' command generator, modified in the dissertation to update at the control-law
rate (500 Hz). Profiles are subclasses of :class:`Command` (registry ``COMMANDS``: step, ramp,
sine, doublet, trim step, and ``external`` for a command from the loop's input port), whose
``surface_deg(tau)`` is a pure function of the time since ``start_s``; the Drake system
samples them.
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_lvdt.actuator.kinematics import KinematicsParams, rod_in_from_surface_deg
from drake_lvdt.control.pid import PidParams
from drake_lvdt.registry import Registry, Variant
from drake_lvdt.validation import ParameterError, check_nonnegative, check_positive, check_range

SURFACE_LIMIT_DEG = 30.0      # commanded deflection range, Table 4.2

COMMANDS = Registry("command", modules=("drake_lvdt.control.command",
                                        "drake_lvdt.control.turbulence"))


@dataclass(frozen=True)
class Command(Variant, registry=COMMANDS):
    """A surface-command profile."""

    @abc.abstractmethod
    def surface_deg(self, tau: float) -> float:
        """The command [deg] at ``tau`` [s] after ``start_s``.

        Parameters
        ----------
        tau : float
            Time since ``start_s``, s (0 or more).
        """


def _check_common(p) -> None:
    check_range("amplitude_deg", p.amplitude_deg, -SURFACE_LIMIT_DEG, SURFACE_LIMIT_DEG, "deg")
    check_nonnegative("start_s", p.start_s, "s")


@dataclass(frozen=True)
class StepCommand(Command, name="step", label="step"):
    """0 before ``start_s``, ``amplitude_deg`` after (default: the dissertation's test, 30 deg
    at 0.202 s).

    Parameters
    ----------
    amplitude_deg : float
        Surface command after the step, deg, within +-30.
    start_s : float
        Time of the step, s.
    """

    amplitude_deg: float = 30.0
    start_s: float = 0.202

    def __post_init__(self):
        _check_common(self)

    def surface_deg(self, tau: float) -> float:
        return self.amplitude_deg


@dataclass(frozen=True)
class RampCommand(Command, name="ramp", label="ramp"):
    """From 0 at ``start_s`` at ``rate_deg_per_s`` (signed by the amplitude), holding at
    ``amplitude_deg``.

    Parameters
    ----------
    amplitude_deg : float
        Surface command the ramp holds at, deg, within +-30 (its sign is the ramp's).
    start_s : float
        Time the ramp starts, s.
    rate_deg_per_s : float
        Rate of the ramp, deg/s.
    """

    amplitude_deg: float = 30.0
    start_s: float = 0.202
    rate_deg_per_s: float = 40.0

    def __post_init__(self):
        _check_common(self)
        check_positive("rate_deg_per_s", self.rate_deg_per_s, "deg/s")

    def surface_deg(self, tau: float) -> float:
        return math.copysign(min(self.rate_deg_per_s * tau, abs(self.amplitude_deg)),
                             self.amplitude_deg)


@dataclass(frozen=True)
class SineCommand(Command, name="sine", label="sine"):
    """``amplitude_deg`` sin(2 pi f (t - start_s)) after ``start_s``.

    Parameters
    ----------
    amplitude_deg : float
        Amplitude of the sine, deg, within +-30.
    start_s : float
        Time the sine starts, s.
    frequency_hz : float
        Frequency of the sine, Hz.
    """

    amplitude_deg: float = 30.0
    start_s: float = 0.202
    frequency_hz: float = 1.0

    def __post_init__(self):
        _check_common(self)
        check_positive("frequency_hz", self.frequency_hz, "Hz")

    def surface_deg(self, tau: float) -> float:
        return self.amplitude_deg * math.sin(2.0 * math.pi * self.frequency_hz * tau)


@dataclass(frozen=True)
class DoubletCommand(Command, name="doublet", label="doublet"):
    """+amplitude for ``hold_s``, then -amplitude for ``hold_s``, then 0.

    Parameters
    ----------
    amplitude_deg : float
        Amplitude of each half of the doublet, deg, within +-30.
    start_s : float
        Time the doublet starts, s.
    hold_s : float
        Length of each half, s.
    """

    amplitude_deg: float = 30.0
    start_s: float = 0.202
    hold_s: float = 0.5

    def __post_init__(self):
        _check_common(self)
        check_positive("hold_s", self.hold_s, "s")

    def surface_deg(self, tau: float) -> float:
        if tau < self.hold_s:
            return self.amplitude_deg
        if tau < 2.0 * self.hold_s:
            return -self.amplitude_deg
        return 0.0


@dataclass(frozen=True)
class TrimStepCommand(Command, name="trim_step", label="step about a trim"):
    """A small step about a trim: ``trim_deg`` from ``start_s`` (the loop, at rest at 0 deg,
    slews there), then ``trim_deg + amplitude_deg`` from ``start_s + hold_s`` (by default
    0.5 deg back from the +30 deg limit).

    Parameters
    ----------
    amplitude_deg : float
        The small step about the trim, deg.
    start_s : float
        Time the command goes to the trim, s.
    trim_deg : float
        The trim, deg.
    hold_s : float
        Time from ``start_s`` to the small step, s.
    """

    amplitude_deg: float = -0.5
    start_s: float = 0.2
    trim_deg: float = 30.0
    hold_s: float = 1.3

    def __post_init__(self):
        _check_common(self)
        check_positive("hold_s", self.hold_s, "s")
        check_range("trim_deg + amplitude_deg", self.trim_deg + self.amplitude_deg,
                    -SURFACE_LIMIT_DEG, SURFACE_LIMIT_DEG, "deg")

    @property
    def step_time_s(self) -> float:
        return self.start_s + self.hold_s

    def surface_deg(self, tau: float) -> float:
        return self.trim_deg + (self.amplitude_deg if tau >= self.hold_s else 0.0)


@dataclass(frozen=True)
class ExternalCommand(Command, name="external", label="input port"):
    """The surface command [deg] comes from the loop's input port ``surface_command``."""

    def surface_deg(self, tau: float) -> float:
        raise ParameterError("command", "external", "has no profile: it is the loop's input")


def command_deg(t: float, profile=StepCommand()) -> float:
    """Surface command [deg] at time ``t`` [s] of a profile of ``COMMANDS``.

    Parameters
    ----------
    t : float
        Time, s.
    profile : Command
        The profile (a variant of ``COMMANDS``; not ``external``).
    """
    if isinstance(profile, ExternalCommand):
        profile.surface_deg(0.0)
    tau = t - profile.start_s
    return 0.0 if tau < 0.0 else profile.surface_deg(tau)


class CommandSamples:
    """``command_deg`` sampled every ``period_s`` (offset 0) up to ``end_s``, and the rod travel
    each sample needs (eq. 4.5 solved for x_p), so that the PID compares rod positions. Plain
    numpy; ``add_surface_command`` puts it in a diagram.

    A reader at a sample instant t_k (the PID) sees the sample of t_(k-1), held since the
    previous tick, so a step at 0.202 s reaches the current command at 0.204 s: one frame of
    transport delay, as in a latched command bus. Before t = T it sees zero; after the last
    sample, the last one.

    Parameters
    ----------
    profile : Command
        The profile.
    period_s : float
        Sample period of the command (the controller's), s.
    kinematics : KinematicsParams
        The linkage that turns the surface command into rod travel (eq. 4.5).
    end_s : float
        Time of the last sample, s.
    """

    def __init__(self, profile=StepCommand(), period_s: float = PidParams.period_s,
                 kinematics: KinematicsParams = KinematicsParams(), end_s: float = 10.0):
        check_positive("period_s", period_s, "s")
        check_positive("end_s", end_s, "s")
        self.profile = profile
        self.period_s = period_s
        self.times_s = np.arange(int(np.ceil(end_s / period_s)) + 2) * period_s
        self.surface_deg = np.array([command_deg(tk, profile) for tk in self.times_s])
        self.rod_in = rod_in_from_surface_deg(self.surface_deg, kinematics)

    def rod_trajectory(self) -> PiecewisePolynomial:
        """The rod command as a piecewise-constant trajectory that takes the sample of t_(k-1)
        half-way into the interval before t_k, so readers at t_k never sit on a break:
        [0, T/2) zero, [t_k - T/2, t_k + T/2) sample k - 1."""
        t, half = self.times_s, 0.5 * self.period_s
        breaks = np.concatenate([[0.0], t[1:] - half, [t[-1] + self.period_s]])
        values = np.concatenate([[0.0], self.rod_in[:-1], self.rod_in[-2:-1]])[None, :]
        return PiecewisePolynomial.ZeroOrderHold(breaks, values)

    def held_surface_deg(self, t):
        """Surface command [deg] seen by a reader at time(s) ``t`` [s]: the sample of the last
        instant t_k < t (zero before the first), held to the end of the samples.

        Parameters
        ----------
        t : float or array_like
            Time(s) of the reader, s.
        """
        k = np.ceil(np.asarray(t, dtype=float) / self.period_s - 1e-9).astype(int) - 1
        k = np.minimum(k, len(self.surface_deg) - 2)      # the trajectory's last sample
        return np.where(k >= 0, self.surface_deg[np.maximum(k, 0)], 0.0)


def add_surface_command(builder, samples: CommandSamples, name: str = "surface_command"):
    """The 500 Hz rod command as one C++ block (a TrajectorySource of
    ``samples.rod_trajectory()``: no Python and no event at 500 Hz). Returns its output port,
    the rod command [in].

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the block is added to.
    samples : CommandSamples
        The sampled command.
    name : str
        Name of the block.
    """
    return builder.AddNamedSystem(name, TrajectorySource(samples.rod_trajectory())) \
        .get_output_port()


class SurfaceCommand(Diagram):
    """``CommandSamples`` as a Diagram with output ``rod_position_command`` [in] (the loop adds
    the block itself, ``add_surface_command``). ``held_surface_deg(t)`` gives the surface
    command [deg] a reader at ``t`` sees.

    Parameters
    ----------
    profile : Command
        The profile.
    period_s : float
        Sample period of the command, s.
    kinematics : KinematicsParams
        The linkage (eq. 4.5).
    end_s : float
        Time of the last sample, s.
    """

    def __init__(self, profile=StepCommand(), period_s: float = PidParams.period_s,
                 kinematics: KinematicsParams = KinematicsParams(), end_s: float = 10.0):
        super().__init__()
        self._samples = CommandSamples(profile, period_s, kinematics, end_s)
        builder = DiagramBuilder()
        builder.ExportOutput(add_surface_command(builder, self._samples, "profile_samples"),
                             "rod_position_command")
        builder.BuildInto(self)

    def held_surface_deg(self, t):
        """Surface command [deg] a reader at time(s) ``t`` sees
        (``CommandSamples.held_surface_deg``).

        Parameters
        ----------
        t : float or array_like
            Time(s) of the reader, s.
        """
        return self._samples.held_surface_deg(t)

    @property
    def profile(self):
        return self._samples.profile
