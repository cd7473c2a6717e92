"""Trim and linearisation of the continuous servo-actuator (Section 3.5.1, Figs. 3.38-3.41).

Plant: servo current [mA] in; rod position [in], surface angle [deg] and load pressure P1 - P2
[psi] out; the 7 states of
``hydraulics.STATE_NAMES``. The linear model is Drake's ``Linearize`` of the actuator's
continuous formulation (``first_stage.continuous``: one 7-state SymbolicVectorSystem, AutoDiff
through the same expressions the simulation integrates), in its own context taken from the
actuator diagram's context with ``GetMyContextFromRoot``.

Trim. At rest at surface angle theta the rod holds the hinge moment K_h theta, so
P1 - P2 = K_h theta / (r A); the cross-piston leakage C_l (P1 - P2) must be fed by the valve,
which needs a small steady spool opening, i.e. a small current (0.15 mA at 30 deg). The trim is
found numerically: ``scipy.optimize.root`` on the five non-trivial derivatives
(flapper acceleration, spool rate, both chamber pressure rates, rod acceleration) with
flapper position, spool position, P1, P2 and the current as unknowns, rod position fixed and
both velocities zero.

Coulomb friction. The model's seal friction F_c tanh(v / v_s) (150 lbf, v_s = 0.02 in/s) has
slope F_c / v_s = 7500 lbf s/in at v = 0: linearised at rest it acts as a damper 4000 times the
viscous seal damping, locks the rod against the oil spring and replaces the hydraulic resonance
by two real poles. That is the right small-signal model only for motions slower than v_s
(micro-slip). For motions well above v_s the tanh is saturated and its incremental slope is
zero except near velocity reversals, so the default treatment (``friction="none"``) removes
F_c for the linearisation. ``"describing_function"`` instead adds the sinusoidal-input
describing function of Coulomb friction, b_eq = 4 F_c / (pi V) (Gelb & Vander Velde,
"Multiple-Input Describing Functions", 1968), for a rod velocity amplitude V;
``"smoothed"`` keeps the tanh as written (the at-rest slope). ``friction_comparison`` shows
the three side by side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from pydrake.systems.primitives import Linearize
from scipy.optimize import root

from drake_lvdt.actuator.kinematics import moment_arm_in, rod_in_from_surface_deg
from drake_lvdt.actuator.first_stage.continuous import ContinuousFirstStage, make_dynamics
from drake_lvdt.actuator.hydraulics import (
    FLAPPER, FLAPPER_RATE, P1, P2, ROD_RATE, SPOOL, actuator_derivatives,
    hydraulic_natural_frequency_hz, initial_state)
from drake_lvdt.actuator.params import ActuatorParams
from drake_lvdt.validation import check_choice, check_positive

FRICTION_TREATMENTS = ("none", "smoothed", "describing_function")
TRIM_POINTS_DEG = (-30.0, -15.0, 0.0, 15.0, 30.0)
# Rows of the continuous actuator's output [rod, rod rate, P1, P2, surface, spool].
_ROD_ROW, _P1_ROW, _P2_ROW, _SURFACE_ROW = 0, 2, 3, 4
OUTPUT_NAMES = ("rod_position_in", "surface_angle_deg", "load_pressure_psi")


@dataclass(frozen=True)
class Trim:
    """An equilibrium of the actuator at rest under the hinge load.

    Parameters
    ----------
    surface_deg : float
        The surface angle of the trim, deg.
    rod_in : float
        The rod position of the trim (eq. 4.6 of ``surface_deg``), in.
    current_ma : float
        The servo current that holds it, mA.
    state : np.ndarray
        The trim state (7,), layout ``hydraulics.STATE_NAMES``, in the continuous formulation's
        units.
    max_residual : float
        The largest |derivative| the solver left, in each state's rate unit (below 1e-6).
    """

    surface_deg: float
    rod_in: float
    current_ma: float
    state: np.ndarray            # 7 states, layout STATE_NAMES
    max_residual: float          # largest |derivative| left by the solver (SI of each state)

    @property
    def load_pressure_psi(self) -> float:
        return float(self.state[P1] - self.state[P2])


@dataclass(frozen=True)
class LinearPlant:
    """dx/dt = A dx + B di, [d rod_in, d surface_deg, d load_pressure_psi] = C dx + D di about
    ``trim`` (outputs ``OUTPUT_NAMES``).

    Parameters
    ----------
    A : np.ndarray
        The state matrix (7, 7), 1/s, on the states of ``hydraulics.STATE_NAMES``.
    B : np.ndarray
        The input matrix (7, 1), state rates per mA of servo current.
    C : np.ndarray
        The output matrix (3, 7): rod position [in], surface angle [deg], load pressure P1 - P2
        [psi] per state unit.
    D : np.ndarray
        The feedthrough (3, 1), output units per mA (zero for this plant).
    trim : Trim
        The equilibrium the model is linearised about.
    friction : str
        The friction treatment of the Jacobian, one of ``FRICTION_TREATMENTS``.
    params : ActuatorParams
        The actuator's parameters as linearised (the friction treatment applied, no supply ripple).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    trim: Trim
    friction: str
    params: ActuatorParams

    def rod_output(self):
        """(A, B, C, D) with the rod position [in] as the only output."""
        return self.A, self.B, self.C[:1], self.D[:1]

    def frequency_response(self, freq_hz) -> np.ndarray:
        """G(j 2 pi f), shape (len(f), 3): [rod in/mA, surface deg/mA, load pressure psi/mA].

        Parameters
        ----------
        freq_hz : float or array_like
            The frequencies, Hz.
        """
        s = 2j * np.pi * np.atleast_1d(np.asarray(freq_hz, float))
        n = self.A.shape[0]
        return np.array([(self.C @ np.linalg.solve(si * np.eye(n) - self.A, self.B)
                          + self.D)[:, 0] for si in s])


