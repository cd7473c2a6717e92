"""Electro-hydraulic servo-actuator driving the surface (Section 3.5.1, Figs. 3.38-3.41).

Inch-pound-second units throughout (in, lbf, psi, in^3/s, lbf s^2/in); current in mA.

    servo amplifier   i = sat(i_cmd, +-10 mA)
    torque motor      T = Kt i - K_fw x_s                      (feedback wire closes the loop)
    armature/flapper  J x_f'' + B x_f' + K x_f = T             (eq. 3.40: x_f/T = (1/K)/(J/K s^2 + B/K s + 1))
    spool             A_s x_s' = K_f x_f                        (eq. 3.42: x_s/Q = 1/(A_s s))
    second stage      critically centred 4-way valve, Q = Kv w f(dp),  w = sat(x_s, max opening)
    chambers          V_i/beta P_i' = Q_i -+ C_l (P1 - P2) -+ A v, V_{1,2} = V0 +- A x
    rod + surface     M(x) v' + M'(x) v^2/2 = A (P1 - P2) - b v - F_c tanh(v/v_s)
                                              - (K_h theta + B_h theta') / r(x) + F_stops
                      M(x) = m + J_s / r(x)^2, r = dx/dtheta (kinematics.moment_arm_in)

f(dp) = dp / (dp^2 + dp_t^2)^(1/4) is sqrt(dp) for dp >> dp_t and laminar (linear) near zero,
so the orifice conductance stays finite and explicit integrators are not stiff near dp = 0.
At steady state the feedback wire gives x_s = Kt i / K_fw (a flow-control servovalve). The
valve saturates in its metering area: the opening w stops growing at the rated-flow opening
(0.0150 in) while the spool follows the feedback-wire balance (0.0185 in at 10 mA). So the
first stage is linear, which lets ``exact_first_stage`` solve it in closed form between PID
samples. (An earlier spool end stop, a stiff restoring rate beyond 0.0150 in, changed the
30 deg step by < 1e-3 deg and its metrics not at all, and made the first stage nonlinear.)

The continuous dynamics are written once with generic arithmetic and pydrake.math functions,
then turned into a SymbolicVectorSystem: C++ evaluation, and AutoDiff for Linearize.

Calibration (ideal position sensor, Table 3.9 PID, 30 deg step at 0.202 s)
-----------------------------------------------------------------------------
Every value in Ballesteros' parameter script is kept (marked B15 in ``ActuatorParams``). Two of
them fix the maximum port opening: 4 gpm rated flow / 1030 in^3/s/in = 0.0150 in, reached at
8.1 mA (the feedback-wire balance at 10 mA would be 0.0185 in), so the slew is limited to
6.6 in/s at no load. The load and loss values he did not publish were chosen physically and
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
  A public data set has 2.0e-4 (1 L/min at 5000 psi); half of it gives the dissertation's ~0.1 %.
* Damping. The critically centred valve adds almost nothing at null, and leakage and seal
  damping are small against Merritt's requirement for the PID's velocity gain
  K_v = Kp (Kt/K_fw) K_q / A = 49 1/s: 4 C_l beta / V_t + b / M = 2.9 + 3.9 1/s. A first
  calibration with only that damping passed the 30 deg step (saturation holds the loop open
  during the slew, friction holds the rod at the end) but limit-cycled at 43 Hz for a 0.5 deg
  step: the small-signal loop was unstable (found by the frequency analysis, see
  docs/frequency_analysis.md). The surface's aerodynamic hinge damping at the high-dynamic-
  pressure sizing condition, 10,000 in lbf s/rad (216 lbf s/in at the rod at mid-stroke;
  derivation at the parameter), supplies it: B_h / J_s = 113 1/s > K_v.

Result (RK3, accuracy 1e-3, converged against 1e-6): 30 deg step settling 0.720 s, overshoot
0.001 %, steady-state error -0.095 % (29.97 deg); 0.5 deg step 0.21 % overshoot, no limit
cycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pydrake.math as dm
from pydrake.symbolic import Variable
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, SymbolicVectorSystem

from drake_lvdt.actuator.kinematics import (
    KinematicsParams, moment_arm_in, surface_angle_rad, surface_deg_from_rod_in,
    triangle_terms)
from drake_lvdt.validation import check_choice, check_nonnegative, check_positive

GRAVITY_IN_PER_S2 = 386.088   # converts lb (mass) to lbf s^2/in
IN3_PER_GAL = 231.0

# State layout of the continuous actuator.
FLAPPER, FLAPPER_RATE, SPOOL, P1, P2, ROD, ROD_RATE = range(7)
STATE_NAMES = ("flapper_position", "flapper_velocity", "spool_position",
               "chamber1_pressure", "chamber2_pressure", "rod_position", "rod_velocity")
FIRST_STAGE_STATES = 3


@dataclass(frozen=True)
class ActuatorParams:
    """Servo-actuator and surface load.

    "B15" marks values from Ballesteros (2015)'s parameter script (see design.md, "Actuator:
    public reference values"); eq. numbers refer to the dissertation.
    """

    # Hydraulic supply (B15).
    supply_pressure_psi: float = 3000.0
    return_pressure_psi: float = 150.0
    # Servo amplifier: rated current, the amplifier's saturation (B15).
    current_limit_ma: float = 10.0
    # EHSV first stage (B15; eq. 3.40: 1/K = 0.01075, J/K = 4.731e-8, B/K = 1.72e-4).
    torque_motor_gain_inlb_per_ma: float = 0.025
    armature_stiffness_inlb_per_in: float = 93.0
    armature_damping_inlb_s_per_in: float = 0.016
    armature_inertia_inlb_s2_per_in: float = 4.4e-6
    feedback_wire_stiffness_inlb_per_in: float = 13.5
    first_stage_flow_gain_in3_per_s_per_in: float = 150.0   # eq. 3.42 numerator (B15)
    spool_end_area_in2: float = 0.026                        # eq. 3.42 (B15)
    # Rated flow at rated current, no load (B15). With the flow gain below it fixes the maximum
    # port opening, 4 gpm / 1030 in^3/s/in = 0.0150 in, less than the feedback-wire balance
    # at 10 mA (Kt i / K_fw = 0.0185 in): the ports are fully open from about 8.1 mA on.
    rated_flow_gpm: float = 4.0
    # EHSV second stage: no-load flow gain (B15); the orifice coefficient Kv follows from it.
    no_load_flow_gain_in3_per_s_per_in: float = 1030.0
    # Critically centred lands with a small radial clearance, equivalent to an opening of
    # 1e-5 in (0.07 % of travel) per land at null: null leakage Kv e sqrt((Ps - Pr)/2) =
    # 0.01 in^3/s. Practical critical-centre valves leak through this clearance (Merritt,
    # "Hydraulic Control Systems", 1967, Ch. 5); here it also makes the flow law smooth at
    # null, so that symbolic/AutoDiff linearisation at rest is defined.
    null_clearance_in: float = 1e-5
    # Laminar-turbulent transition of the orifice law. Simscape Fluids' "Orifice (IL)" uses a
    # similar smooth transition at a small fraction of the operating pressure drop
    # (MathWorks documentation, "laminar flow pressure ratio"); 20 psi is 1.4 % of the
    # 1425 psi no-load drop, so it does not change rated flow (< 0.01 %).
    laminar_transition_psi: float = 20.0
    # Actuator (B15): 2.240 in bore, 1.433 in rod -> 2.328 in^2 annulus, equal-area.
    piston_area_in2: float = 2.328
    chamber_volume_in3: float = 10.45          # per chamber at mid-stroke (B15)
    bulk_modulus_psi: float = 150_000.0        # effective, with hose and entrained air (B15)
    piston_mass_lb: float = 2.14               # (B15)
    rod_damping_lbf_s_per_in: float = 1.0      # viscous seal damping (B15)
    coulomb_friction_lbf: float = 150.0        # seal friction (B15)
    # tanh smoothing of Coulomb friction (Andersson, Soderberg & Bjorklund, "Friction models
    # for sliding dry, boundary and fluid lubricated contacts", Tribology Int. 40, 2007).
    friction_velocity_in_per_s: float = 0.02
    # Cross-piston internal leakage, laminar. Public sizing data (ACH1982/actuationSizingNewGenFD
    # on GitHub, "internalLeak_lpm = 1" at 5000 psi) is 2.0e-4 in^3/s/psi; calibrated to the
    # dissertation's 0.12 % steady-state error: half that value.
    leakage_in3_per_s_per_psi: float = 1.0e-4
    # Surface load (not in B15: chosen, see module docstring).
    # 10 kg m^2, cf. 270 kg m^2 for a 70 kN m surface in ACH1982/actuationSizingNewGenFD
    # (Loop4a/actuationInputDataDualTandem.m) scaled by hinge moment (3.05 / 70 kN m).
    surface_inertia_lbf_in_s2: float = 88.5
    # Aerodynamic hinge stiffness: 20,250 in lbf at the full (mechanical) deflection of 33.29
    # deg (Table 4.2), i.e. 0.75 of the B15 maximum hinge load (27,000 in lbf, which carries
    # gust and manoeuvre margins) and 0.53 of the 38,400 in lbf stall moment there
    # (ACH1982/actuationSizingNewGenFD sizes the stall moment at 1.5x the hinge moment,
    # "sizingCriteria = 2/3"). With the damping below it sets the 30 deg settling time.
    hinge_stiffness_inlb_per_rad: float = 0.75 * 27_000.0 / math.radians(33.29)
    # Aerodynamic hinge damping at the same high-dynamic-pressure sizing condition:
    # B = rho V S c^2 |C_h,delta_dot| / 4 with rho 1.225 kg/m^3, V 250 m/s, S 6 m^2, c 1.2 m and
    # |C_h,delta_dot| = 1.7 per rad (the flap-rate terms of Theodorsen's theory, NACA Report
    # 496, 1935, are of order 1-3): 1,130 N m s/rad = 10,000 in lbf s/rad, 216 lbf s/in at
    # the rod at mid-stroke (r = 6.81 in). It matters: the load resonance (~45 Hz) gets almost
    # no damping from the null-centred valve and the 1e-4 leakage (4 K_ce beta / V_t ~ 7 1/s),
    # while the PID's velocity constant is K_v ~ 49 1/s; Merritt's bound K_v < 2 zeta_h
    # omega_h = 4 K_ce beta / V_t + B / M needs B / M > 42 1/s (M ~ 1.9 lbf s^2/in reflected);
    # here B_h / J_s = 113 1/s. With 300 in lbf s/rad the 30 deg step still settles
    # (saturation and friction hide it) but a 0.5 deg step limit-cycles at 43 Hz
    # (docs/frequency_analysis.md).
    hinge_damping_inlb_s_per_rad: float = 10_000.0
    # End stops, reacted through the actuator attachment (B15: 2.05e5 lbf/in), with
    # Hunt-Crossley damping (Hunt & Crossley, J. Appl. Mech. 42, 1975) so contact is smooth.
    stop_stiffness_lbf_per_in: float = 2.05e5
    stop_damping_s_per_in: float = 0.5
    kinematics: KinematicsParams = field(default_factory=KinematicsParams)

    def __post_init__(self):
        for name in ("supply_pressure_psi", "current_limit_ma", "torque_motor_gain_inlb_per_ma",
                     "armature_stiffness_inlb_per_in", "armature_damping_inlb_s_per_in",
                     "armature_inertia_inlb_s2_per_in", "feedback_wire_stiffness_inlb_per_in",
                     "first_stage_flow_gain_in3_per_s_per_in", "spool_end_area_in2",
                     "rated_flow_gpm", "no_load_flow_gain_in3_per_s_per_in",
                     "null_clearance_in",
                     "laminar_transition_psi", "piston_area_in2", "chamber_volume_in3",
                     "bulk_modulus_psi", "piston_mass_lb", "friction_velocity_in_per_s",
                     "stop_stiffness_lbf_per_in"):
            check_positive(name, getattr(self, name))
        for name in ("return_pressure_psi", "rod_damping_lbf_s_per_in", "coulomb_friction_lbf",
                     "leakage_in3_per_s_per_psi", "surface_inertia_lbf_in_s2",
                     "hinge_stiffness_inlb_per_rad", "hinge_damping_inlb_s_per_rad",
                     "stop_damping_s_per_in"):
            check_nonnegative(name, getattr(self, name))
        if self.return_pressure_psi >= self.supply_pressure_psi:
            raise ValueError(
                f"return_pressure_psi = {self.return_pressure_psi!r} psi is invalid: must be "
                f"< supply_pressure_psi = {self.supply_pressure_psi!r} psi")
        swept = self.piston_area_in2 * self.kinematics.stroke_in
        if self.chamber_volume_in3 <= swept:
            raise ValueError(
                f"chamber_volume_in3 = {self.chamber_volume_in3!r} in^3 is invalid: must be > "
                f"piston_area_in2 * stroke_in = {swept:.3f} in^3 (chamber empties at a stop)")

    # Derived quantities -------------------------------------------------------------------
    @property
    def piston_mass_lbf_s2_per_in(self) -> float:
        return self.piston_mass_lb / GRAVITY_IN_PER_S2

    @property
    def spool_travel_limit_in(self) -> float:
        """Maximum port opening: rated flow / no-load flow gain (0.0150 in)."""
        return self.rated_flow_gpm * IN3_PER_GAL / 60.0 / self.no_load_flow_gain_in3_per_s_per_in

    @property
    def feedback_balance_spool_in(self) -> float:
        """Spool position where the feedback wire balances rated current: Kt i / K_fw."""
        return (self.torque_motor_gain_inlb_per_ma * self.current_limit_ma
                / self.feedback_wire_stiffness_inlb_per_in)

    @property
    def no_load_drop_psi(self) -> float:
        """Pressure drop across each metering land at no load: (Ps - Pr)/2."""
        return 0.5 * (self.supply_pressure_psi - self.return_pressure_psi)

    @property
    def orifice_coefficient(self) -> float:
        """Kv [in^3/s per in of opening per sqrt(psi)]: Q = Kv x_s sqrt(dp), chosen so that
        the no-load flow gain dQ/dx_s = Kv sqrt((Ps - Pr)/2) is the rated value."""
        return self.no_load_flow_gain_in3_per_s_per_in / math.sqrt(self.no_load_drop_psi)

    @property
    def rated_flow_in3_per_s(self) -> float:
        """No-load flow at full opening (15.4 in^3/s)."""
        return self.no_load_flow_gain_in3_per_s_per_in * self.spool_travel_limit_in

    @property
    def no_load_velocity_in_per_s(self) -> float:
        return self.rated_flow_in3_per_s / self.piston_area_in2


def orifice_flow_shape(dp, dp_t):
    """f(dp) = dp / (dp^2 + dp_t^2)^(1/4): sqrt(|dp|) sign(dp) when |dp| >> dp_t, laminar
    (dp / sqrt(dp_t)) near zero."""
    return dp / dm.sqrt(dm.sqrt(dp * dp + dp_t * dp_t))


def _clamp(x, lo, hi):
    return dm.min(dm.max(x, lo), hi)


def first_stage_derivatives(flapper, flapper_rate, spool, current_ma, p: ActuatorParams):
    """Torque motor, armature-flapper (eq. 3.40) and spool (eq. 3.42), with the amplifier
    saturation and the feedback-wire torque. Linear in the state: the valve's saturation is
    the port opening (``hydraulic_derivatives``), not a spool stop."""
    i = _clamp(current_ma, -p.current_limit_ma, p.current_limit_ma)
    torque = (p.torque_motor_gain_inlb_per_ma * i
              - p.feedback_wire_stiffness_inlb_per_in * spool)
    flapper_acc = (torque - p.armature_damping_inlb_s_per_in * flapper_rate
                   - p.armature_stiffness_inlb_per_in * flapper) / p.armature_inertia_inlb_s2_per_in
    spool_rate = p.first_stage_flow_gain_in3_per_s_per_in * flapper / p.spool_end_area_in2
    return [flapper_rate, flapper_acc, spool_rate]


def hydraulic_derivatives(p1, p2, rod, rod_rate, spool, p: ActuatorParams):
    """Second stage, chambers, rod and reflected surface load, for spool position ``spool``."""
    ps, pr, dpt = p.supply_pressure_psi, p.return_pressure_psi, p.laminar_transition_psi
    kv = p.orifice_coefficient
    w = _clamp(spool, -p.spool_travel_limit_in, p.spool_travel_limit_in)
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
    dq/dx = 4 g L, M' = -8 J L (2 g L^2 - q) / q^2 (= -2 J r' / r^3). Generic arithmetic."""
    length, g, q = triangle_terms(rod, p.kinematics)
    j_s = p.surface_inertia_lbf_in_s2
    mass = p.piston_mass_lbf_s2_per_in + j_s * (4.0 * length * length / q)
    dmass = -8.0 * j_s * length * (2.0 * g * length * length - q) / (q * q)
    return mass, dmass


