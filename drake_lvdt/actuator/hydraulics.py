"""Second stage, chambers, rod and reflected surface load of the servo-actuator (Fig. 3.38).

    second stage      critically centred 4-way valve, Q = Kv w f(dp), w the land opening
    chambers          V_i/beta P_i' = Q_i -+ C_l (P1 - P2) -+ A v, V_{1,2} = V0 +- A x
    rod + surface     M(x) v' + M'(x) v^2/2 = A (P1 - P2) - b v - F_c tanh(v/v_s)
                                              - (K_h theta + B_h theta') / r(x) + F_stops
                      M(x) = m + J_s / r(x)^2, r = dx/dtheta (kinematics.moment_arm_in)

f(dp) = dp / (dp^2 + dp_t^2)^(1/4) is sqrt(dp) for dp >> dp_t and laminar (linear) near zero,
so the orifice conductance stays finite and explicit integrators are not stiff near dp = 0.
Written once with generic arithmetic (floats, AutoDiffXd, symbolic); ``make_hydraulics`` turns
it into a SymbolicVectorSystem (C++ evaluation, AutoDiff for ``Linearize``).

State blocks hold the *deviation* from the rest state (``initial_state`` at mid stroke, in
the units of ``HYDRAULIC_STATE_UNITS``), so a default context is the actuator at rest, not
empty chambers.
"""

from __future__ import annotations

import math

import numpy as np
import pydrake.math as dm
from pydrake.symbolic import Variable
from pydrake.systems.primitives import SymbolicVectorSystem

from drake_lvdt.actuator.ehsv import first_stage_derivatives
from drake_lvdt.actuator.kinematics import (
    moment_arm_in, surface_angle_rad, surface_deg_from_rod_in, triangle_terms)
from drake_lvdt.actuator.params import ActuatorParams

# State layout of the continuous actuator.
FLAPPER, FLAPPER_RATE, SPOOL, P1, P2, ROD, ROD_RATE = range(7)
STATE_NAMES = ("flapper_position", "flapper_velocity", "spool_position",
               "chamber1_pressure", "chamber2_pressure", "rod_position", "rod_velocity")
FIRST_STAGE_STATES = 3
# Units of the hydraulics' state [P1, P2, rod, rod velocity] ("exact", "tustin"): psi x 1000,
# in, in/s. Drake's error control is an absolute, unit-weighted infinity norm of the state
# error (IntegratorBase::CalcStateChangeNorm; pydrake does not expose the weights), so in psi
# a 1e-3 accuracy would ask for 1e-3 psi (2e-3 lbf on the piston) and the pressures would set
# every step. In kpsi one unit is ~2300 lbf on the piston, so the states weigh alike.
HYDRAULIC_STATE_UNITS = (1000.0, 1000.0, 1.0, 1.0)

def orifice_flow_shape(dp, dp_t):
    """f(dp) = dp / (dp^2 + dp_t^2)^(1/4): sqrt(|dp|) sign(dp) when |dp| >> dp_t, laminar
    (dp / sqrt(dp_t)) near zero.

    Parameters
    ----------
    dp : float, AutoDiffXd or Expression
        Pressure drop across the orifice, psi.
    dp_t : float
        Laminar-turbulent transition pressure, psi.
    """
    return dp / dm.sqrt(dm.sqrt(dp * dp + dp_t * dp_t))


def supply_pressure(p: ActuatorParams, t=None):
    """Ps [psi] at time ``t``: the steady supply, plus the pump ripple if there is one
    (``ActuatorParams.supply_ripple``; generic arithmetic, ``t`` may be a symbolic Variable).

    Parameters
    ----------
    p : ActuatorParams
        The actuator (its supply pressure and ripple).
    t : float or Variable or None
        Time, s; used only with a ripple (None: a steady supply).
    """
    r = p.supply_ripple
    if r is None:
        return p.supply_pressure_psi
    return p.supply_pressure_psi + r.amplitude_psi * dm.sin(2.0 * math.pi * r.frequency_hz * t)


