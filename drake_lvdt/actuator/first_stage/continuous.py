"""The reference formulation: the whole actuator as one 7-state SymbolicVectorSystem.

Drake integrates the first stage with the hydraulics (``hydraulics.actuator_derivatives``);
its 732 Hz armature pair then limits the integrator's step. This is what
``analysis.linearize`` linearises and what the fast formulations are tested against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import Variable
from pydrake.systems.primitives import SymbolicVectorSystem

from drake_lvdt.actuator.first_stage.formulation import FirstStage
from drake_lvdt.actuator.hydraulics import (
    MECHANICAL_LAYOUT, P1, P2, ROD, ROD_RATE, SPOOL, STATE_NAMES, _mechanical_outputs,
    actuator_derivatives, demux_outputs, physical_state, rest_state, ripple_time,
    supply_pressure, time_argument)

UNITS = (1.0,) * len(STATE_NAMES)
BLOCK = "servo_actuator_dynamics"


@dataclass(frozen=True)
class ContinuousFirstStage(FirstStage, name="continuous", label="continuous (7 states)",
                           color="tab:gray", doc="The reference formulation: the whole "
                           "actuator as one 7-state SymbolicVectorSystem."):
    """No parameters: the first stage is integrated with the rest of the actuator."""

    held_current = False

    def add(self, builder, p, hold_period_s: float, prefix: str = ""):
        plant = builder.AddNamedSystem(prefix + BLOCK, make_dynamics(p))
        ports = demux_outputs(builder, prefix + "outputs", plant.get_output_port(0),
                              MECHANICAL_LAYOUT + [("spool_position", 1)])
        ports.update(servo_current=plant.get_input_port(0),
                     mechanical_outputs=plant.get_output_port(0), state_system=plant)
        return ports

    def set_state(self, system, context, x0, p) -> None:
        context.SetContinuousState(np.asarray(x0, dtype=float) - rest_state(p))


def make_dynamics(p) -> SymbolicVectorSystem:
    """The 7-state actuator: input servo current [mA]; state the deviation from
    ``rest_state``; output [rod in, rod velocity in/s, P1 psi, P2 psi, surface deg, spool in],
    state only.

    Parameters
    ----------
    p : ActuatorParams
        The actuator's parameters.
    """
    z = [Variable(n) for n in STATE_NAMES]
    x = physical_state(z, rest_state(p), UNITS)
    i = Variable("servo_current")
    time = ripple_time(p)
    return SymbolicVectorSystem(
        state=z, input=[i], dynamics=actuator_derivatives(x, i, p, supply_pressure(p, time)),
        output=_mechanical_outputs(x[P1], x[P2], x[ROD], x[ROD_RATE], p) + [x[SPOOL]],
        **time_argument(time))