def actuator_derivatives(state, current_ma, p: ActuatorParams = ActuatorParams()):
    """Time derivative of the 7-element state (layout ``STATE_NAMES``) for servo current
    ``current_ma``. Works on floats, AutoDiffXd and symbolic.Expression."""
    fs = first_stage_derivatives(state[FLAPPER], state[FLAPPER_RATE], state[SPOOL], current_ma, p)
    hy = hydraulic_derivatives(state[P1], state[P2], state[ROD], state[ROD_RATE], state[SPOOL], p)
    return fs + hy


def initial_state(p: ActuatorParams = ActuatorParams(), rod_in: float = 0.0) -> np.ndarray:
    """At rest, centred spool, both chambers at the null pressure (Ps + Pr)/2 plus the load."""
    k = p.kinematics
    theta = math.radians(surface_deg_from_rod_in(rod_in, k))
    dp_load = p.hinge_stiffness_inlb_per_rad * theta / moment_arm_in(rod_in, k) / p.piston_area_in2
    mid = 0.5 * (p.supply_pressure_psi + p.return_pressure_psi)
    x = np.zeros(7)
    x[P1], x[P2], x[ROD] = mid + 0.5 * dp_load, mid - 0.5 * dp_load, rod_in
    return x


def hydraulic_natural_frequency_hz(p: ActuatorParams = ActuatorParams(), rod_in: float = 0.0):
    """Load resonance sqrt(K_oil / M): K_oil = beta A^2 (1/V1 + 1/V2) (Merritt, "Hydraulic
    Control Systems", Wiley 1967), M the rod mass plus reflected surface inertia."""
    a, v0, beta = p.piston_area_in2, p.chamber_volume_in3, p.bulk_modulus_psi
    k_oil = beta * a * a * (1.0 / (v0 + a * rod_in) + 1.0 / (v0 - a * rod_in))
    arm = moment_arm_in(rod_in, p.kinematics)
    mass = p.piston_mass_lbf_s2_per_in + p.surface_inertia_lbf_in_s2 / arm ** 2
    return math.sqrt(k_oil / mass) / (2.0 * math.pi)