def find_trim(p: ActuatorParams = ActuatorParams(), surface_deg: float = 0.0) -> Trim:
    """Rest equilibrium at ``surface_deg`` with the hinge load (see module docstring).

    Parameters
    ----------
    p : ActuatorParams
        The actuator (its kinematics, hydraulics and hinge load).
    surface_deg : float
        The surface angle held at rest, deg.
    """
    rod = float(rod_in_from_surface_deg(float(surface_deg), p.kinematics))
    x0 = initial_state(p, rod)
    # Residual scales: accelerations [in/s^2] ~ 1e3, pressure rates [psi/s] ~ 1e5.
    scale = np.array([1e3, 1.0, 1e5, 1e5, 1e3])

    def state_of(z):
        x = x0.copy()
        x[FLAPPER], x[SPOOL], x[P1], x[P2] = z[:4]
        x[FLAPPER_RATE] = x[ROD_RATE] = 0.0
        return x

    def residual(z):
        d = actuator_derivatives(list(state_of(z)), z[4], p)
        return np.array([d[FLAPPER_RATE], d[SPOOL], d[P1], d[P2], d[ROD_RATE]]) / scale

    sol = root(residual, [0.0, 0.0, x0[P1], x0[P2], 0.0], method="hybr")
    resid = float(np.max(np.abs(residual(sol.x) * scale)))
    if not resid < 1e-6:       # near the stops the first solve can stop just short: polish
        sol = root(residual, sol.x, method="lm", options={"xtol": 1e-15, "ftol": 1e-15})
        resid = float(np.max(np.abs(residual(sol.x) * scale)))
    x = state_of(sol.x)
    if not resid < 1e-6:
        raise RuntimeError(f"no trim found at {surface_deg} deg: residual {resid:.3g}")
    return Trim(float(surface_deg), rod, float(sol.x[4]), x, resid)


def _treated_params(p: ActuatorParams, friction: str, velocity_amplitude_in_per_s=None):
    check_choice("friction", friction, FRICTION_TREATMENTS)
    if p.supply_ripple is not None:      # a disturbance, not part of the linear plant
        p = replace(p, supply_ripple=None)
    if friction == "smoothed":
        return p
    extra = 0.0
    if friction == "describing_function":
        check_positive("velocity_amplitude_in_per_s", velocity_amplitude_in_per_s, "in/s")
        extra = coulomb_describing_damping(p.coulomb_friction_lbf, velocity_amplitude_in_per_s)
    return replace(p, coulomb_friction_lbf=0.0,
                   rod_damping_lbf_s_per_in=p.rod_damping_lbf_s_per_in + extra)


def coulomb_describing_damping(force_lbf: float, velocity_amplitude_in_per_s: float) -> float:
    """Equivalent viscous damping of Coulomb friction F for a sinusoidal velocity of
    amplitude V: the fundamental of F sign(V sin wt) is 4F/pi, so b_eq = 4 F / (pi V).

    Parameters
    ----------
    force_lbf : float
        The Coulomb friction force F, lbf.
    velocity_amplitude_in_per_s : float
        The rod velocity amplitude V, in/s, > 0.
    """
    return 4.0 * force_lbf / (math.pi * velocity_amplitude_in_per_s)


