"""The surface's aerodynamic hinge load at a flight condition.

    H = q S c (C_h,delta delta + C_h,delta_dot delta_dot c / (2 V))        q = rho V^2 / 2

so the hinge stiffness K_h = -q S c C_h,delta and the hinge damping
B_h = -q S c C_h,delta_dot c / (2V) = -rho V S c^2 C_h,delta_dot / 4 follow the flight
condition: K_h with the dynamic pressure, B_h with rho V. On the ground (no airflow) both are
zero. The density is the International Standard Atmosphere's (ICAO Doc 7488; U.S. Standard
Atmosphere 1976) up to 20 km.

The surface's parameters (``SurfaceAero``) reproduce, at the ``sizing`` condition, the load the
actuator was calibrated with: 20,250 in lbf of hinge moment at the full mechanical deflection
of 33.29 deg (0.75 of Ballesteros' 27,000 in lbf maximum hinge load) and 10,000 in lbf s/rad of
hinge damping (rho V S c^2 |C_h,delta_dot| / 4 with rho 1.225 kg/m^3, V 250 m/s, S 6 m^2,
c 1.2 m and |C_h,delta_dot| ~ 1.7 per rad, of the order of the flap-rate terms of Theodorsen's
theory, NACA Report 496, 1935). Both derivatives are read back from that load: C_h,delta =
-0.0143 per rad, a closely balanced surface (plain flaps without aerodynamic balance are an
order of magnitude stiffer), and C_h,delta_dot = -1.708 per rad. Their ratio, 120, is large: the
damping the calibration assumed is generous next to the stiffness, which is why the loop's
stability must not rest on it (``docs/controllers.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from drake_lvdt.validation import ParameterError, check_nonnegative, check_positive, check_range

# International Standard Atmosphere (ICAO Doc 7488/3; U.S. Standard Atmosphere, 1976).
ISA_T0_K = 288.15
ISA_P0_PA = 101_325.0
ISA_LAPSE_K_PER_M = 0.0065          # troposphere, to 11 km
ISA_TROPOPAUSE_M = 11_000.0
ISA_R_J_PER_KG_K = 287.05287
ISA_G0_M_PER_S2 = 9.80665
#: The model's atmosphere ends here: above 20 km the ISA has another lapse rate, and no
#: condition of this surface's envelope is there.
MAX_ALTITUDE_M = 20_000.0
MAX_AIRSPEED_M_PER_S = 400.0        # beyond any subsonic transport's dive speed
N_M_TO_IN_LBF = 8.850745793490557   # 1 N m = 8.8507 in lbf


def isa_temperature_k(altitude_m: float) -> float:
    """Temperature of the ISA [K]: the troposphere's lapse rate to 11 km, then isothermal.

    Parameters
    ----------
    altitude_m : float
        Geopotential altitude, 0..20,000 m (``MAX_ALTITUDE_M``).
    """
    check_range("altitude_m", altitude_m, 0.0, MAX_ALTITUDE_M, "m")
    return ISA_T0_K - ISA_LAPSE_K_PER_M * min(altitude_m, ISA_TROPOPAUSE_M)


def isa_pressure_pa(altitude_m: float) -> float:
    """Static pressure of the ISA: the troposphere's power law, then isothermal to 20 km.

    Parameters
    ----------
    altitude_m : float
        Geopotential altitude, 0..20,000 m (``MAX_ALTITUDE_M``).
    """
    t = isa_temperature_k(altitude_m)
    exponent = ISA_G0_M_PER_S2 / (ISA_R_J_PER_KG_K * ISA_LAPSE_K_PER_M)
    if altitude_m <= ISA_TROPOPAUSE_M:
        return ISA_P0_PA * (t / ISA_T0_K) ** exponent
    p11 = ISA_P0_PA * (t / ISA_T0_K) ** exponent
    return p11 * math.exp(-ISA_G0_M_PER_S2 * (altitude_m - ISA_TROPOPAUSE_M)
                          / (ISA_R_J_PER_KG_K * t))


def isa_density_kg_m3(altitude_m: float) -> float:
    """rho = p / (R T): 1.225 at sea level, 0.3639 at 11 km, 0.0880 at 20 km (geopotential).

    Parameters
    ----------
    altitude_m : float
        Geopotential altitude, 0..20,000 m (``MAX_ALTITUDE_M``).
    """
    return isa_pressure_pa(altitude_m) / (ISA_R_J_PER_KG_K * isa_temperature_k(altitude_m))


@dataclass(frozen=True)
class FlightCondition:
    """Where the surface flies: true airspeed and ISA (geopotential) altitude, or the airspeed
    and the dynamic pressure given directly (then the density is 2 q / V^2 and ``altitude_m``
    must be left at 0).

    Parameters
    ----------
    airspeed_m_s : float
        True airspeed, 0..400 m/s (``MAX_AIRSPEED_M_PER_S``).
    altitude_m : float
        ISA geopotential altitude, 0..20,000 m; must be 0 when ``dynamic_pressure_pa`` is given.
    dynamic_pressure_pa : float | None
        Dynamic pressure q, Pa, >= 0 (0 at zero airspeed); None: from the ISA density at
        ``altitude_m``.
    """

    airspeed_m_s: float = 250.0
    altitude_m: float = 0.0
    dynamic_pressure_pa: float | None = None

    def __post_init__(self):
        check_range("airspeed_m_s", self.airspeed_m_s, 0.0, MAX_AIRSPEED_M_PER_S, "m/s")
        check_range("altitude_m", self.altitude_m, 0.0, MAX_ALTITUDE_M, "m")
        if self.dynamic_pressure_pa is not None:
            check_nonnegative("dynamic_pressure_pa", self.dynamic_pressure_pa, "Pa")
            if self.altitude_m != 0.0:
                raise ParameterError("dynamic_pressure_pa", self.dynamic_pressure_pa,
                                     "is invalid with altitude_m: give either the altitude "
                                     "(ISA density) or the dynamic pressure", "Pa")
            if self.airspeed_m_s == 0.0 and self.dynamic_pressure_pa > 0.0:
                raise ParameterError("dynamic_pressure_pa", self.dynamic_pressure_pa,
                                     "is invalid at airspeed_m_s = 0: no airflow, no dynamic "
                                     "pressure", "Pa")

    @property
    def density_kg_m3(self) -> float:
        if self.dynamic_pressure_pa is not None:
            v = self.airspeed_m_s
            return 2.0 * self.dynamic_pressure_pa / (v * v) if v > 0 else 0.0
        return isa_density_kg_m3(self.altitude_m)

    @property
    def q_pa(self) -> float:
        """Dynamic pressure [Pa]."""
        if self.dynamic_pressure_pa is not None:
            return self.dynamic_pressure_pa
        return 0.5 * self.density_kg_m3 * self.airspeed_m_s ** 2

    @property
    def rho_v(self) -> float:
        """rho V [kg/(m^2 s)]: what the aerodynamic damping scales with."""
        return self.density_kg_m3 * self.airspeed_m_s


#: Named conditions (sea level unless stated). ``sizing`` is the high-dynamic-pressure point
#: the actuator was calibrated at and the reproduction's default.
CONDITIONS = {
    "ground": FlightCondition(airspeed_m_s=0.0),                     # no airflow: ground checks
    "taxi": FlightCondition(airspeed_m_s=15.0),                      # ~30 kt
    "approach": FlightCondition(airspeed_m_s=70.0),                  # ~136 kt
    "climb": FlightCondition(airspeed_m_s=180.0, altitude_m=5_000.0),
    "cruise": FlightCondition(airspeed_m_s=240.0, altitude_m=11_000.0),  # ~M 0.81
    "sizing": FlightCondition(airspeed_m_s=250.0),                   # sea level, ~486 kt
}


def condition_named(name: str) -> FlightCondition:
    """The preset flight condition called ``name`` (``CONDITIONS``).

    Parameters
    ----------
    name : str
        One of the names of ``CONDITIONS`` (another is refused).
    """
    try:
        return CONDITIONS[name]
    except KeyError:
        raise ParameterError("condition", name, "is unknown: choose one of "
                             + ", ".join(map(repr, CONDITIONS))) from None


def name_of(condition: FlightCondition) -> str | None:
    """The name of a preset condition, or None.

    Parameters
    ----------
    condition : FlightCondition
        The flight condition.
    """
    return next((k for k, v in CONDITIONS.items() if v == condition), None)


_SIZING = CONDITIONS["sizing"]
_HINGE_MOMENT_AT_STOP_INLB = 0.75 * 27_000.0     # 0.75 of Ballesteros' maximum hinge load
_STOP_RAD = math.radians(33.29)                   # the full mechanical deflection (Table 4.2)
_HINGE_DAMPING_INLB_S = 10_000.0                  # the calibration's aerodynamic damping


@dataclass(frozen=True)
class SurfaceAero:
    """Area, chord and hinge-moment derivatives of the surface (module docstring).

    Parameters
    ----------
    area_m2 : float
        Surface area S, > 0.
    chord_m : float
        Surface chord c, > 0.
    ch_delta_per_rad : float
        Hinge-moment derivative C_h,delta, -5..0 (restoring).
    ch_delta_dot_per_rad : float
        Hinge-moment derivative C_h,delta_dot (with the rate normalised by c / 2V), -5..0.
    """

    area_m2: float = 6.0
    chord_m: float = 1.2
    # Both from the calibration's load at the sizing condition: -K_h / (q S c) = -0.0143 and
    # -4 B_h / (rho V S c^2) = -1.708 per rad.
    ch_delta_per_rad: float = -(_HINGE_MOMENT_AT_STOP_INLB / _STOP_RAD / N_M_TO_IN_LBF
                                / (_SIZING.q_pa * 6.0 * 1.2))
    ch_delta_dot_per_rad: float = -(4.0 * _HINGE_DAMPING_INLB_S / N_M_TO_IN_LBF
                                    / (_SIZING.rho_v * 6.0 * 1.2 ** 2))

    def __post_init__(self):
        check_positive("area_m2", self.area_m2, "m^2")
        check_positive("chord_m", self.chord_m, "m")
        for name in ("ch_delta_per_rad", "ch_delta_dot_per_rad"):
            value = getattr(self, name)
            check_range(name, value, -5.0, 0.0, "1/rad")   # restoring, as a stable surface


def hinge_stiffness_inlb_per_rad(surface: SurfaceAero, condition: FlightCondition) -> float:
    """K_h = -q S c C_h,delta [in lbf/rad].

    Parameters
    ----------
    surface : SurfaceAero
        The surface's area, chord and hinge-moment derivatives.
    condition : FlightCondition
        The flight condition (its dynamic pressure).
    """
    return (-condition.q_pa * surface.area_m2 * surface.chord_m * surface.ch_delta_per_rad
            * N_M_TO_IN_LBF)


def hinge_damping_inlb_s_per_rad(surface: SurfaceAero, condition: FlightCondition) -> float:
    """B_h = -rho V S c^2 C_h,delta_dot / 4 [in lbf s/rad].

    Parameters
    ----------
    surface : SurfaceAero
        The surface's area, chord and hinge-moment derivatives.
    condition : FlightCondition
        The flight condition (its rho V).
    """
    return (-0.25 * condition.rho_v * surface.area_m2 * surface.chord_m ** 2
            * surface.ch_delta_dot_per_rad * N_M_TO_IN_LBF)
