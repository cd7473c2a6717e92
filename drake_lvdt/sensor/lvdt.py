"""Six-wire LVDT with position-dependent mutual inductances (Sections 2.1.2 and 3.1).

Circuit (Fig. 3.5), passive sign convention on every coil, currents ``i = [i_p, i_a, i_b]``:

    v = R i + d/dt (L(x) i)                                   # eqs. 3.23-3.24
    L(x) = [[Lp, Map, Mbp], [Map, La, 0], [Mbp, 0, Lb]]
    Map = ka(x) sqrt(Lp La),  Mbp = kb(x) sqrt(Lp Lb)         # eqs. 3.16, 3.20
    ka(x) = (Kmax - Kmin)/2 x + (Kmax + Kmin)/2               # eq. 3.19
    kb(x) = -(Kmax - Kmin)/2 x + (Kmax + Kmin)/2

so that ``L(x) di/dt = v - R i - (dL/dx xdot) i`` (the dM/dt terms of eq. 3.21). ``x`` is the
normalised core position, -1 (retracted) .. +1 (extended) over the LVDT's +-5 in.

The secondaries are loaded by whatever is connected to them: the system outputs the current
each secondary delivers to its load (out of its + terminal, ``-i_a``, ``-i_b``) and takes
the resulting terminal voltages as an input. Outputs depend on state only, so the LVDT can be
closed on a filter (which outputs a voltage with feedthrough from the current) without an
algebraic loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.symbolic import Variable
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, Multiplexer, SymbolicVectorSystem

from drake_lvdt.validation import ParameterError, check_positive, check_range


@dataclass(frozen=True)
class LvdtParams:
    """Table 2.2 and Fig. 3.2.

    Parameters
    ----------
    excitation_rms_v : float
        Amplitude of the primary's sinusoidal excitation, V rms.
    excitation_hz : float
        Frequency of the excitation (the carrier), Hz.
    primary_inductance_h : float
        Self-inductance L_p of the primary coil, H.
    primary_resistance_ohm : float
        Winding resistance of the primary coil, ohm.
    secondary_a_inductance_h : float
        Self-inductance L_a of secondary A, H.
    secondary_a_resistance_ohm : float
        Winding resistance of secondary A, ohm.
    secondary_b_inductance_h : float
        Self-inductance L_b of secondary B, H.
    secondary_b_resistance_ohm : float
        Winding resistance of secondary B, ohm.
    coupling_min : float
        Smallest coupling coefficient of a secondary with the primary over the stroke, K_min
        (ka at x = -1, kb at x = +1; eq. 3.19), 0..1.
    coupling_max : float
        Largest coupling coefficient over the stroke, K_max (ka at x = +1, kb at x = -1;
        eq. 3.19), coupling_min..1.
    stroke_in : float
        Half-stroke of the core (normalised position +-1), in.
    """

    excitation_rms_v: float = 7.0
    excitation_hz: float = 3000.0
    primary_inductance_h: float = 80e-3
    primary_resistance_ohm: float = 200.0
    secondary_a_inductance_h: float = 40e-3
    secondary_a_resistance_ohm: float = 150.0
    secondary_b_inductance_h: float = 40e-3
    secondary_b_resistance_ohm: float = 150.0
    coupling_min: float = 0.178
    coupling_max: float = 0.535
    stroke_in: float = 5.0  # +-5 in LVDT (Section 4.1)

    def __post_init__(self):
        for name, unit in (("excitation_rms_v", "Vrms"), ("excitation_hz", "Hz"),
                           ("primary_inductance_h", "H"), ("primary_resistance_ohm", "ohm"),
                           ("secondary_a_inductance_h", "H"), ("secondary_a_resistance_ohm", "ohm"),
                           ("secondary_b_inductance_h", "H"), ("secondary_b_resistance_ohm", "ohm"),
                           ("stroke_in", "in")):
            check_positive(name, getattr(self, name), unit)
        check_range("coupling_min", self.coupling_min, 0.0, 1.0)
        check_range("coupling_max", self.coupling_max, self.coupling_min, 1.0)
        # det L > 0 over the stroke: the inductance matrix must stay positive definite.
        for x in (-1.0, 1.0):
            ka, kb = coupling_coefficients(x, self)
            if 1.0 - ka**2 - kb**2 <= 0.0:
                raise ParameterError(
                    "coupling_max", self.coupling_max,
                    f"is invalid with coupling_min = {self.coupling_min}: the inductance matrix "
                    "turns singular (need ka^2 + kb^2 < 1 over the stroke)")

    @property
    def resistances_ohm(self) -> np.ndarray:
        return np.array([self.primary_resistance_ohm, self.secondary_a_resistance_ohm,
                         self.secondary_b_resistance_ohm])

    @property
    def omega_rad_s(self) -> float:
        return 2.0 * np.pi * self.excitation_hz

    @property
    def full_stroke_ratio(self) -> float:
        """(K_max - K_min) / (K_max + K_min): the ratio (Va - Vb) / (Va + Vb) of the coupling
        alone at full stroke (0.50070 for the defaults; eq. 4.9 takes 0.5)."""
        return (self.coupling_max - self.coupling_min) / (self.coupling_max + self.coupling_min)


def _coupling_line(p: LvdtParams) -> tuple[float, float]:
    """(mid-stroke coupling, its slope per unit normalised position) of eq. 3.19."""
    return 0.5 * (p.coupling_max + p.coupling_min), 0.5 * (p.coupling_max - p.coupling_min)


def coupling_coefficients(x, p: LvdtParams):
    """ka, kb at normalised core position x (eq. 3.19).

    Parameters
    ----------
    x : float or array or symbolic
        Normalised core position, -1..+1.
    p : LvdtParams
        The LVDT.
    """
    mid, half_span = _coupling_line(p)
    return mid + half_span * x, mid - half_span * x


def mutual_inductances(x, p: LvdtParams):
    """The coils' law: ((M_ap, M_bp) at normalised core position x, (dM_ap/dx, dM_bp/dx)) in
    henry, M = k(x) sqrt(L_p L_s) (eqs. 3.16, 3.19-3.20). Affine in x, so
    L(x) = L(0) + x dL/dx exactly. Generic arithmetic: ``x`` may be a float, an array or a
    symbolic expression.

    Parameters
    ----------
    x : float or array or symbolic
        Normalised core position, -1..+1.
    p : LvdtParams
        The LVDT.
    """
    ka, kb = coupling_coefficients(x, p)
    _, half_span = _coupling_line(p)
    lp, la, lb = p.primary_inductance_h, p.secondary_a_inductance_h, p.secondary_b_inductance_h
    root_a, root_b = np.sqrt(lp * la), np.sqrt(lp * lb)
    return (ka * root_a, kb * root_b), (half_span * root_a, -half_span * root_b)


def inductance_matrix(x: float, p: LvdtParams) -> np.ndarray:
    """L(x) in henry (eqs. 3.16, 3.20): the secondaries are not coupled.

    Parameters
    ----------
    x : float
        Normalised core position, -1..+1.
    p : LvdtParams
        The LVDT.
    """
    (ma, mb), _ = mutual_inductances(x, p)
    lp, la, lb = p.primary_inductance_h, p.secondary_a_inductance_h, p.secondary_b_inductance_h
    return np.array([[lp, ma, mb], [ma, la, 0.0], [mb, 0.0, lb]])


def inductance_slope(p: LvdtParams) -> np.ndarray:
    """dL/dx in henry per unit normalised position (eq. 3.21).

    Parameters
    ----------
    p : LvdtParams
        The LVDT.
    """
    _, (dma, dmb) = mutual_inductances(0.0, p)
    return np.array([[0.0, dma, dmb], [dma, 0.0, 0.0], [dmb, 0.0, 0.0]])


def coil_operators(xs: np.ndarray, xdot, p: LvdtParams, coils: tuple = (0, 1, 2)):
    """(L(x)^-1, R + xdot dL/dx) over the coils ``coils`` (those not open), one pair per
    position of ``xs`` (an array; ``xdot`` a scalar or one per position), so that the coils'
    currents obey di/dt = L(x)^-1 (v - (R + xdot dL/dx) i) (eqs. 3.21-3.24). L(x) is
    formed as L(0) + x dL/dx (:func:`mutual_inductances`: the law is affine in x).

    Parameters
    ----------
    xs : np.ndarray
        Normalised core positions, -1..+1, one pair of operators per entry.
    xdot : float or numpy.ndarray
        Core velocity, normalised position per second (1/s): a scalar or one per position.
    p : LvdtParams
        The LVDT.
    coils : tuple
        Indices of the coils kept (0 primary, 1 secondary A, 2 secondary B): those not open.
    """
    idx = np.array(coils)
    slope = inductance_slope(p)
    stack = inductance_matrix(0.0, p) + xs[:, None, None] * slope
    linv = np.linalg.inv(stack[:, idx][:, :, idx])
    resistance = np.diag(p.resistances_ohm)[np.ix_(idx, idx)] + np.multiply.outer(
        np.atleast_1d(xdot), slope[np.ix_(idx, idx)])
    return linv, resistance


def current_derivatives(i, v, x, xdot, p: LvdtParams):
    """di/dt from L(x) di/dt = v - R i - (dL/dx xdot) i (eqs. 3.23-3.24).

    Generic arithmetic: works for floats and for symbolic expressions. The 3x3 inverse is
    written out (L is symmetric with a zero between the secondaries).

    Parameters
    ----------
    i : sequence of float or symbolic
        Coil currents [i_p, i_a, i_b], A (passive sign convention).
    v : sequence of float or symbolic
        Coil terminal voltages [v_p, v_a, v_b], V.
    x : float or symbolic
        Normalised core position, -1..+1.
    xdot : float or symbolic
        Core velocity, normalised position per second (1/s).
    p : LvdtParams
        The LVDT.
    """
    (ma, mb), _ = mutual_inductances(x, p)
    lp, la, lb = p.primary_inductance_h, p.secondary_a_inductance_h, p.secondary_b_inductance_h
    dl = inductance_slope(p)
    r = p.resistances_ohm
    rhs = [v[k] - r[k] * i[k] - xdot * sum(dl[k][j] * i[j] for j in range(3)) for k in range(3)]
    det = lp * la * lb - ma * ma * lb - mb * mb * la
    inv = [[la * lb, -ma * lb, -mb * la],
           [-ma * lb, lp * lb - mb * mb, ma * mb],
           [-mb * la, ma * mb, lp * la - ma * ma]]
    return [sum(inv[k][j] * rhs[j] for j in range(3)) / det for k in range(3)]


def check_core_position(x: float) -> float:
    """Normalised core position must lie within the LVDT's stroke.

    Parameters
    ----------
    x : float
        Normalised core position to check, -1..+1 (+-1 is the stroke's end).
    """
    return check_range("core_position", x, -1.0, 1.0, "(normalised, +-1 = +-5 in)")


def make_lvdt(p: LvdtParams = LvdtParams()):
    """Drake system: inputs ``excitation_voltage`` [V], ``core_position`` [-1..1],
    ``core_velocity`` [1/s], ``secondary_voltages`` [V, 2] (terminal voltages A, B);
    outputs ``primary_current`` [A] and ``secondary_currents`` [A, 2] (delivered to the loads).

    The dynamics are a SymbolicVectorSystem, so Drake evaluates them in C++ (this block sits
    on the 1-microsecond path of the loop) and can take their derivatives (AutoDiff).

    Parameters
    ----------
    p : LvdtParams
        The LVDT.
    """
    i = [Variable("i_p"), Variable("i_a"), Variable("i_b")]
    u = [Variable("v_exc"), Variable("x"), Variable("xdot"), Variable("v_a"), Variable("v_b")]
    v = [u[0], u[3], u[4]]
    didt = current_derivatives(i, v, u[1], u[2], p)
    core = SymbolicVectorSystem(state=i, input=u, dynamics=didt, output=[i[0], -i[1], -i[2]])
    core.set_name("lvdt_coils")

    builder = DiagramBuilder()
    builder.AddSystem(core)
    mux = builder.AddNamedSystem("lvdt_inputs", Multiplexer([1, 1, 1, 2]))
    demux = builder.AddNamedSystem("lvdt_outputs", Demultiplexer([1, 2]))
    builder.Connect(mux.get_output_port(0), core.get_input_port(0))
    builder.Connect(core.get_output_port(0), demux.get_input_port(0))
    for k, name in enumerate(("excitation_voltage", "core_position", "core_velocity",
                              "secondary_voltages")):
        builder.ExportInput(mux.get_input_port(k), name)
    builder.ExportOutput(demux.get_output_port(0), "primary_current")
    builder.ExportOutput(demux.get_output_port(1), "secondary_currents")
    diagram = builder.Build()
    diagram.set_name("lvdt")
    return diagram