def linearize_actuator(p: ActuatorParams = ActuatorParams(), surface_deg: float = 0.0,
                       friction: str = "none",
                       velocity_amplitude_in_per_s: float | None = None) -> LinearPlant:
    """Drake ``Linearize`` of the continuous actuator at the trim ``find_trim(p, surface_deg)``.

    The trim is computed with the friction as given (friction is zero at rest anyway); the
    Jacobian with the friction treatment ``friction`` (module docstring).

    Parameters
    ----------
    p : ActuatorParams
        The actuator.
    surface_deg : float
        The surface angle of the trim, deg.
    friction : str
        The friction treatment, one of ``FRICTION_TREATMENTS`` (``"none"``, ``"smoothed"``,
        ``"describing_function"``).
    velocity_amplitude_in_per_s : float | None
        The rod velocity amplitude V, in/s, > 0, for ``"describing_function"``; None otherwise (not
        used).
    """
    trim = find_trim(p, surface_deg)
    q = _treated_params(p, friction, velocity_amplitude_in_per_s)
    dynamics = make_dynamics(q)
    context = dynamics.CreateDefaultContext()
    ContinuousFirstStage().set_state(dynamics, context, trim.state, q)
    dynamics.get_input_port(0).FixValue(context, [trim.current_ma])
    lin = Linearize(dynamics, context, equilibrium_check_tolerance=1e-6)
    pick = np.zeros((3, lin.C().shape[0]))
    pick[0, _ROD_ROW] = pick[1, _SURFACE_ROW] = pick[2, _P1_ROW] = 1.0
    pick[2, _P2_ROW] = -1.0
    return LinearPlant(np.array(lin.A()), np.array(lin.B()), pick @ np.array(lin.C()),
                       pick @ np.array(lin.D()), trim, friction, q)


@dataclass(frozen=True)
class PlantSummary:
    """The linear plant at one trim point, in numbers (one row of ``trim_table``).

    Parameters
    ----------
    surface_deg : float
        The trim's surface angle, deg.
    rod_in : float
        The trim's rod position, in.
    trim_current_ma : float
        The servo current at the trim, mA.
    load_pressure_psi : float
        The load pressure P1 - P2 at the trim, psi.
    poles : np.ndarray
        The plant's poles (7,), complex, rad/s, sorted.
    dc_gain_rod_in_per_ma : float
        The DC gain from current to rod position, in/mA (:func:`dc_gain`).
    dc_gain_surface_deg_per_ma : float
        The DC gain from current to surface angle, deg/mA.
    velocity_gain_in_per_s_per_ma : float
        w |G_rod(jw)| at 1 Hz, (in/s)/mA: the integrator-like gain.
    hydraulic_natural_hz : float | None
        The load resonance's natural frequency, Hz; None if the hydraulic mode is overdamped
        (:func:`hydraulic_mode`).
    hydraulic_damping : float | None
        The load resonance's damping ratio; None if it is overdamped.
    hydraulic_closed_form_hz : float
        sqrt((K_oil + K_h / r^2) / M) / 2 pi, Hz (:func:`closed_form_hydraulic_hz`).
    """

    surface_deg: float
    rod_in: float
    trim_current_ma: float
    load_pressure_psi: float
    poles: np.ndarray                      # rad/s
    dc_gain_rod_in_per_ma: float
    dc_gain_surface_deg_per_ma: float
    velocity_gain_in_per_s_per_ma: float   # w |G_rod(jw)| at 1 Hz: the integrator-like gain
    hydraulic_natural_hz: float | None     # None: no oscillatory hydraulic mode (overdamped)
    hydraulic_damping: float | None
    hydraulic_closed_form_hz: float        # sqrt(K_oil / M) (+ hinge spring), Merritt

    def as_dict(self) -> dict:
        """The fields by name, the poles as [real, imaginary] pairs (rad/s) for JSON."""
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["poles"] = [[float(z.real), float(z.imag)] for z in self.poles]
        return d


def dc_gain(plant: LinearPlant) -> np.ndarray:
    """-C A^-1 B + D (finite: leakage against the hinge spring makes the rod's integrator a
    very slow pole, about -0.02 rad/s at mid-stroke); inf for a pure integrator.

    Parameters
    ----------
    plant : LinearPlant
        The linear plant.
    """
    try:
        return (-plant.C @ np.linalg.solve(plant.A, plant.B) + plant.D)[:, 0]
    except np.linalg.LinAlgError:
        return np.full(plant.C.shape[0], np.inf)


