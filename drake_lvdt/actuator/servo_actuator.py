"""Electro-hydraulic servo-actuator driving the surface (Section 3.5.1, Figs. 3.38-3.41).

The actuator is assembled here from its parts: ``params`` (the values, cited), ``ehsv`` (the
first stage's physics), ``hydraulics`` (valve, chambers, rod and reflected surface load) and
one of the first-stage formulations of ``first_stage`` (registry ``FIRST_STAGES``).

At steady state the feedback wire gives x_s = Kt i / K_fw (a flow-control servovalve), 0.0185
in at the rated 10 mA, where the valve passes its rated 4 gpm at no load: the flow gain is the
rated flow over that travel (``ActuatorParams.flow_gain_in3_per_s_per_in``), so rated current,
travel and flow agree and no clamp is needed (the first stage's step response is monotone, so
the spool stays within the rated travel). The first stage is linear, which lets
``first_stage.exact`` solve it in closed form between PID samples.

Calibration (ideal position sensor, Table 3.9 PID, 30 deg step at 0.202 s)
-----------------------------------------------------------------------------
Every value in Ballesteros' parameter script is kept (marked B15 in ``ActuatorParams``) but
one: his spool flow gain, 1030 in^3/s/in, gives 19.07 in^3/s at the rated travel, 1.24x his
rated 4 gpm, and an earlier version hid that by clamping the opening at 0.0150 in (reached at
8.1 mA). The flow gain now follows from the rated flow and travel, 832 in^3/s/in, so the slew
is limited to 6.6 in/s at no load, at 10 mA. The load and loss values he did not publish were chosen physically and
then checked against the dissertation's step (651 ms 1 % settling, 0.12 %, no overshoot):

* Surface inertia J_s = 10 kg m^2 (88.5 lbf in s^2). Scaling a public sizing data set (270 kg m^2
  for a 70 kN m surface) by maximum hinge moment (3.05 kN m here) gives 12 kg m^2; a 60 kg,
  1 m chord rudder (m c^2/3, mass forward of mid-chord) gives about 10. Reflected to the rod,
  J_s / r^2 = 1.9 lbf s^2/in, 350 times the piston: it sets the load resonance,
  sqrt(2 beta A^2 / V0 / M) = 45 Hz at mid-stroke. The step barely depends on it (x0.5 or x2
  changes settling by < 2 ms).
* Hinge stiffness K_h = 34,850 in lbf/rad: 20,250 in lbf at the full 33.29 deg, 0.75 of the
  27,000 in lbf maximum hinge load and 0.53 of the 38,400 in lbf stall moment. The load
  pressure slows the slew (flow ~ sqrt(1 - P_L / (Ps - Pr))) and, with the damping below, sets
  the settling time.
* Leakage C_l = 1.0e-4 in^3/s/psi. With a critically centred valve the held load costs position
  error mostly through leakage: Q = C_l P_L needs a spool offset, i.e. a current, i.e. an error.
  A public data set has 2.0e-4 (1 L/min at 5000 psi); half of it gave the dissertation's ~0.1 %
  with the earlier valve; with the consistent one (lower flow gain at null, and the valve's own
  pressure-flow coefficient from its null pressure gain) the error is -0.13 %.
* Damping. The critically centred valve adds little at null, and leakage and seal damping are
  small against Merritt's requirement for the PID's velocity gain
  K_v = Kp (Kt/K_fw) K_q / A = 40 1/s: 4 (C_l + K_c0) beta / V_t = 5.0 1/s, b / M small. A first
  calibration with only that damping passed the 30 deg step (saturation holds the loop open
  during the slew, friction holds the rod at the end) but limit-cycled at 43 Hz for a 0.5 deg
  step: the small-signal loop was unstable (found by the frequency analysis, see
  docs/frequency_analysis.md). The surface's aerodynamic hinge damping at the high-dynamic-
  pressure sizing condition, 10,000 in lbf s/rad (216 lbf s/in at the rod at mid-stroke;
  derivation at the parameter), supplies it: B_h / J_s = 113 1/s > K_v.

Result (``drake-lvdt step --sensor ideal``, sizing condition): 30 deg step settling 0.730 s,
overshoot 0.002 %, steady-state error -0.134 % (29.96 deg); 0.5 deg step 0.17 % overshoot,
settled in 0.150 s, no limit cycle. At lower rho V the aerodynamic damping is gone and so is
the small-signal stability of this PID (``docs/controllers.md``).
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

    ``first_stage`` is a variant of ``FIRST_STAGES`` (its parameter dataclass or its name:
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
    """
    variant = FIRST_STAGES.resolve(first_stage)
    return FIRST_STAGES.of(variant).add(builder, p, variant, current_hold_period_s, prefix)


def make_servo_actuator(p: ActuatorParams = ActuatorParams(),
                        first_stage=ContinuousFirstStage(),
                        current_hold_period_s: float = PidParams.period_s):
    """``add_servo_actuator`` as a Diagram with those ports, named
    ``servo_actuator_{first stage name}``. The standalone actuator defaults to the continuous
    first stage, the reference formulation, which takes any current and linearises as one
    continuous system (the loop's ``exact`` needs a current held per controller period)."""
    variant = FIRST_STAGES.resolve(first_stage)
    builder = DiagramBuilder()
    ports = add_servo_actuator(builder, p, variant, current_hold_period_s)
    builder.ExportInput(ports["servo_current"], "servo_current")
    for name in OUTPUT_PORTS:      # the canonical order, so the variants number alike
        builder.ExportOutput(ports[name], name)
    diagram = builder.Build()
    diagram.set_name(f"servo_actuator_{FIRST_STAGES.name_of(variant)}")
    return diagram


def set_initial_state(root_context, state_system, p: ActuatorParams, first_stage,
                      rod_in: float = 0.0, x0=None) -> None:
    """Put the actuator at rest at ``rod_in`` (``initial_state``), or in ``x0`` (7 elements,
    physical units, layout ``hydraulics.STATE_NAMES``), in the context of ``state_system``
    (``add_servo_actuator(...)["state_system"]``) inside ``root_context``. Not needed for the
    rest state at mid stroke: that is the default context."""
    variant = FIRST_STAGES.resolve(first_stage)
    x0 = initial_state(p, rod_in) if x0 is None else x0
    FIRST_STAGES.of(variant).set_state(
        state_system, state_system.GetMyMutableContextFromRoot(root_context), x0, p)
