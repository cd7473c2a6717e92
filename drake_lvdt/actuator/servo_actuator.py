"""Electro-hydraulic servo-actuator driving the surface (Section 3.5.1, Figs. 3.38-3.41).

The actuator is assembled here from its parts: ``params`` (the values, cited), ``ehsv`` (the
first stage's physics: the armature-flapper of eq. 3.40 and the spool integrator of
eq. 3.42), ``hydraulics`` (valve, chambers, rod and reflected surface load) and one of the
first-stage formulations of ``first_stage`` (registry ``FIRST_STAGES``).

At steady state the feedback wire gives x_s = Kt i / K_fw (a flow-control servovalve); the
flow gain is the rated flow over the rated travel (``ActuatorParams.flow_gain_in3_per_s_per_in``),
so rated current, travel and flow agree and no clamp is needed. The first stage is linear,
which lets ``first_stage.exact`` solve it in closed form between PID samples. How the load
and loss values were chosen and checked against the dissertation's step: ``docs/actuator.md``.
"""

from __future__ import annotations

from pydrake.systems.framework import DiagramBuilder

from drake_lvdt.actuator.first_stage import FIRST_STAGES
from drake_lvdt.actuator.first_stage.continuous import ContinuousFirstStage
from drake_lvdt.actuator.hydraulics import initial_state
from drake_lvdt.actuator.params import ActuatorParams
from drake_lvdt.control.pid import PidParams

OUTPUT_PORTS = ("rod_position", "rod_velocity", "spool_position", "chamber_pressures",
                "surface_angle")


def add_servo_actuator(builder, p: ActuatorParams, first_stage,
                       current_hold_period_s: float = PidParams.period_s,
                       prefix: str = "") -> dict:
    """The actuator's blocks, added to ``builder`` with names prefixed by ``prefix`` (the loop
    adds them to its own diagram: every nested Diagram costs each integrator stage, measured
    ~15 % of the ideal loop for three of them).

    ``first_stage`` is a variant of ``FIRST_STAGES`` (a ``FirstStage`` or its name:
    the loop passes its configuration's); ``current_hold_period_s`` is how long the servo
    current is held between changes (the controller's period, default the default
    controller's; used by the exact first stage).

    Returns the ports by name: input ``servo_current`` [mA]; outputs ``rod_position`` [in],
    ``rod_velocity`` [in/s], ``spool_position`` [in], ``chamber_pressures`` [psi, 2] and
    ``surface_angle`` [deg], all state-only (no direct feedthrough) except ``spool_position``
    with the exact first stage (the closed form between updates depends on the current held
    since the last one); ``mechanical_outputs``, the state block's own output [rod position,
    rod velocity, P1, P2, surface angle (, spool position)], which a logger can read without
    the split; and ``state_system``, the block holding the mechanical state (its default
    context is the actuator at rest, see ``set_initial_state`` for another state).

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the blocks are added to.
    p : ActuatorParams
        The actuator's parameters.
    first_stage : FirstStage or str
        The first-stage formulation (a ``FIRST_STAGES`` variant or its name).
    current_hold_period_s : float
        How long the servo current is held between changes, s (used by the exact first stage).
    prefix : str
        Prefix of the blocks' names.
    """
    variant = FIRST_STAGES.resolve(first_stage)
    return variant.add(builder, p, current_hold_period_s, prefix)


def make_servo_actuator(p: ActuatorParams = ActuatorParams(),
                        first_stage=ContinuousFirstStage(),
                        current_hold_period_s: float = PidParams.period_s):
    """``add_servo_actuator`` as a Diagram with those ports, named
    ``servo_actuator_{first stage name}``. The standalone actuator defaults to the continuous
    first stage, the reference formulation, which takes any current and linearises as one
    continuous system (the loop's ``exact`` needs a current held per controller period).

    Parameters
    ----------
    p : ActuatorParams
        The actuator's parameters.
    first_stage : FirstStage or str
        The first-stage formulation (a ``FIRST_STAGES`` variant or its name).
    current_hold_period_s : float
        How long the servo current is held between changes, s (used by the exact first stage).
    """
    variant = FIRST_STAGES.resolve(first_stage)
    builder = DiagramBuilder()
    ports = add_servo_actuator(builder, p, variant, current_hold_period_s)
    builder.ExportInput(ports["servo_current"], "servo_current")
    for name in OUTPUT_PORTS:      # the canonical order, so the variants number alike
        builder.ExportOutput(ports[name], name)
    diagram = builder.Build()
    diagram.set_name(f"servo_actuator_{variant.name}")
    return diagram


def set_initial_state(root_context, state_system, p: ActuatorParams, first_stage,
                      rod_in: float = 0.0, x0=None) -> None:
    """Put the actuator at rest at ``rod_in`` (``initial_state``), or in ``x0`` (7 elements,
    physical units, layout ``hydraulics.STATE_NAMES``), in the context of ``state_system``
    (``add_servo_actuator(...)["state_system"]``) inside ``root_context``. Not needed for the
    rest state at mid stroke: that is the default context.

    Parameters
    ----------
    root_context : Context
        The root context of the diagram that holds the actuator.
    state_system : System
        The block holding the mechanical state (``add_servo_actuator(...)["state_system"]``).
    p : ActuatorParams
        The actuator's parameters.
    first_stage : FirstStage or str
        The first-stage formulation (a ``FIRST_STAGES`` variant or its name).
    rod_in : float
        Rod position from mid stroke at rest, in (used when ``x0`` is None).
    x0 : array_like or None
        The 7-element physical state (layout ``hydraulics.STATE_NAMES``); None: at rest at
        ``rod_in``.
    """
    variant = FIRST_STAGES.resolve(first_stage)
    x0 = initial_state(p, rod_in) if x0 is None else x0
    variant.set_state(state_system, state_system.GetMyMutableContextFromRoot(root_context),
                      x0, p)