def hydraulic_mode(plant: LinearPlant):
    """(natural frequency Hz, damping ratio) of the load resonance: the complex pole pair
    nearest the closed form sqrt(K_oil / M); (None, None) if no pole is complex there.

    Parameters
    ----------
    plant : LinearPlant
        The linear plant.
    """
    guess = 2 * math.pi * closed_form_hydraulic_hz(plant.params, plant.trim.rod_in)
    pair = [z for z in np.linalg.eigvals(plant.A) if z.imag > 0 and 0.3 * guess < abs(z) < 3 * guess]
    if not pair:
        return None, None
    z = min(pair, key=lambda z: abs(abs(z) - guess))
    return abs(z) / (2 * math.pi), -z.real / abs(z)


def closed_form_hydraulic_hz(p: ActuatorParams, rod_in: float) -> float:
    """sqrt((K_oil + K_h / r^2) / M) / 2 pi: the oil spring beta A^2 (1/V1 + 1/V2) plus the
    hinge spring reflected to the rod, on the rod mass plus reflected surface inertia.

    Parameters
    ----------
    p : ActuatorParams
        The actuator.
    rod_in : float
        The rod position, in (it sets the chamber volumes and the moment arm).
    """
    base = hydraulic_natural_frequency_hz(p, rod_in)
    arm = moment_arm_in(rod_in, p.kinematics)
    a, v0, beta = p.piston_area_in2, p.chamber_volume_in3, p.bulk_modulus_psi
    k_oil = beta * a * a * (1.0 / (v0 + a * rod_in) + 1.0 / (v0 - a * rod_in))
    return base * math.sqrt(1.0 + p.hinge_stiffness_inlb_per_rad / arm ** 2 / k_oil)


def summarize(plant: LinearPlant) -> PlantSummary:
    """The :class:`PlantSummary` of a linear plant: trim, poles, DC and velocity gains, hydraulic
    mode and its closed form.

    Parameters
    ----------
    plant : LinearPlant
        The linear plant.
    """
    dc = dc_gain(plant)
    vel = float(2 * math.pi * abs(plant.frequency_response(1.0)[0, 0]))
    fn, zeta = hydraulic_mode(plant)
    t = plant.trim
    return PlantSummary(t.surface_deg, t.rod_in, t.current_ma, t.load_pressure_psi,
                        np.sort_complex(np.linalg.eigvals(plant.A)), float(dc[0]), float(dc[1]),
                        vel, fn, zeta, closed_form_hydraulic_hz(plant.params, t.rod_in))


def trim_table(p: ActuatorParams = ActuatorParams(), points_deg=TRIM_POINTS_DEG,
               friction: str = "none", **kw) -> list[PlantSummary]:
    """``summarize`` at each trim point.

    Parameters
    ----------
    p : ActuatorParams
        The actuator.
    points_deg : sequence of float
        The trim points' surface angles, deg.
    friction : str
        The friction treatment, one of ``FRICTION_TREATMENTS``.
    kw : dict
        Passed on to :func:`linearize_actuator` (``velocity_amplitude_in_per_s``).
    """
    return [summarize(linearize_actuator(p, d, friction, **kw)) for d in points_deg]


def friction_comparison(p: ActuatorParams = ActuatorParams(), surface_deg: float = 0.0,
                        velocity_amplitude_in_per_s: float = 0.37) -> dict[str, LinearPlant]:
    """The three friction treatments at one trim (default V: 0.5 deg of surface at 1 Hz).

    Parameters
    ----------
    p : ActuatorParams
        The actuator, its Coulomb friction F_c as the treatments take it.
    surface_deg : float
        The surface angle of the one trim the three share, deg.
    velocity_amplitude_in_per_s : float
        The rod velocity amplitude of the describing function, in/s, > 0.
    """
    return {f: linearize_actuator(p, surface_deg, f, velocity_amplitude_in_per_s
                                  if f == "describing_function" else None)
            for f in FRICTION_TREATMENTS}


def surface_deg_per_rod_in(p: ActuatorParams, surface_deg: float) -> float:
    """Slope of eq. 4.6 at the trim: 180 / (pi r) deg/in.

    Parameters
    ----------
    p : ActuatorParams
        The actuator (its kinematics).
    surface_deg : float
        The surface angle of the trim, deg.
    """
    rod = float(rod_in_from_surface_deg(float(surface_deg), p.kinematics))
    return 180.0 / (math.pi * moment_arm_in(rod, p.kinematics))