OUTPUT_PORTS = ("rod_position", "rod_velocity", "spool_position", "chamber_pressures",
                "surface_angle")


def _demux(builder, name, source_port, layout):
    """Split ``source_port`` into named pieces; ``layout`` is [(name, size), ...]."""
    demux = builder.AddNamedSystem(name, Demultiplexer([n for _, n in layout]))
    builder.Connect(source_port, demux.get_input_port(0))
    return {signal: demux.get_output_port(k) for k, (signal, _) in enumerate(layout)}


def _mechanical_outputs(p1, p2, rod, rod_rate, p):
    return [rod, rod_rate, p1, p2, surface_deg_from_rod_in(rod, p.kinematics)]


_MECHANICAL_LAYOUT = [("rod_position", 1), ("rod_velocity", 1), ("chamber_pressures", 2),
                      ("surface_angle", 1)]


FIRST_STAGES = ("continuous", "exact", "tustin")
# Units of the hydraulics' state [P1, P2, rod, rod velocity] ("exact", "tustin"): psi x 1000,
# in, in/s. Drake's error control is an absolute, unit-weighted infinity norm of the state
# error (IntegratorBase::CalcStateChangeNorm; pydrake does not expose the weights), so in psi
# a 1e-3 accuracy would ask for 1e-3 psi (2e-3 lbf on the piston) and the pressures would set
# every step. In kpsi one unit is ~2300 lbf on the piston, so the states weigh alike.
HYDRAULIC_STATE_UNITS = (1000.0, 1000.0, 1.0, 1.0)
# The block that holds the mechanical state, by first stage (see set_initial_state).
STATE_BLOCK = {"continuous": "servo_actuator_dynamics", "exact": "hydraulics",
               "tustin": "hydraulics"}