def hydraulic_derivatives(p1, p2, rod, rod_rate, spool, p: ActuatorParams, supply_psi=None):
    """Second stage, chambers, rod and reflected surface load, for spool position ``spool``
    (``supply_psi``: the supply pressure, if not the steady ``p.supply_pressure_psi``).

    Parameters
    ----------
    p1 : float, AutoDiffXd or Expression
        Chamber 1 pressure, psi.
    p2 : float, AutoDiffXd or Expression
        Chamber 2 pressure, psi.
    rod : float, AutoDiffXd or Expression
        Rod position from mid stroke, in.
    rod_rate : float, AutoDiffXd or Expression
        Rod velocity, in/s.
    spool : float, AutoDiffXd or Expression
        Spool position, in.
    p : ActuatorParams
        The actuator's parameters.
    supply_psi : float, Expression or None
        Supply pressure, psi; None: the steady ``p.supply_pressure_psi``.
    """
    ps, pr, dpt = p.supply_pressure_psi, p.return_pressure_psi, p.laminar_transition_psi
    if supply_psi is not None:
        ps = supply_psi
    kv = p.orifice_coefficient
    w = spool      # within the rated travel while the current is limited (params)
    # Land openings, smooth max(+-w, 0): w_pos - w_neg = w exactly (flow gain unchanged) and
    # both equal e/2 at null, a radial-clearance leak that keeps d/dx_s finite at x_s = 0.
    e = p.null_clearance_in
    root = dm.sqrt(w * w + e * e)
    w_pos = 0.5 * (root + w)     # opens P->1 and 2->T
    w_neg = 0.5 * (root - w)     # opens P->2 and 1->T
    q1 = kv * (w_pos * orifice_flow_shape(ps - p1, dpt) - w_neg * orifice_flow_shape(p1 - pr, dpt))
    q2 = kv * (w_neg * orifice_flow_shape(ps - p2, dpt) - w_pos * orifice_flow_shape(p2 - pr, dpt))
    q_leak = p.leakage_in3_per_s_per_psi * (p1 - p2)
    a = p.piston_area_in2
    v1 = p.chamber_volume_in3 + a * rod
    v2 = p.chamber_volume_in3 - a * rod
    p1_rate = p.bulk_modulus_psi / v1 * (q1 - q_leak - a * rod_rate)
    p2_rate = p.bulk_modulus_psi / v2 * (q2 + q_leak + a * rod_rate)

    # Surface rigidly tied to the rod through the RLC triangle: theta(x), arm r = dx/dtheta
    # = sqrt(q) / (2 L) (kinematics.triangle_terms), so 1/r = 2 L / sqrt(q), 1/r^2 = 4 L^2 / q.
    k = p.kinematics
    length, g, q = triangle_terms(rod, k)
    theta = surface_angle_rad(rod, k)
    inv_arm = 2.0 * length / dm.sqrt(q)
    inv_arm_sq = 4.0 * length * length / q
    # Hinge moment K_h theta + B_h theta', theta' = v / r, reflected to the rod: / r.
    hinge_force = (p.hinge_stiffness_inlb_per_rad * theta * inv_arm
                   + p.hinge_damping_inlb_s_per_rad * rod_rate * inv_arm_sq)
    # Hunt-Crossley stops: force k d (1 + c v_in), never pulling.
    s = k.stroke_in
    pen_ext = dm.max(rod - s, 0.0)
    pen_ret = dm.max(-s - rod, 0.0)
    k_s, c_s = p.stop_stiffness_lbf_per_in, p.stop_damping_s_per_in
    f_stops = k_s * (pen_ret * dm.max(1.0 - c_s * rod_rate, 0.0)
                     - pen_ext * dm.max(1.0 + c_s * rod_rate, 0.0))
    force = (a * (p1 - p2) - p.rod_damping_lbf_s_per_in * rod_rate
             - p.coulomb_friction_lbf * dm.tanh(rod_rate / p.friction_velocity_in_per_s)
             - hinge_force + f_stops)
    # Lagrange with T = M(x) v^2 / 2: M v' = F - M'(x) v^2 / 2.
    mass, dmass = reflected_inertia(rod, p)
    rod_acc = (force - 0.5 * dmass * rod_rate * rod_rate) / mass
    return [p1_rate, p2_rate, rod_rate, rod_acc]


def reflected_inertia(rod, p: ActuatorParams):
    """(M, dM/dx) [lbf s^2/in, lbf s^2/in^2]: rod mass plus surface inertia reflected through
    the horn, M = m + J / r^2 = m + 4 J L^2 / q (``kinematics.triangle_terms``); with
    dq/dx = 4 g L, M' = -8 J L (2 g L^2 - q) / q^2 (= -2 J r' / r^3). Generic arithmetic.

    Parameters
    ----------
    rod : float, AutoDiffXd or Expression
        Rod position from mid stroke, in.
    p : ActuatorParams
        The actuator (piston mass, surface inertia, kinematics).
    """
    length, g, q = triangle_terms(rod, p.kinematics)
    j_s = p.surface_inertia_lbf_in_s2
    mass = p.piston_mass_lbf_s2_per_in + j_s * (4.0 * length * length / q)
    dmass = -8.0 * j_s * length * (2.0 * g * length * length - q) / (q * q)
    return mass, dmass


