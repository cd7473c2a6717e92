"""The analog front end's kind: what a formulation of LVDT + noise + filter + range converter
+ the ADCs' sample-and-hold provides, and its registry ``FRONT_ENDS``.

A front end is a frozen dataclass subclass of :class:`FrontEnd` with a ``name``;
``build(builder, acquisition, schedule, seed, core_position, core_velocity) -> (frame_voltages
port, {name: port to export})`` adds the blocks that turn the core position and velocity
(normalised) into the held voltages of one frame, in the layout of
``adc.sampler.AdcPairSampler``; ``integrator(control_period_s)`` is the ``SimulatorConfig`` it
needs, or None for the loop's default; ``options`` the acquisition options it models beyond
the dissertation's circuit (``"fault"``, ``"bias_network"``, ``"injection"``, ``"monitors"``,
``"transient_filter"`` for a filter other than the simplified one, ``"analog_demodulator"``).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

from drake_lvdt.registry import Registry, Variant

FRONT_ENDS = Registry("front end", modules=("drake_lvdt.frontends.frame_front_end",
                                            "drake_lvdt.frontends.continuous_front_end"))


@dataclass(frozen=True)
class FrontEnd(Variant, registry=FRONT_ENDS, requires=("options",)):
    """An analog front end (see the module docstring)."""

    @abc.abstractmethod
    def build(self, builder, acq, schedule, seed: int, core_position, core_velocity):
        """Add the front end of the acquisition configuration ``acq``; returns
        (``frame_voltages`` port, {exported name: port}).

        Parameters
        ----------
        builder : DiagramBuilder
            The builder the blocks are added to.
        acq : AcquisitionConfig
            The acquisition chain.
        schedule : AdcSchedule
            The ADC schedule (samples per frame, frame and sample periods).
        seed : int
            The run's seed (every random stream of the front end), >= 0.
        core_position : OutputPort
            The normalised core position (-1..1 over the stroke).
        core_velocity : OutputPort
            The normalised core velocity, 1/s.
        """

    @abc.abstractmethod
    def integrator(self, control_period_s: float):
        """The ``SimulatorConfig`` this front end needs, or None for the loop's default.

        Parameters
        ----------
        control_period_s : float
            The loop's control period (its events stop the integrator), s.
        """

    def check(self, acq) -> None:
        """A rule of its own on the acquisition chain ``acq``: raise ``ParameterError``.

        Parameters
        ----------
        acq : AcquisitionConfig
            The acquisition chain the front end serves.
        """