def add_servo_actuator(builder, p: ActuatorParams = ActuatorParams(),
                       first_stage: str = "continuous", current_hold_period_s: float = 0.002,
                       prefix: str = "") -> dict:
    """The actuator's blocks, added to ``builder`` with names prefixed by ``prefix`` (the loop
    adds them to its own diagram: every nested Diagram costs each integrator stage, measured
    ~15 % of the ideal loop for three of them). Returns the ports by name: input
    ``servo_current`` [mA]; outputs ``rod_position`` [in], ``rod_velocity`` [in/s],
    ``spool_position`` [in], ``chamber_pressures`` [psi, 2] and ``surface_angle`` [deg], all
    state-only (no direct feedthrough), except ``spool_position`` with ``"exact"``: the closed
    form between updates depends on the current held since the last one; and
    ``mechanical_outputs``, the state block's own output [rod position, rod velocity, P1, P2,
    surface angle (, spool position)], which a logger can read without the split. The block
    ``prefix + STATE_BLOCK[first_stage]`` holds the mechanical state (``set_initial_state``).

    ``first_stage``:

    * ``"continuous"``: one 7-state SymbolicVectorSystem (the reference, and what
      ``analysis.linearize`` linearises);
    * ``"exact"``: the first stage solved in closed form between current updates every
      ``current_hold_period_s`` (``exact_first_stage``), the hydraulics continuous. Same
      model, several times faster; only valid when the current changes at those instants
      (the PID's held output does);
    * ``"tustin"``: the dissertation's discretised first stage (eqs. 3.41, 3.43, 1e-5 s,
      unit delay in the feedback wire; see ``tustin.py``) driving the continuous hydraulics.
    """
    check_choice("first_stage", first_stage, FIRST_STAGES)
    if first_stage == "continuous":
        x = [Variable(n) for n in STATE_NAMES]
        i = Variable("servo_current")
        plant = builder.AddNamedSystem(prefix + STATE_BLOCK[first_stage], SymbolicVectorSystem(
            state=x, input=[i], dynamics=actuator_derivatives(x, i, p),
            output=_mechanical_outputs(x[P1], x[P2], x[ROD], x[ROD_RATE], p) + [x[SPOOL]]))
        ports = _demux(builder, prefix + "outputs", plant.get_output_port(0),
                       _MECHANICAL_LAYOUT + [("spool_position", 1)])
        ports["servo_current"] = plant.get_input_port(0)
        ports["mechanical_outputs"] = plant.get_output_port(0)
        return ports
    hyd = builder.AddNamedSystem(prefix + STATE_BLOCK[first_stage], make_hydraulics(p))
    if first_stage == "exact":
        from drake_lvdt.actuator import exact_first_stage as efs   # it imports us
        solution = efs.held_current_solution(p, current_hold_period_s)
        spool_port, current_port = efs.add_exact_first_stage(builder, p, solution, prefix)
    else:
        from drake_lvdt.actuator.tustin import add_tustin_first_stage   # tustin imports us
        spool_port, current_port = add_tustin_first_stage(builder, p, prefix=prefix)
    builder.Connect(spool_port, hyd.get_input_port(0))
    ports = _demux(builder, prefix + "outputs", hyd.get_output_port(0), _MECHANICAL_LAYOUT)
    ports["spool_position"] = spool_port
    ports["servo_current"] = current_port
    ports["mechanical_outputs"] = hyd.get_output_port(0)
    return ports


