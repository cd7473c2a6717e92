"""The EHSV first stage's kind: what a formulation provides, and its registry
``FIRST_STAGES``.

A formulation is a frozen dataclass subclass of :class:`FirstStage` with a ``name``;
``add(builder, params, hold_period_s, prefix) -> dict`` adds the actuator's blocks to
``builder`` (ports by name, plus ``"state_system"``, the block that holds the mechanical
state), ``set_state(system, context, x0, params)`` puts the 7-element physical state ``x0``
into that block's context, and ``held_current`` says whether the formulation needs the servo
current to change only every ``hold_period_s`` (a sampled controller's held output).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

from drake_lvdt.registry import Registry, Variant

FIRST_STAGES = Registry("first stage", modules=(
    "drake_lvdt.actuator.first_stage.exact", "drake_lvdt.actuator.first_stage.continuous",
    "drake_lvdt.actuator.first_stage.tustin"))


@dataclass(frozen=True)
class FirstStage(Variant, registry=FIRST_STAGES, requires=("held_current",)):
    """A formulation of the first stage (see the module docstring)."""

    @abc.abstractmethod
    def add(self, builder, p, hold_period_s: float, prefix: str = "") -> dict:
        """The actuator with this first stage, for the actuator parameters ``p``.

        Parameters
        ----------
        builder : DiagramBuilder
            The builder the blocks are added to.
        p : ActuatorParams
            The actuator's parameters.
        hold_period_s : float
            How long the servo current is held between changes (the controller's period), s; used
            by a formulation with ``held_current``.
        prefix : str
            Prefix of the blocks' names.
        """

    @abc.abstractmethod
    def set_state(self, system, context, x0, p) -> None:
        """Put the physical state ``x0`` into ``system``'s context.

        Parameters
        ----------
        system : System
            The block holding the mechanical state (``add(...)["state_system"]``).
        context : Context
            That block's context.
        x0 : array_like
            The 7-element physical state (layout ``hydraulics.STATE_NAMES``).
        p : ActuatorParams
            The actuator's parameters.
        """
