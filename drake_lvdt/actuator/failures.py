"""Actuator-level failure cases, each a registered type with its onset time and parameters.

The failure cases that flight-control monitoring is designed against (Goupil, "AIRBUS state of
the art and practices on FDI and FTC in flight control system", Control Eng. Practice 19,
2011): oscillatory failure cases (OFC), runaway, jamming, and the sensor failures of the
servo loop. Each is a subclass of :class:`Failure` (registry ``FAILURES``); its ``location``
says where it acts:

=====================  ==========  ===========================================================
entry                  location    from the first control instant at or after ``onset_s``
=====================  ==========  ===========================================================
ofc_liquid_position    measured    y + A sin(2 pi f (t - onset))  (an oscillation added)
ofc_solid_position     measured    y(onset) + A sin(...)          (the signal replaced)
ofc_liquid_current     current     i + A sin(...)                  (in the servo driver)
ofc_solid_current      current     i(onset) + A sin(...)
driver_stuck           current     the driver's output held at a value (or at its onset value)
driver_hardover        current     the driver's output at its limit (a runaway)
torque_motor_open      current     no current in the torque motor (an open coil)
rod_jam                actuator    the rod (and the surface tied to it) stops where it is
spool_jam              actuator    the servovalve's spool stuck open (a runaway the current
                                   cannot show)
lvdt_core_disconnect   measured    the measured position frozen at its onset value
lvdt_gain_drift        measured    y (1 + rate (t - onset)): a slow gain drift
=====================  ==========  ===========================================================

"liquid" and "solid" are Goupil's words for an oscillation added to a signal and one that
replaces it. The signal failures are affine maps ``gain * signal + offset`` whose coefficients
change only at the control instants (``AffineFailure.coefficients``): the servo current must
stay held between them for the exact first stage (``first_stage.exact``), and the measured
position is read only there. A Drake block applies them in the loop (``monitoring.splice``):
``SignalFailure`` on the measured position, ``ServoDriver`` on the servo current (with the
driver's own tolerances, the passivation switch and the amplifier limit). The jam replaces the
hydraulics by ``make_jammed_hydraulics``: the same equations with the rod held, from the onset,
by the actuator attachment's stiffness at the position it had then (``add_jammed_actuator``).
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import Variable
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.primitives import SymbolicVectorSystem

from drake_lvdt.actuator.first_stage import FIRST_STAGES
from drake_lvdt.actuator.first_stage.exact import (ExactFirstStage, add_exact_first_stage,
                                                   held_current_solution)
from drake_lvdt.actuator.hydraulics import (FIRST_STAGE_STATES, HYDRAULIC_STATE_UNITS,
                                            HYDRAULICS_BLOCK, MECHANICAL_LAYOUT,
                                            STATE_NAMES, _mechanical_outputs, demux_outputs,
                                            hydraulic_derivatives, physical_state,
                                            reflected_inertia, rest_state)
from drake_lvdt.actuator.params import ActuatorParams
from drake_lvdt.registry import Registry, Variant
from drake_lvdt.validation import (ParameterError, check_choice, check_finite,
                                   check_nonnegative, check_positive, check_range)

FAILURES = Registry("failure", modules=("drake_lvdt.actuator.failures",))
LOCATIONS = ("measured", "current", "actuator")


@dataclass(frozen=True)
class Failure(Variant, registry=FAILURES, requires=("location",)):
    """A failure case; ``location``: ``measured``, ``current`` or ``actuator``."""


@dataclass(frozen=True)
class AffineFailure(Failure):
    """A signal failure: an affine map of the measured position or the servo current."""

    @abc.abstractmethod
    def coefficients(self, t: float, held: float, limit_ma: float) -> tuple[float, float]:
        """(gain, offset) at the control instant ``t`` once active; ``held`` is the signal's
        value at the onset, ``limit_ma`` the servo amplifier's limit.

        Parameters
        ----------
        t : float
            The control instant, s.
        held : float
            The signal's value at the onset (in or mA, the signal's unit).
        limit_ma : float
            The servo amplifier's current limit, mA.
        """


@dataclass(frozen=True)
class ActuatorFailure(Failure):
    """A failure that replaces the actuator's blocks."""

    location = "actuator"

    @abc.abstractmethod
    def add_actuator(self, builder, p: ActuatorParams, first_stage, hold_period_s: float,
                     prefix: str = "") -> dict:
        """``servo_actuator.add_servo_actuator`` with the failure; the same ports.

        Parameters
        ----------
        builder : DiagramBuilder
            The builder the blocks are added to.
        p : ActuatorParams
            The actuator's parameters.
        first_stage : FirstStage or str
            The first-stage formulation (a ``FIRST_STAGES`` variant or its name); the failed
            actuator needs ``exact``.
        hold_period_s : float
            How long the servo current is held between changes (the controller's period), s.
        prefix : str
            Prefix of the blocks' names.
        """