def make_servo_actuator(p: ActuatorParams = ActuatorParams(), first_stage: str = "continuous",
                        current_hold_period_s: float = 0.002):
    """``add_servo_actuator`` as a Diagram with those ports (named
    ``servo_actuator_{first_stage}``)."""
    builder = DiagramBuilder()
    ports = add_servo_actuator(builder, p, first_stage, current_hold_period_s)
    builder.ExportInput(ports["servo_current"], "servo_current")
    for name in OUTPUT_PORTS:      # the canonical order, so the variants number alike
        builder.ExportOutput(ports[name], name)
    diagram = builder.Build()
    diagram.set_name(f"servo_actuator_{first_stage}")
    return diagram


def make_hydraulics(p: ActuatorParams = ActuatorParams()) -> SymbolicVectorSystem:
    """Continuous second stage + rod + surface, state in ``HYDRAULIC_STATE_UNITS``. Input: the
    spool position [in]. Output [rod in, rod velocity in/s, P1 psi, P2 psi, surface deg],
    state only."""
    z = [Variable(n) for n in STATE_NAMES[FIRST_STAGE_STATES:]]
    x = [zi * unit for zi, unit in zip(z, HYDRAULIC_STATE_UNITS)]
    spool = Variable("spool_position_in")
    rates = [r / unit for r, unit in zip(hydraulic_derivatives(*x, spool, p),
                                         HYDRAULIC_STATE_UNITS)]
    return SymbolicVectorSystem(state=z, input=[spool], dynamics=rates,
                                output=_mechanical_outputs(*x, p))