def actuator_derivatives(state, current_ma, p: ActuatorParams = ActuatorParams(),
                         supply_psi=None):
    """Time derivative of the 7-element state (layout ``STATE_NAMES``) for servo current
    ``current_ma`` (and supply pressure ``supply_psi``, default the steady one). Works on
    floats, AutoDiffXd and symbolic.Expression.

    Parameters
    ----------
    state : sequence
        The 7-element state, layout ``STATE_NAMES`` (in, in/s, in, psi, psi, in, in/s).
    current_ma : float, AutoDiffXd or Expression
        The commanded servo current (limited by the amplifier), mA.
    p : ActuatorParams
        The actuator's parameters.
    supply_psi : float, Expression or None
        Supply pressure, psi; None: the steady ``p.supply_pressure_psi``.
    """
    fs = first_stage_derivatives(state[FLAPPER], state[FLAPPER_RATE], state[SPOOL], current_ma, p)
    hy = hydraulic_derivatives(state[P1], state[P2], state[ROD], state[ROD_RATE], state[SPOOL], p,
                               supply_psi)
    return fs + hy


def initial_state(p: ActuatorParams = ActuatorParams(), rod_in: float = 0.0) -> np.ndarray:
    """At rest, centred spool, both chambers at the null pressure (Ps + Pr)/2 plus the load.

    Parameters
    ----------
    p : ActuatorParams
        The actuator's parameters.
    rod_in : float
        Rod position from mid stroke at rest, in.
    """
    k = p.kinematics
    theta = math.radians(surface_deg_from_rod_in(rod_in, k))
    dp_load = p.hinge_stiffness_inlb_per_rad * theta / moment_arm_in(rod_in, k) / p.piston_area_in2
    mid = 0.5 * (p.supply_pressure_psi + p.return_pressure_psi)
    x = np.zeros(7)
    x[P1], x[P2], x[ROD] = mid + 0.5 * dp_load, mid - 0.5 * dp_load, rod_in
    return x


def hydraulic_natural_frequency_hz(p: ActuatorParams = ActuatorParams(), rod_in: float = 0.0):
    """Load resonance sqrt(K_oil / M): K_oil = beta A^2 (1/V1 + 1/V2) (Merritt, "Hydraulic
    Control Systems", Wiley 1967), M the rod mass plus reflected surface inertia.

    Parameters
    ----------
    p : ActuatorParams
        The actuator's parameters.
    rod_in : float
        Rod position from mid stroke where the resonance is evaluated, in.
    """
    a, v0, beta = p.piston_area_in2, p.chamber_volume_in3, p.bulk_modulus_psi
    k_oil = beta * a * a * (1.0 / (v0 + a * rod_in) + 1.0 / (v0 - a * rod_in))
    arm = moment_arm_in(rod_in, p.kinematics)
    mass = p.piston_mass_lbf_s2_per_in + p.surface_inertia_lbf_in_s2 / arm ** 2
    return math.sqrt(k_oil / mass) / (2.0 * math.pi)


def _mechanical_outputs(p1, p2, rod, rod_rate, p):
    return [rod, rod_rate, p1, p2, surface_deg_from_rod_in(rod, p.kinematics)]


MECHANICAL_LAYOUT = [("rod_position", 1), ("rod_velocity", 1), ("chamber_pressures", 2),
                     ("surface_angle", 1)]


def rest_state(p: ActuatorParams = ActuatorParams()) -> np.ndarray:
    """The state the actuator's blocks are relative to: at rest at mid stroke.

    Parameters
    ----------
    p : ActuatorParams
        The actuator's parameters.
    """
    return initial_state(p, 0.0)


def physical_state(z, reference, units):
    """x = reference + z * unit per element (generic arithmetic; zero offsets are skipped so
    the symbolic expressions stay as small as without an offset).

    Parameters
    ----------
    z : sequence
        The state, as deviations in the units ``units``.
    reference : sequence
        The reference (rest) state, physical units.
    units : sequence of float
        The unit of each element (``HYDRAULIC_STATE_UNITS``).
    """
    return [zi * u + r if r != 0.0 else zi * u for zi, r, u in zip(z, reference, units)]