def _check_onset(p) -> None:
    check_nonnegative("onset_s", p.onset_s, "s")


@dataclass(frozen=True)
class Oscillation(AffineFailure):
    """An OFC from ``onset_s`` at ``frequency_hz``; its amplitude is its subclass's (in the
    signal's unit).

    Parameters
    ----------
    onset_s : float
        Onset time, s, >= 0.
    frequency_hz : float
        Oscillation frequency f, 1e-3..100 Hz.
    """

    onset_s: float = 1.0
    frequency_hz: float = 2.0

    def __post_init__(self):
        _check_onset(self)
        check_range("frequency_hz", self.frequency_hz, 1e-3, 100.0, "Hz")


@dataclass(frozen=True)
class PositionOscillation(Oscillation):
    """An OFC on the measured rod position: ``amplitude_in`` [in].

    Parameters
    ----------
    amplitude_in : float
        Oscillation amplitude A, >= 0.
    """

    location = "measured"

    amplitude_in: float = 0.024

    def __post_init__(self):
        super().__post_init__()
        check_nonnegative("amplitude_in", self.amplitude_in, "in")

    @property
    def amplitude(self) -> float:
        return self.amplitude_in


@dataclass(frozen=True)
class CurrentOscillation(Oscillation):
    """An OFC in the servo driver: ``amplitude_ma`` [mA].

    Parameters
    ----------
    amplitude_ma : float
        Oscillation amplitude A, >= 0.
    """

    location = "current"

    amplitude_ma: float = 0.9

    def __post_init__(self):
        super().__post_init__()
        check_nonnegative("amplitude_ma", self.amplitude_ma, "mA")

    @property
    def amplitude(self) -> float:
        return self.amplitude_ma


@dataclass(frozen=True)
class LiquidPositionOscillation(PositionOscillation,
                                name="ofc_liquid_position", label="OFC liquid, position"):
    """The oscillation added to the measured position."""

    def coefficients(self, t, held, limit_ma):
        return 1.0, _oscillation(self, t)


@dataclass(frozen=True)
class SolidPositionOscillation(PositionOscillation,
                               name="ofc_solid_position", label="OFC solid, position"):
    """The measured position replaced by an oscillation about its value at the onset."""

    def coefficients(self, t, held, limit_ma):
        return 0.0, held + _oscillation(self, t)


@dataclass(frozen=True)
class LiquidCurrentOscillation(CurrentOscillation,
                               name="ofc_liquid_current", label="OFC liquid, current"):
    """The oscillation added to the driver's output."""

    def coefficients(self, t, held, limit_ma):
        return 1.0, _oscillation(self, t)


@dataclass(frozen=True)
class SolidCurrentOscillation(CurrentOscillation,
                              name="ofc_solid_current", label="OFC solid, current"):
    """The driver's output replaced by an oscillation about its value at the onset."""

    def coefficients(self, t, held, limit_ma):
        return 0.0, held + _oscillation(self, t)


@dataclass(frozen=True)
class DriverStuck(AffineFailure, name="driver_stuck", label="driver stuck"):
    """The servo driver's output stuck at ``current_ma`` [mA] (None: at its value at the
    onset), within the amplifier's limit.

    Parameters
    ----------
    onset_s : float
        Onset time, s, >= 0.
    current_ma : float | None
        The stuck output (finite; the amplifier limits it), mA; None: the output's value at the
        onset.
    """

    onset_s: float = 1.0
    current_ma: float | None = None

    def __post_init__(self):
        _check_onset(self)
        if self.current_ma is not None:
            check_finite("current_ma", self.current_ma, "mA")

    location = "current"

    def coefficients(self, t, held, limit_ma):
        return 0.0, held if self.current_ma is None else self.current_ma


@dataclass(frozen=True)
class DriverHardover(AffineFailure, name="driver_hardover", label="driver hardover (runaway)"):
    """The servo driver's output at its limit, of sign ``direction`` (+1 or -1): a runaway.

    Parameters
    ----------
    onset_s : float
        Onset time, s, >= 0.
    direction : int
        Sign of the runaway, +1 or -1.
    """

    onset_s: float = 1.0
    direction: int = 1

    def __post_init__(self):
        _check_onset(self)
        check_choice("direction", self.direction, (1, -1))

    location = "current"

    def coefficients(self, t, held, limit_ma):
        return 0.0, self.direction * limit_ma