def set_initial_state(actuator_context, p: ActuatorParams = ActuatorParams(),
                      rod_in: float = 0.0, x0=None) -> None:
    """Put the actuator at rest (``initial_state``), or in ``x0`` (7-vector, physical units),
    in its own context: the actuator Diagram's (``actuator.GetMyMutableContextFromRoot``), or
    in a diagram built with ``add_servo_actuator`` its ``STATE_BLOCK``'s. The
    SymbolicVectorSystem's default state is all zeros, i.e. empty chambers: always call this.
    'exact' and 'tustin' start their (discrete) first stage at rest."""
    x0 = initial_state(p, rod_in) if x0 is None else np.asarray(x0, dtype=float)
    n = actuator_context.get_continuous_state_vector().size()
    if n == 7:
        actuator_context.SetContinuousState(x0)
        return
    if np.any(x0[:FIRST_STAGE_STATES] != 0.0):
        raise ValueError("first_stage='exact' and 'tustin' start from rest (zero first-stage "
                         "state and current before t = 0): use first_stage='continuous' for "
                         f"x0 = {x0[:FIRST_STAGE_STATES]}")
    hyd = np.zeros(n)        # hydraulics first; 'exact' adds the spool block's unused state
    hyd[:4] = x0[FIRST_STAGE_STATES:] / np.array(HYDRAULIC_STATE_UNITS)
    actuator_context.SetContinuousState(hyd)