def make_hydraulics(p: ActuatorParams = ActuatorParams()) -> SymbolicVectorSystem:
    """Continuous second stage + rod + surface. State: deviation from ``rest_state`` in
    ``HYDRAULIC_STATE_UNITS`` (kpsi, kpsi, in, in/s), so the default context is at rest.
    Input: the spool position [in]. Output [rod in, rod velocity in/s, P1 psi, P2 psi, surface
    deg], state only.

    Parameters
    ----------
    p : ActuatorParams
        The actuator's parameters.
    """
    z = [Variable(n) for n in STATE_NAMES[FIRST_STAGE_STATES:]]
    x = physical_state(z, rest_state(p)[FIRST_STAGE_STATES:], HYDRAULIC_STATE_UNITS)
    spool = Variable("spool_position_in")
    time = ripple_time(p)
    rates = [r / unit for r, unit in zip(hydraulic_derivatives(
        *x, spool, p, supply_pressure(p, time)), HYDRAULIC_STATE_UNITS)]
    return SymbolicVectorSystem(state=z, input=[spool], dynamics=rates,
                                output=_mechanical_outputs(*x, p), **time_argument(time))


def ripple_time(p: ActuatorParams):
    """The symbolic time of a system whose supply ripples, else None (a time-invariant
    system).

    Parameters
    ----------
    p : ActuatorParams
        The actuator (its ``supply_ripple``).
    """
    return None if p.supply_ripple is None else Variable("t")


def time_argument(time) -> dict:
    """``SymbolicVectorSystem``'s ``time`` keyword when the system depends on time.

    Parameters
    ----------
    time : Variable or None
        The system's symbolic time; None: time-invariant.
    """
    return {} if time is None else {"time": time}


def demux_outputs(builder, name, source_port, layout):
    """Split ``source_port`` into named pieces; ``layout`` is [(name, size), ...].

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the block is added to.
    name : str
        Name of the Demultiplexer block.
    source_port : OutputPort
        The vector output to split.
    layout : list of (str, int)
        The pieces' names and sizes, in order.
    """
    from pydrake.systems.primitives import Demultiplexer

    demux = builder.AddNamedSystem(name, Demultiplexer([n for _, n in layout]))
    builder.Connect(source_port, demux.get_input_port(0))
    return {signal: demux.get_output_port(k) for k, (signal, _) in enumerate(layout)}


HYDRAULICS_BLOCK = "hydraulics"


def add_hydraulics(builder, p: ActuatorParams, add_first_stage, prefix: str = ""):
    """The hydraulics driven by a first stage: ``add_first_stage(builder)`` adds it and returns
    its (spool position output, servo current input). Returns the actuator's ports by name
    (see ``servo_actuator.add_servo_actuator``), ``state_system`` the hydraulics block.

    Parameters
    ----------
    builder : DiagramBuilder
        The builder the blocks are added to.
    p : ActuatorParams
        The actuator's parameters.
    add_first_stage : callable
        ``add_first_stage(builder)`` adds the first stage and returns (spool position output port,
        servo current input port).
    prefix : str
        Prefix of the blocks' names.
    """
    hyd = builder.AddNamedSystem(prefix + HYDRAULICS_BLOCK, make_hydraulics(p))
    spool_port, current_port = add_first_stage(builder)
    builder.Connect(spool_port, hyd.get_input_port(0))
    ports = demux_outputs(builder, prefix + "outputs", hyd.get_output_port(0), MECHANICAL_LAYOUT)
    ports.update(spool_position=spool_port, servo_current=current_port,
                 mechanical_outputs=hyd.get_output_port(0), state_system=hyd)
    return ports


def set_hydraulic_state(context, x0, p: ActuatorParams, formulation: str) -> None:
    """Put the mechanical part of the 7-element state ``x0`` into the hydraulics' context.
    Formulations with a sampled first stage start it from rest (zero state and current
    before t = 0), so its part of ``x0`` must be zero.

    Parameters
    ----------
    context : Context
        The hydraulics block's context.
    x0 : array_like
        The 7-element physical state (layout ``STATE_NAMES``), its first-stage part zero.
    p : ActuatorParams
        The actuator's parameters.
    formulation : str
        The first stage's name, for the message.
    """
    from drake_lvdt.validation import ParameterError

    x0 = np.asarray(x0, dtype=float)
    if np.any(x0[:FIRST_STAGE_STATES] != 0.0):
        raise ParameterError("x0[:3] (first stage)", x0[:FIRST_STAGE_STATES].tolist(),
                             f"is invalid: first_stage={formulation!r} starts from rest (zero "
                             "first-stage state and current before t = 0); use "
                             "first_stage='continuous' for another initial first stage")
    z = (x0[FIRST_STAGE_STATES:] - rest_state(p)[FIRST_STAGE_STATES:]) / np.array(
        HYDRAULIC_STATE_UNITS)
    state = context.get_mutable_continuous_state_vector()
    value = state.CopyToVector()
    value[:z.size] = z
    state.SetFromVector(value)