@dataclass(frozen=True)
class TorqueMotorOpen(AffineFailure, name="torque_motor_open", label="torque motor open"):
    """The torque motor's coil open: no current flows from the onset.

    Parameters
    ----------
    onset_s : float
        Onset time, s, >= 0.
    """

    onset_s: float = 1.0

    def __post_init__(self):
        _check_onset(self)

    location = "current"

    def coefficients(self, t, held, limit_ma):
        return 0.0, 0.0


@dataclass(frozen=True)
class CoreDisconnect(AffineFailure, name="lvdt_core_disconnect", label="LVDT core disconnect"):
    """The LVDT's core mechanically disconnected from the rod: the measured position stays at
    its value at the onset.

    Parameters
    ----------
    onset_s : float
        Onset time, s, >= 0.
    """

    onset_s: float = 1.0

    def __post_init__(self):
        _check_onset(self)

    location = "measured"

    def coefficients(self, t, held, limit_ma):
        return 0.0, held


@dataclass(frozen=True)
class GainDrift(AffineFailure, name="lvdt_gain_drift", label="LVDT gain drift"):
    """The LVDT's gain drifting at ``rate_per_s`` [1/s] from the onset: y (1 + rate t').

    Parameters
    ----------
    onset_s : float
        Onset time, s, >= 0.
    rate_per_s : float
        Relative gain change per second, -1..1 1/s.
    """

    onset_s: float = 1.0
    rate_per_s: float = 1e-3

    def __post_init__(self):
        _check_onset(self)
        check_range("rate_per_s", self.rate_per_s, -1.0, 1.0, "1/s")

    location = "measured"

    def coefficients(self, t, held, limit_ma):
        return 1.0 + self.rate_per_s * (t - self.onset_s), 0.0


@dataclass(frozen=True)
class RodJam(ActuatorFailure, name="rod_jam", label="rod jam"):
    """The rod (with the surface) jammed at its position at the onset: held there by the
    actuator attachment's stiffness (``ActuatorParams.stop_stiffness_lbf_per_in``, B15
    2.05e5 lbf/in) with a damper of ``damping_ratio`` on the reflected mass (assumed: the
    jammed linkage's damping is not published; the rod stops within a few ms whatever it
    is).

    Parameters
    ----------
    onset_s : float
        Onset time, s, >= 0.
    damping_ratio : float
        Damping ratio zeta of the jam's damper on the reflected mass, > 0.
    """

    onset_s: float = 1.0
    damping_ratio: float = 1.0

    def __post_init__(self):
        _check_onset(self)
        check_positive("damping_ratio", self.damping_ratio)

    def add_actuator(self, builder, p, first_stage, hold_period_s, prefix=""):
        return add_jammed_actuator(builder, p, self, first_stage, hold_period_s, prefix)


@dataclass(frozen=True)
class SpoolJam(ActuatorFailure, name="spool_jam", label="servovalve spool jam"):
    """The servovalve's spool seized at ``opening_fraction`` of its rated travel (signed):
    the valve passes that share of its flow whatever the current (contamination; Moog's
    servovalve failure modes). A runaway at a fraction of the rod's no-load speed.

    Parameters
    ----------
    onset_s : float
        Onset time, s, >= 0.
    opening_fraction : float
        The seized spool's opening, a signed fraction of the rated spool travel, -1..1.
    """

    onset_s: float = 1.0
    opening_fraction: float = 0.2

    def __post_init__(self):
        _check_onset(self)
        check_range("opening_fraction", self.opening_fraction, -1.0, 1.0)

    def add_actuator(self, builder, p, first_stage, hold_period_s, prefix=""):
        return add_spool_jam_actuator(builder, p, self, first_stage, hold_period_s, prefix)


# ------------------------------------------------------------------------- coefficients

def _oscillation(p, t: float) -> float:
    return p.amplitude * math.sin(2.0 * math.pi * p.frequency_hz * (t - p.onset_s))


def active(p, t: float) -> bool:
    """Whether failure ``p`` acts at a control instant ``t`` (the first at or after its
    onset on).

    Parameters
    ----------
    p : Failure
        The failure (its onset).
    t : float
        The control instant, s.
    """
    return t >= p.onset_s - 1e-12


