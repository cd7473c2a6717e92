"""Parameters of the electro-hydraulic servo-actuator and its surface load (Section 3.5.1).

Inch-pound-second units throughout (in, lbf, psi, in^3/s, lbf s^2/in); current in mA. Each
value is cited where it is set: "B15" are Ballesteros (2015)'s, the rest are chosen from the
public references named next to them (calibration: ``drake_lvdt.actuator.servo_actuator``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from drake_lvdt.actuator.aero import (CONDITIONS, FlightCondition, SurfaceAero,
                                     hinge_damping_inlb_s_per_rad, hinge_stiffness_inlb_per_rad)
from drake_lvdt.actuator.kinematics import KinematicsParams
from drake_lvdt.validation import (ParameterError, check_instance, check_int_at_least,
                                   check_nonnegative, check_positive)

GRAVITY_IN_PER_S2 = 386.088   # converts lb (mass) to lbf s^2/in
IN3_PER_GAL = 231.0


@dataclass(frozen=True)
class SupplyRipple:
    """The pump's pressure ripple at the actuator, Ps(t) = Ps + A sin(2 pi f t), f the
    piston frequency (pistons x shaft speed; its harmonics are left out). Defaults: a
    9-piston engine-driven pump at 3750 rpm, 562.5 Hz; the amplitude, 50 psi (1.7 % of the
    supply), is assumed (no pump or system specification checked).

    Parameters
    ----------
    amplitude_psi : float
        Ripple amplitude A, >= 0 (and < supply - return pressure, checked by ``ActuatorParams``).
    pistons : int
        Number of pump pistons, >= 1.
    shaft_speed_rpm : float
        Pump shaft speed, rpm, > 0.
    """

    amplitude_psi: float = 50.0
    pistons: int = 9
    shaft_speed_rpm: float = 3750.0

    def __post_init__(self):
        check_nonnegative("amplitude_psi", self.amplitude_psi, "psi")
        check_int_at_least("pistons", self.pistons, 1)
        check_positive("shaft_speed_rpm", self.shaft_speed_rpm, "rpm")

    @property
    def frequency_hz(self) -> float:
        return self.pistons * self.shaft_speed_rpm / 60.0


@dataclass(frozen=True)
class ActuatorParams:
    """Servo-actuator and surface load.

    "B15" marks values from Ballesteros (2015)'s parameter script (the rudder channel of his
    MATLAB model, built on Constantino 2010); eq. numbers refer to the dissertation.

    Parameters
    ----------
    supply_pressure_psi : float
        Supply pressure Ps (its steady part), > 0.
    return_pressure_psi : float
        Return pressure Pr, >= 0 and < ``supply_pressure_psi``.
    rating_supply_pressure_psi : float
        Supply pressure at which the valve's catalogue figures (rated flow, null pressure gain)
        hold, > 0.
    rating_return_pressure_psi : float
        Return pressure of that rating, >= 0 and < ``rating_supply_pressure_psi``.
    current_limit_ma : float
        Rated current, the servo amplifier's saturation, > 0.
    torque_motor_gain_inlb_per_ma : float
        Torque-motor gain Kt, > 0.
    armature_stiffness_inlb_per_in : float
        Armature-flapper stiffness K (eq. 3.40), > 0.
    armature_damping_inlb_s_per_in : float
        Armature-flapper damping B (eq. 3.40), > 0.
    armature_inertia_inlb_s2_per_in : float
        Armature-flapper inertia J (eq. 3.40), > 0.
    feedback_wire_stiffness_inlb_per_in : float
        Feedback-wire stiffness K_fw, > 0.
    first_stage_flow_gain_in3_per_s_per_in : float
        First-stage flow per flapper displacement K_f (eq. 3.42), > 0.
    spool_end_area_in2 : float
        Spool end area A_s (eq. 3.42), > 0.
    rated_flow_gpm : float
        No-load flow at rated current at the rating pressures, US gal/min, > 0.
    null_pressure_gain_ratio : float
        Blocked-port load pressure per 1 % of rated current at the rating pressures, as a fraction
        of the supply pressure, > 0 (it sets the null clearance).
    laminar_transition_psi : float
        Pressure drop dp_t of the orifice law's laminar-turbulent transition, > 0.
    piston_area_in2 : float
        Piston annulus area A (equal-area actuator), > 0.
    chamber_volume_in3 : float
        Volume V0 of each chamber at mid stroke, > ``piston_area_in2`` * ``kinematics.stroke_in``.
    bulk_modulus_psi : float
        Effective bulk modulus beta (oil with hose and entrained air), > 0.
    piston_mass_lb : float
        Piston and rod mass, lb (mass), > 0.
    rod_damping_lbf_s_per_in : float
        Viscous seal damping b, >= 0.
    coulomb_friction_lbf : float
        Seal Coulomb friction F_c, >= 0.
    friction_velocity_in_per_s : float
        Velocity v_s of the Coulomb friction's tanh smoothing, > 0.
    leakage_in3_per_s_per_psi : float
        Laminar cross-piston leakage coefficient C_l, >= 0.
    surface_inertia_lbf_in_s2 : float
        Surface inertia about the hinge J_s, >= 0.
    surface : SurfaceAero
        The surface's area, chord and hinge-moment derivatives (the aerodynamic hinge load).
    condition : FlightCondition
        The flight condition of the hinge load (default ``aero.CONDITIONS["sizing"]``).
    stop_stiffness_lbf_per_in : float
        Stiffness k of the end stops (the actuator attachment), > 0.
    stop_damping_s_per_in : float
        Hunt-Crossley damping c of the stops (force k d (1 + c v)), s/in, >= 0.
    kinematics : KinematicsParams
        The installation geometry (RLC triangle and stroke).
    supply_ripple : SupplyRipple | None
        The pump's pressure ripple on the supply (amplitude < Ps - Pr); None: a steady supply.
    """

    # Hydraulic supply (B15). The valve's catalogue figures below (rated flow, null pressure
    # gain) hold at the rating pressures ``rating_*``; another supply pressure keeps the same
    # valve (its orifice coefficient and null clearance), so its flow and pressure gain follow.
    supply_pressure_psi: float = 3000.0
    return_pressure_psi: float = 150.0
    rating_supply_pressure_psi: float = 3000.0
    rating_return_pressure_psi: float = 150.0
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
    # Rated flow: the no-load flow at rated current at the rating pressures (B15, 4 gpm =
    # 15.4 in^3/s; ``operating_rated_flow_gpm`` at another supply). The valve's
    # data are the rated flow and the rated spool travel, K_t i_rated / K_fw = 0.0185 in (the
    # torque motor and feedback wire above), so the flow gain at null follows from them,
    # 15.4 / 0.0185 = 832 in^3/s/in (``flow_gain_in3_per_s_per_in``). B15's 1030 in^3/s/in
    # disagrees with them: at the rated travel it gives 19.07 in^3/s, 1.24x the rated flow.
    rated_flow_gpm: float = 4.0
    # Null pressure gain: blocked-port load pressure per 1 % of rated current, as a fraction
    # of the supply pressure. Moog's servovalve catalogues: "The pressure gain at null for
    # servovalves exceeds 30 % of supply pressure for commands of 1 % of rated current, and
    # normally is between 60 % and 80 %" (quoted in "Pressure gain - an important valve
    # characteristic", Power & Motion). It sets the lands' radial clearance at null
    # (``null_clearance_in``, 5.0e-4 in at 0.7), hence the valve's pressure-flow coefficient
    # K_c0 = K_q0 / K_p0 = 7.3e-5 in^3/s/psi and its null leakage, 0.42 in^3/s (0.11 gpm,
    # plausible beside the 0.2-0.6 gpm total internal leakage, pilot stage included, of
    # valves of this size). Practical critical-centre valves leak through this clearance
    # (Merritt, "Hydraulic Control Systems", 1967, Sec. 5.3); it also keeps the flow law
    # smooth at null, so that symbolic/AutoDiff linearisation at rest is defined.
    null_pressure_gain_ratio: float = 0.7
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
    # Aerodynamic hinge load: the surface's hinge-moment derivatives (``aero.SurfaceAero``) at
    # a flight condition (``aero.CONDITIONS``; ``sizing``, the calibration's high-q point, by
    # default). At ``sizing``: 20,250 in lbf at the full deflection of 33.29 deg (Table 4.2),
    # 0.75 of the B15 maximum hinge load (27,000 in lbf, which carries gust and manoeuvre
    # margins) and 0.53 of the 38,400 in lbf stall moment there (ACH1982/
    # actuationSizingNewGenFD sizes the stall moment at 1.5x the hinge moment,
    # "sizingCriteria = 2/3"); and 10,000 in lbf s/rad of damping (216 lbf s/in at the rod at
    # mid-stroke). The damping matters: the load resonance (~45 Hz) gets almost no damping
    # from the null-centred valve and the 1e-4 leakage (4 K_ce beta / V_t ~ 7 1/s), while the
    # PID's velocity constant is K_v ~ 49 1/s; Merritt's bound K_v < 2 zeta_h omega_h =
    # 4 K_ce beta / V_t + B / M needs B / M > 42 1/s (M ~ 1.9 lbf s^2/in reflected); at
    # ``sizing`` B_h / J_s = 113 1/s, at lower rho V much less (docs/frequency_analysis.md).
    surface: SurfaceAero = field(default_factory=SurfaceAero)
    condition: FlightCondition = field(default_factory=lambda: CONDITIONS["sizing"])
    # End stops, reacted through the actuator attachment (B15: 2.05e5 lbf/in), with
    # Hunt-Crossley damping (Hunt & Crossley, J. Appl. Mech. 42, 1975) so contact is smooth.
    stop_stiffness_lbf_per_in: float = 2.05e5
    stop_damping_s_per_in: float = 0.5
    kinematics: KinematicsParams = field(default_factory=KinematicsParams)
    # Pump ripple on the supply pressure (None: a steady supply).
    supply_ripple: SupplyRipple | None = None

    def __post_init__(self):
        for name in ("supply_pressure_psi", "rating_supply_pressure_psi", "current_limit_ma", "torque_motor_gain_inlb_per_ma",
                     "armature_stiffness_inlb_per_in", "armature_damping_inlb_s_per_in",
                     "armature_inertia_inlb_s2_per_in", "feedback_wire_stiffness_inlb_per_in",
                     "first_stage_flow_gain_in3_per_s_per_in", "spool_end_area_in2",
                     "rated_flow_gpm",
                     "null_pressure_gain_ratio",
                     "laminar_transition_psi", "piston_area_in2", "chamber_volume_in3",
                     "bulk_modulus_psi", "piston_mass_lb", "friction_velocity_in_per_s",
                     "stop_stiffness_lbf_per_in"):
            check_positive(name, getattr(self, name))
        for name in ("return_pressure_psi", "rating_return_pressure_psi",
                     "rod_damping_lbf_s_per_in", "coulomb_friction_lbf",
                     "leakage_in3_per_s_per_psi", "surface_inertia_lbf_in_s2",
                     "stop_damping_s_per_in"):
            check_nonnegative(name, getattr(self, name))
        if self.return_pressure_psi >= self.supply_pressure_psi:
            raise ParameterError("return_pressure_psi", self.return_pressure_psi,
                                 f"is invalid: must be < supply_pressure_psi = "
                                 f"{self.supply_pressure_psi!r} psi", "psi")
        if self.rating_return_pressure_psi >= self.rating_supply_pressure_psi:
            raise ParameterError("rating_return_pressure_psi", self.rating_return_pressure_psi,
                                 f"is invalid: must be < rating_supply_pressure_psi = "
                                 f"{self.rating_supply_pressure_psi!r} psi", "psi")
        check_instance("supply_ripple", self.supply_ripple, SupplyRipple, allow_none=True)
        if (self.supply_ripple is not None and self.supply_ripple.amplitude_psi
                >= self.supply_pressure_psi - self.return_pressure_psi):
            raise ParameterError("supply_ripple.amplitude_psi", self.supply_ripple.amplitude_psi,
                                 "is invalid: must be < supply_pressure_psi - "
                                 "return_pressure_psi", "psi")
        check_instance("surface", self.surface, SurfaceAero)
        check_instance("condition", self.condition, FlightCondition)
        swept = self.piston_area_in2 * self.kinematics.stroke_in
        if self.chamber_volume_in3 <= swept:
            raise ParameterError("chamber_volume_in3", self.chamber_volume_in3,
                                 f"is invalid: must be > piston_area_in2 * kinematics.stroke_in "
                                 f"= {swept:.3f} in^3 (the chamber empties at a stop)", "in^3")

    # Derived quantities -------------------------------------------------------------------
    @property
    def hinge_stiffness_inlb_per_rad(self) -> float:
        """K_h at the flight condition (``aero.hinge_stiffness_inlb_per_rad``)."""
        return hinge_stiffness_inlb_per_rad(self.surface, self.condition)

    @property
    def hinge_damping_inlb_s_per_rad(self) -> float:
        """B_h at the flight condition (``aero.hinge_damping_inlb_s_per_rad``)."""
        return hinge_damping_inlb_s_per_rad(self.surface, self.condition)

    @property
    def piston_mass_lbf_s2_per_in(self) -> float:
        return self.piston_mass_lb / GRAVITY_IN_PER_S2

    @property
    def rated_spool_travel_in(self) -> float:
        """Spool position where the feedback wire balances rated current, K_t i / K_fw
        (0.0185 in). The first stage's step response is monotone (poles -953 and
        -1342 +- 4096j rad/s), so the spool never travels further while the current is within
        the amplifier's limit: the ports need no clamp."""
        return (self.torque_motor_gain_inlb_per_ma * self.current_limit_ma
                / self.feedback_wire_stiffness_inlb_per_in)

    @property
    def flow_gain_in3_per_s_per_in(self) -> float:
        """No-load flow gain at null, rated flow / rated spool travel (832 in^3/s/in)."""
        return self.rated_flow_in3_per_s / self.rated_spool_travel_in

    @property
    def null_clearance_in(self) -> float:
        """Opening of each land at null, e, from the null pressure gain at the rating
        pressures. With both lands of a side open by e/2 at null the blocked-port load
        pressure is P_L = 2 (Ps - Pr) x_s / e (linearised, turbulent orifices), so
        e = 2 (Ps - Pr) x_1 / (g Ps) with x_1 the spool travel of 1 % of rated current and g
        ``null_pressure_gain_ratio``, Ps and Pr the rating pressures. A geometric property of
        the valve: the same at any supply pressure."""
        x1 = 0.01 * self.rated_spool_travel_in
        ps, pr = self.rating_supply_pressure_psi, self.rating_return_pressure_psi
        return 2.0 * (ps - pr) * x1 / (self.null_pressure_gain_ratio * ps)

    @property
    def no_load_drop_psi(self) -> float:
        """Pressure drop across each metering land at no load: (Ps - Pr)/2."""
        return 0.5 * (self.supply_pressure_psi - self.return_pressure_psi)

    @property
    def orifice_coefficient(self) -> float:
        """Kv [in^3/s per in of opening per sqrt(psi)]: Q = Kv x_s sqrt(dp), chosen so that
        the no-load flow gain dQ/dx_s = Kv sqrt((Ps - Pr)/2) at the rating pressures is the
        rated figures' one; a property of the valve, the same at any supply pressure."""
        rated_drop = 0.5 * (self.rating_supply_pressure_psi - self.rating_return_pressure_psi)
        return self.flow_gain_in3_per_s_per_in / math.sqrt(rated_drop)

    @property
    def operating_rated_flow_gpm(self) -> float:
        """The no-load flow at rated current at this supply pressure, Kv x_rated
        sqrt((Ps - Pr)/2): ``rated_flow_gpm`` at the rating pressures (3.2228 gpm at 2000 psi
        for the default valve)."""
        q = (self.orifice_coefficient * self.rated_spool_travel_in
             * math.sqrt(self.no_load_drop_psi))
        return q * 60.0 / IN3_PER_GAL

    @property
    def operating_null_pressure_gain_ratio(self) -> float:
        """The null pressure gain at this supply pressure, 2 (Ps - Pr) x_1 / (e Ps), as a
        fraction of this supply pressure (0.6816 at 2000 psi for the default valve)."""
        x1 = 0.01 * self.rated_spool_travel_in
        return (2.0 * (self.supply_pressure_psi - self.return_pressure_psi) * x1
                / (self.null_clearance_in * self.supply_pressure_psi))

    @property
    def rated_flow_in3_per_s(self) -> float:
        """No-load flow at rated current (15.4 in^3/s)."""
        return self.rated_flow_gpm * IN3_PER_GAL / 60.0

    @property
    def no_load_velocity_in_per_s(self) -> float:
        return self.rated_flow_in3_per_s / self.piston_area_in2
