"""Actuator-to-surface kinematics: the RLC triangle (Section 4.1.1, eqs. 4.3-4.6, Table 4.2).

The actuator (pin-to-pin length L = L0 + x_p) is one side of a triangle whose other sides are
the horn radius R and the anchor distance C. The law of cosines (eq. 4.3) gives the angle beta
between R and C; the surface deflection is theta = beta - beta0 (eqs. 4.4-4.6).

The functions accept floats, numpy arrays, and the scalar types of pydrake.math (AutoDiffXd,
symbolic.Expression), so the same code serves the tests, the plots and the actuator's
SymbolicVectorSystem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pydrake.math as dm

from drake_lvdt.validation import ParameterError, check_positive


@dataclass(frozen=True)
class KinematicsParams:
    """Installation geometry, Table 4.2 (from Ballesteros 2015).

    Parameters
    ----------
    horn_radius_in : float
        Horn radius R, > 0.
    neutral_length_in : float
        Pin-to-pin length L0 at rod displacement 0, > 0.
    anchor_distance_in : float
        Anchor distance C, > 0.
    stroke_in : float
        Mechanical rod travel each way, > 0; |R - C| < L0 +- stroke < R + C (the triangle closes).
    """

    horn_radius_in: float = 6.81          # R
    neutral_length_in: float = 19.88      # L0, pin-to-pin at x_p = 0
    anchor_distance_in: float = 20.85     # C
    stroke_in: float = 3.74               # mechanical rod travel, +-

    def __post_init__(self):
        check_positive("horn_radius_in", self.horn_radius_in, "in")
        check_positive("neutral_length_in", self.neutral_length_in, "in")
        check_positive("anchor_distance_in", self.anchor_distance_in, "in")
        check_positive("stroke_in", self.stroke_in, "in")
        r, l0, c = self.horn_radius_in, self.neutral_length_in, self.anchor_distance_in
        # The triangle must close over the whole travel (acos argument inside [-1, 1]).
        for length in (l0 - self.stroke_in, l0 + self.stroke_in):
            if not abs(r - c) < length < r + c:
                raise ParameterError(
                    "stroke_in", self.stroke_in,
                    f"is invalid: the pin-to-pin length {length:.3f} in must stay inside "
                    f"({abs(r - c):.3f}, {r + c:.3f}) in for the RLC triangle to close", "in")


def _elementwise(f_drake, f_numpy):
    """Apply numpy's version to float arrays, pydrake.math's to scalars and object arrays."""
    def apply(x):
        if isinstance(x, np.ndarray):
            if x.dtype == object:
                return np.vectorize(f_drake, otypes=[object])(x)
            return f_numpy(x)
        return f_drake(x)
    return apply


_acos = _elementwise(dm.acos, np.arccos)
_cos = _elementwise(dm.cos, np.cos)
_sin = _elementwise(dm.sin, np.sin)
_sqrt = _elementwise(dm.sqrt, np.sqrt)


def beta0_deg(p: KinematicsParams = KinematicsParams()) -> float:
    """Neutral horn angle, eq. 4.4 (72.40 deg for Table 4.2).

    Parameters
    ----------
    p : KinematicsParams
        The installation geometry.
    """
    r, l0, c = p.horn_radius_in, p.neutral_length_in, p.anchor_distance_in
    return math.degrees(math.acos((r * r + c * c - l0 * l0) / (2.0 * r * c)))


def surface_deg_from_rod_in(x_in, p: KinematicsParams = KinematicsParams()):
    """Surface deflection [deg] for rod displacement ``x_in`` [in], eq. 4.6.

    Parameters
    ----------
    x_in : float, numpy.ndarray, AutoDiffXd or Expression
        Rod displacement from neutral, in.
    p : KinematicsParams
        The installation geometry.
    """
    r, l0, c = p.horn_radius_in, p.neutral_length_in, p.anchor_distance_in
    length = l0 + x_in
    beta = _acos((r * r + c * c - length * length) / (2.0 * r * c))   # eq. 4.5
    return beta * (180.0 / math.pi) - beta0_deg(p)


def surface_angle_rad(rod, k: KinematicsParams = KinematicsParams()):
    """Surface angle theta(x) = beta(x) - beta0 [rad] (eqs. 4.5-4.6), written as
    acos(c0 + d) - acos(c0) with c0 = cos(beta0) and d = (g(x) - g(0)) / 2RC = -x (2 L0 + x) / 2RC,
    so that it is exactly 0.0 at x = 0 in floating point: the rest state is then an exact
    equilibrium and the integrator takes its longest steps until the command moves (with
    acos(g / 2RC) - radians(beta0) it is 5.9e-13 in/s^2 off, enough to excite the friction's
    stiff mode; the symbolic actuator uses it). Generic arithmetic.

    Parameters
    ----------
    rod : float, AutoDiffXd or Expression
        Rod displacement from neutral, in.
    k : KinematicsParams
        The installation geometry.
    """
    rc2 = 2.0 * k.horn_radius_in * k.anchor_distance_in
    c0 = (k.horn_radius_in ** 2 + k.anchor_distance_in ** 2 - k.neutral_length_in ** 2) / rc2
    return dm.acos(c0 - rod * (2.0 * k.neutral_length_in + rod) / rc2) - math.acos(c0)


def rod_in_from_surface_deg(theta_deg, p: KinematicsParams = KinematicsParams()):
    """Rod displacement [in] giving surface deflection ``theta_deg``: eq. 4.5 solved for x_p.

    Parameters
    ----------
    theta_deg : float, numpy.ndarray, AutoDiffXd or Expression
        Surface deflection, deg.
    p : KinematicsParams
        The installation geometry.
    """
    r, l0, c = p.horn_radius_in, p.neutral_length_in, p.anchor_distance_in
    beta = (beta0_deg(p) + theta_deg) * (math.pi / 180.0)
    if isinstance(beta, float):     # the 500 Hz command path: plain math
        return math.sqrt(r * r + c * c - 2.0 * r * c * math.cos(beta)) - l0
    return _sqrt(r * r + c * c - 2.0 * r * c * _cos(beta)) - l0


def moment_arm_in(x_in, p: KinematicsParams = KinematicsParams()):
    """Effective moment arm dx_p/dtheta [in/rad] at rod displacement ``x_in``.

    Differentiating eq. 4.3, 2 L dL = 2 R C sin(beta) dbeta, so dx/dtheta = R C sin(beta) / L.
    It is also the lever that turns rod force into hinge moment (virtual work).

    Parameters
    ----------
    x_in : float, numpy.ndarray, AutoDiffXd or Expression
        Rod displacement from neutral, in.
    p : KinematicsParams
        The installation geometry.
    """
    length, cos_beta = _length_and_cos_beta(x_in, p)
    return p.horn_radius_in * p.anchor_distance_in * _sqrt(1.0 - cos_beta * cos_beta) / length


def triangle_terms(x_in, p: KinematicsParams = KinematicsParams()):
    """(L, g, q) at rod displacement ``x_in``: pin-to-pin length L = L0 + x, g = R^2 + C^2 - L^2
    = 2 R C cos(beta) (eq. 4.3) and q = (2 R C)^2 - g^2 = (2 R C sin(beta))^2, so that the
    moment arm is sqrt(q) / (2 L). Polynomials only: the symbolic actuator builds its reflected
    load from these few small pieces (Drake evaluates a repeated subexpression every time).

    Parameters
    ----------
    x_in : float, numpy.ndarray, AutoDiffXd or Expression
        Rod displacement from neutral, in.
    p : KinematicsParams
        The installation geometry.
    """
    r, l0, c = p.horn_radius_in, p.neutral_length_in, p.anchor_distance_in
    length = l0 + x_in
    g = r * r + c * c - length * length
    return length, g, 4.0 * r * r * c * c - g * g


def _length_and_cos_beta(x_in, p: KinematicsParams):
    """Pin-to-pin length and cos(beta) from eq. 4.3. sin(beta) = sqrt(1 - cos^2) (beta is in
    (0, pi)): written without acos so the symbolic actuator stays a small expression."""
    r, l0, c = p.horn_radius_in, p.neutral_length_in, p.anchor_distance_in
    length = l0 + x_in
    return length, (r * r + c * c - length * length) / (2.0 * r * c)