def coefficients(p, t: float, held: float, limit_ma: float) -> tuple[float, float]:
    """(gain, offset) of the affine map the signal failure ``p`` applies at the control
    instant ``t``; ``held`` is the signal's value at the onset (latched by the block),
    ``limit_ma`` the servo amplifier's limit.

    Parameters
    ----------
    p : AffineFailure or None
        The signal failure; None: none (the identity, 1 and 0).
    t : float
        The control instant, s.
    held : float
        The signal's value at the onset (in or mA, the signal's unit).
    limit_ma : float
        The servo amplifier's current limit, mA.
    """
    if p is None or not active(p, t):
        return 1.0, 0.0
    return p.coefficients(t, held, limit_ma)


def location_of(p) -> str:
    """``measured``, ``current`` or ``actuator``.

    Parameters
    ----------
    p : Failure
        The failure.
    """
    return FAILURES.of(p).location


# --------------------------------------------------------------------------- Drake blocks

class _AffineFailure(LeafSystem):
    """Holds [gain, offset, held value, latched] of a signal failure, updated every
    ``period_s`` (offset 0) from the input as it was before the update."""

    _STATE = 4

    def __init__(self, failure, period_s: float, limit_ma: float):
        super().__init__()
        check_positive("period_s", period_s, "s")
        if failure is not None and location_of(failure) == "actuator":
            raise ParameterError("failure", FAILURES.name_of(failure),
                                 "is not a signal failure (it replaces the actuator)")
        self._failure, self._limit = failure, limit_ma
        self._state = self.DeclareDiscreteState(np.array([1.0, 0.0, 0.0, 0.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)

    def _pre(self, context) -> float:
        """The signal the failure acts on, before the update."""
        raise NotImplementedError

    def _update(self, context, discrete_state):
        s = np.array(context.get_discrete_state(self._state).get_value())
        t = context.get_time()
        if self._failure is not None and active(self._failure, t) and s[3] == 0.0:
            s[2], s[3] = self._pre(context), 1.0
        s[0], s[1] = coefficients(self._failure, t, s[2], self._limit)
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)

    def _terms(self, context):
        s = context.get_discrete_state(self._state).get_value()
        return s[0], s[1]


class SignalFailure(_AffineFailure):
    """Input ``measured_rod_position`` [in]; output ``failed_rod_position`` [in] =
    gain y + offset of the failure (``coefficients``; the identity before the onset).

    Parameters
    ----------
    failure : AffineFailure or None
        The failure of the measured position (an actuator failure is refused); None: the identity.
    period_s : float
        The control period (update period of the coefficients), s, > 0.
    """

    def __init__(self, failure, period_s: float):
        super().__init__(failure, period_s, limit_ma=0.0)
        self._in = self.DeclareVectorInputPort("measured_rod_position", 1)
        self.DeclareVectorOutputPort(
            "failed_rod_position", 1, self._calc,
            prerequisites_of_calc={self.xd_ticket(), self._in.ticket()})

    def _pre(self, context) -> float:
        return float(self._in.Eval(context)[0])

    def _calc(self, context, output: BasicVector):
        gain, offset = self._terms(context)
        output.SetAtIndex(0, gain * self._in.Eval(context)[0] + offset)


@dataclass(frozen=True)
class DriverParams:
    """The servo driver's (current amplifier's) static errors: i = (1 + gain_error) i_cmd +
    offset_ma. Defaults zero; the healthy campaign draws them (``studies.fdi``).

    Parameters
    ----------
    gain_error : float
        Relative gain error of the driver, -0.5..0.5.
    offset_ma : float
        Offset of the driver's output, -5..5 mA.
    """

    gain_error: float = 0.0
    offset_ma: float = 0.0

    def __post_init__(self):
        check_range("gain_error", self.gain_error, -0.5, 0.5)
        check_range("offset_ma", self.offset_ma, -5.0, 5.0, "mA")


class ServoDriver(_AffineFailure):
    """The servo driver between the controller and the torque motor.

    Inputs ``servo_current_command`` [mA] (the controller's) and ``servo_enable`` [0/1] (the
    passivation switch, opened by a monitor); output ``coil_current`` [mA]:

        enable * clamp(gain * ((1 + gain_error) i_cmd + offset_ma) + offset, +-limit)

    with (gain, offset) of the current failure (``coefficients``; 1, 0 without one) and the
    servo amplifier's limit (``ActuatorParams.current_limit_ma``). It changes only when its
    inputs or its coefficients do, at control instants (prerequisites: no time).

    Parameters
    ----------
    failure : AffineFailure or None
        The failure of the servo current (an actuator failure is refused); None: a healthy driver.
    period_s : float
        The control period (update period of the coefficients), s, > 0.
    limit_ma : float
        The servo amplifier's current limit, mA.
    driver : DriverParams
        The driver's static errors.
    """

    def __init__(self, failure, period_s: float, limit_ma: float,
                 driver: DriverParams = DriverParams()):
        super().__init__(failure, period_s, limit_ma)
        self._driver = driver
        self._cmd = self.DeclareVectorInputPort("servo_current_command", 1)
        self._enable = self.DeclareVectorInputPort("servo_enable", 1)
        self.DeclareVectorOutputPort(
            "coil_current", 1, self._calc,
            prerequisites_of_calc={self.xd_ticket(), self._cmd.ticket(), self._enable.ticket()})

    def _driven(self, context) -> float:
        d = self._driver
        return (1.0 + d.gain_error) * float(self._cmd.Eval(context)[0]) + d.offset_ma

    def _pre(self, context) -> float:
        return self._driven(context)

    def _calc(self, context, output: BasicVector):
        gain, offset = self._terms(context)
        i = min(max(gain * self._driven(context) + offset, -self._limit), self._limit)
        output.SetAtIndex(0, float(self._enable.Eval(context)[0]) * i)


# ------------------------------------------------------------------------------ the jam

class JamLatch(LeafSystem):
    """Input ``rod_position`` [in]; output [anchor in, engaged 0/1] (state only): from the
    first control instant at or after the jam's onset, the rod position then and 1.

    Parameters
    ----------
    jam : RodJam
        The jam (its onset).
    period_s : float
        The control period (the latch's update period), s.
    """

    def __init__(self, jam: RodJam, period_s: float):
        super().__init__()
        self._jam = jam
        self._in = self.DeclareVectorInputPort("rod_position", 1)
        state = self.DeclareDiscreteState(2)
        self.DeclareStateOutputPort("jam_anchor", state)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        self._state = state

    def _update(self, context, discrete_state):
        s = np.array(context.get_discrete_state(self._state).get_value())
        if s[1] == 0.0 and active(self._jam, context.get_time()):
            s[:] = float(self._in.Eval(context)[0]), 1.0
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)


