"""The controller's kind: what a control law provides, and its registry ``CONTROLLERS``.

A controller is a frozen dataclass subclass of :class:`Controller` with a ``name`` and a
``period_s``. ``linear_model(current_limit_ma) -> (A, B, C, D)`` is its discrete law at
``period_s`` (``discrete_law``: inputs rod command [in], measured rod [in], load pressure
[psi], saturation excess [mA]; output servo current [mA]), which the sampled-data analysis
uses; ``add(builder, prefix, current_limit_ma) -> ports`` adds its blocks (inputs
``rod_position_command``, ``measured_rod_position`` and, if it reads it, ``load_pressure``;
output ``servo_current``, held between samples), usually ``discrete_law.add_discrete_law`` of
that same law.

``add_in_loop(builder, prefix, current_limit_ma, actuator, seed)`` is what the loop calls
(``add`` unless a controller with its own pressure transducers needs the actuator's pressures
and the run's seed; its ports then include the input ``chamber_pressures``); ``io(rod_in)`` is
its ``analysis.sampled_data.LoopIo`` (sampling instant, transducers, analog law; None: the
law alone, read at t_k); ``held_output`` False says its current changes between samples (it
needs a first stage that takes any current); ``at_condition(condition)`` the law at a flight
condition (a law that reads the air data).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

from drake_lvdt.registry import Registry, Variant

CONTROLLERS = Registry("controller", modules=(
    "drake_lvdt.control.pid", "drake_lvdt.control.notch", "drake_lvdt.control.pressure_feedback",
    "drake_lvdt.control.degraded", "drake_lvdt.control.dpf_analog",
    "drake_lvdt.control.dpf_digital", "drake_lvdt.control.dpf_scheduled"))


@dataclass(frozen=True)
class Controller(Variant, registry=CONTROLLERS):
    """A control law (see the module docstring)."""

    held_output = True

    @abc.abstractmethod
    def linear_model(self, current_limit_ma: float):
        """The discrete law (A, B, C, D) at ``period_s``.

        Parameters
        ----------
        current_limit_ma : float
            The servo amplifier's current limit, mA.
        """

    @abc.abstractmethod
    def add(self, builder, prefix: str, current_limit_ma: float) -> dict:
        """Add the controller's blocks; returns its ports.

        Parameters
        ----------
        builder : DiagramBuilder
            The builder the blocks are added to.
        prefix : str
            Prefix of the blocks' names.
        current_limit_ma : float
            The servo amplifier's current limit, mA.
        """

    def add_in_loop(self, builder, prefix: str, current_limit_ma: float, actuator,
                    seed: int) -> dict:
        """The blocks the loop adds (``add``; a controller with its own transducers uses the
        actuator ``actuator`` and the run's ``seed``).

        Parameters
        ----------
        builder : DiagramBuilder
            The builder the blocks are added to.
        prefix : str
            Prefix of the blocks' names.
        current_limit_ma : float
            The servo amplifier's current limit, mA.
        actuator : ActuatorConfig
            The loop's actuator (for a controller with its own pressure transducers).
        seed : int
            The run's seed.
        """
        return self.add(builder, prefix, current_limit_ma)

    def io(self, rod_in: float = 0.0):
        """Its ``LoopIo`` at the rod position ``rod_in`` [in], or None (the law alone).

        Parameters
        ----------
        rod_in : float
            Rod position, in.
        """
        return None

    def at_condition(self, condition) -> "Controller":
        """The law as it runs at the flight condition ``condition`` (an
        ``actuator.aero.FlightCondition``): itself, unless it reads the air data (a gain
        schedule). Applied wherever a law meets a loop or a linearised plant.

        Parameters
        ----------
        condition : FlightCondition
            The flight condition (``actuator.aero.FlightCondition``).
        """
        return self