def jam_damping_lbf_s_per_in(p: ActuatorParams, jam: RodJam) -> float:
    """2 zeta sqrt(k M) at mid stroke (M the reflected mass, ``reflected_inertia``).

    Parameters
    ----------
    p : ActuatorParams
        The actuator (stop stiffness, reflected mass).
    jam : RodJam
        The jam (its damping ratio).
    """
    mass, _ = reflected_inertia(0.0, p)
    return 2.0 * jam.damping_ratio * math.sqrt(p.stop_stiffness_lbf_per_in * mass)


def make_jammed_hydraulics(p: ActuatorParams, jam: RodJam) -> SymbolicVectorSystem:
    """``hydraulics.make_hydraulics`` with two more inputs, [anchor in, engaged 0/1], and the
    force -engaged (k (x - anchor) + c v) on the rod (k the attachment stiffness, c
    ``jam_damping_lbf_s_per_in``). Same state, output and units.

    Parameters
    ----------
    p : ActuatorParams
        The actuator's parameters.
    jam : RodJam
        The jam (its damping ratio).
    """
    z = [Variable(n) for n in STATE_NAMES[FIRST_STAGE_STATES:]]
    x = physical_state(z, rest_state(p)[FIRST_STAGE_STATES:], HYDRAULIC_STATE_UNITS)
    spool, anchor, engaged = (Variable(n) for n in ("spool_position_in", "jam_anchor_in",
                                                    "jam_engaged"))
    rates = hydraulic_derivatives(*x, spool, p)
    mass, _ = reflected_inertia(x[2], p)
    force = -engaged * (p.stop_stiffness_lbf_per_in * (x[2] - anchor)
                        + jam_damping_lbf_s_per_in(p, jam) * x[3])
    rates[3] = rates[3] + force / mass
    return SymbolicVectorSystem(
        state=z, input=[spool, anchor, engaged],
        dynamics=[r / u for r, u in zip(rates, HYDRAULIC_STATE_UNITS)],
        output=_mechanical_outputs(*x, p))


def _require_exact(first_stage, failure: str) -> None:
    variant = FIRST_STAGES.resolve(first_stage)
    if not isinstance(variant, ExactFirstStage):
        raise ParameterError("first_stage", variant.name,
                             f"is invalid with {failure}: the failed actuator uses 'exact'")


def add_jammed_actuator(builder, p: ActuatorParams, jam: RodJam, first_stage,
                        hold_period_s: float, prefix: str = "") -> dict:
    """``servo_actuator.add_servo_actuator`` with the jammed hydraulics and its latch (the
    exact first stage only); the same ports.

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the blocks are added to.
    p : ActuatorParams
        The actuator's parameters.
    jam : RodJam
        The jam.
    first_stage : FirstStage or str
        The first-stage formulation (a ``FIRST_STAGES`` variant or its name); only ``exact`` is
        accepted.
    hold_period_s : float
        How long the servo current is held between changes (the controller's period), s.
    prefix : str
        Prefix of the blocks' names.
    """
    _require_exact(first_stage, "rod_jam")
    from pydrake.systems.primitives import Multiplexer

    hyd = builder.AddNamedSystem(prefix + HYDRAULICS_BLOCK, make_jammed_hydraulics(p, jam))
    spool, current = add_exact_first_stage(builder, p, held_current_solution(p, hold_period_s),
                                           prefix)
    latch = builder.AddNamedSystem(prefix + "jam_latch", JamLatch(jam, hold_period_s))
    inputs = builder.AddNamedSystem(prefix + "jam_inputs", Multiplexer([1, 2]))
    builder.Connect(spool, inputs.get_input_port(0))
    builder.Connect(latch.get_output_port(), inputs.get_input_port(1))
    builder.Connect(inputs.get_output_port(0), hyd.get_input_port(0))
    ports = demux_outputs(builder, prefix + "outputs", hyd.get_output_port(0), MECHANICAL_LAYOUT)
    builder.Connect(ports["rod_position"], latch.get_input_port())
    ports.update(spool_position=spool, servo_current=current,
                 mechanical_outputs=hyd.get_output_port(0), state_system=hyd)
    return ports



class SpoolHold(LeafSystem):
    """Input ``spool_position`` [in]; output ``held_spool_position`` [in]: the input, and
    from the first control instant at or after the jam's onset the jammed opening.

    Parameters
    ----------
    jam : SpoolJam
        The spool jam (its onset).
    period_s : float
        The control period (the block's update period), s.
    opening_in : float
        The seized spool's opening (signed), in.
    """

    def __init__(self, jam: SpoolJam, period_s: float, opening_in: float):
        super().__init__()
        self._jam, self._opening = jam, opening_in
        self._in = self.DeclareVectorInputPort("spool_position", 1)
        self._state = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        self.DeclareVectorOutputPort("held_spool_position", 1, self._calc,
                                     prerequisites_of_calc={self.xd_ticket(),
                                                            self._in.ticket()})

    def _update(self, context, discrete_state):
        engaged = context.get_discrete_state(self._state).get_value()[0]
        discrete_state.get_mutable_vector(self._state).SetAtIndex(
            0, 1.0 if engaged or active(self._jam, context.get_time()) else 0.0)

    def _calc(self, context, output: BasicVector):
        engaged = context.get_discrete_state(self._state).get_value()[0]
        output.SetAtIndex(0, self._opening if engaged else float(self._in.Eval(context)[0]))


def add_spool_jam_actuator(builder, p: ActuatorParams, jam: SpoolJam, first_stage,
                           hold_period_s: float, prefix: str = "") -> dict:
    """The actuator with the exact first stage's spool through ``SpoolHold``; the same
    ports.

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the blocks are added to.
    p : ActuatorParams
        The actuator's parameters.
    jam : SpoolJam
        The spool jam.
    first_stage : FirstStage or str
        The first-stage formulation (a ``FIRST_STAGES`` variant or its name); only ``exact`` is
        accepted.
    hold_period_s : float
        How long the servo current is held between changes (the controller's period), s.
    prefix : str
        Prefix of the blocks' names.
    """
    from drake_lvdt.actuator.hydraulics import add_hydraulics

    _require_exact(first_stage, "spool_jam")
    solution = held_current_solution(p, hold_period_s)

    def first_stage_with_jam(b):
        spool, current = add_exact_first_stage(b, p, solution, prefix)
        hold = b.AddNamedSystem(prefix + "spool_jam", SpoolHold(
            jam, hold_period_s, jam.opening_fraction * p.rated_spool_travel_in))
        b.Connect(spool, hold.get_input_port())
        return hold.get_output_port(), current

    return add_hydraulics(builder, p, first_stage_with_jam, prefix)

