"""Complete lightning transient filter (Section 2.2, Fig. 2.21): series R, varistor, RC, TVS.

The dissertation does not print Fig. 2.21; it says the varistor (a Vishay VDRS, "SPICE model and
technical details obtained from (VISHAY, 2017)") "provides a very low resistance path to the
ground when input voltage is above a determined level and the zener clamp on the output
restricts the voltage to about +-V_z", and that the filter keeps the output below 10 V under
DO-160 pin injection. Topology chosen here, per channel::

    pin (LVDT +) --R_s--+--R_lp--+-- output (range converter input)
                        |        |
                       MOV     C_lp || TVS (bidirectional)
                        |        |
                       GND      GND

* ``R_s`` (series resistor) limits the surge current into the varistor and isolates the pin;
* the varistor (MOV) clamps the first node to some tens of volts; its capacitance is part of
  the filter;
* ``R_lp``-``C_lp`` is the RC low-pass, and the TVS clamps the output to about +-8 V.

Component values and sources
----------------------------
* MOV: Vishay VDRS series (document 29081, "VDR Metal Oxide Varistors Standard"), lowest voltage
  class, 14 V_rms / 18 V_dc continuous (the quick-reference data: RMS 14 to 680 V, DC 18 to
  895 V, I_NRP (8/20 us) 100 to 6500 A; voltage at 1 mA toleranced +-10 %). The 14 V class
  (IEC 61051) has a varistor voltage of 22 V at 1 mA; its clamping voltage is taken as 43 V at
  the 2.5 A class current of a 7 mm disc. These two points give the power law
  ``I = 1 mA (V / 22 V)^alpha`` with alpha = ln(2500) / ln(43 / 22) = 11.7. The 7 mm disc is
  chosen for the WF4 level-3 surge (60 A short-circuit, the disc sees ~5 A). The VDRS table row
  (VDRS07C014) itself could not be consulted for this model: the 43 V / 2.5 A point and the
  capacitance (4.7 nF) are class-typical values and are flagged as such in ``VaristorParams``.
* TVS: SMAJ6.5CA (bidirectional, 400 W 10/1000 us): stand-off 6.5 V, breakdown 7.22-7.98 V at
  I_T = 10 mA, clamping 11.2 V at I_PP = 35.71 A, leakage <= 500 uA at 6.5 V (SMAJ series table,
  e.g. https://www.socaydiode.com/... SMAJ_v2207.1 and Taiwan Semiconductor's SMAJ6.5CA
  listing). The signal peak at the filter output is 5.9 V at full LVDT stroke (4.15 V_rms,
  Table 2.10), below the stand-off voltage. Behavioural law: a smooth knee (softplus of width
  ``knee_v`` = 0.1 V) into a dynamic resistance, fitted through (7.6 V, 10 mA) and
  (11.2 V, 35.71 A): a typical part, whose leakage at 6.5 V (0.2 uA) is far below the
  guaranteed maximum. Capacitance 3.3 nF (class-typical, flagged).
* R_s = 56 ohm, R_lp = 33 ohm (E24) and C_lp = 33 nF (E6): chosen so that the linear filter
  (MOV and TVS at their capacitances) reproduces the complete-filter column of Tables 2.9-2.10
  at 3 kHz (fully extended, 10 Mohm meter): -4.547 dB / -11.34 deg / 4.147 V / 1.380 V_rms
  against -4.549 dB / -11.37 deg / 4.146 V / 1.380 V_rms (see :func:`table_2_9_2_10`). With this
  topology the 3 kHz targets fix the totals (about 41 nF of shunt capacitance and 90 ohm of
  series resistance); the split between R_s and R_lp is set by the surge currents.

Small-signal behaviour: at the LVDT's signal levels the MOV conducts ~1e-11 A and the TVS
~1e-10 A, so the filter is linear (its capacitances only). That is how the frame front end
uses it; the nonlinear laws matter for the lightning injections (``drake_lvdt.sensor.lightning``).

Note for the loop: the complete filter's resonance lifts the 3 kHz output (5.4 V peak at the
rod's +-3.74 in), beyond the +-4.5 V input range of the Table 3.2 range converter (the ADC
would clip). :func:`matched_range_converter` re-designs the converter for +-6 V with the same
SLOA097 procedure (Section 3.2.2); the loop uses it whenever the complete filter is selected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pydrake.symbolic as sym

from drake_lvdt.sensor.filter_ladder import Ladder, TransientFilter, make_ladder_filter
from drake_lvdt.sensor.lvdt import LvdtParams, check_core_position, inductance_matrix
from drake_lvdt.sensor.phasor import METER_RESISTANCE_OHM, SteadyState
from drake_lvdt.sensor.range_converter import RangeConverterParams, transfer_coefficients
from drake_lvdt.validation import ParameterError, check_positive

#: The complete-filter column of Tables 2.9 and 2.10 (channel A fully extended, 3 kHz).
DISSERTATION_COMPLETE = dict(mag_db=-4.549, phase_deg=-11.37, va_rms_v=4.146, vb_rms_v=1.380)


@dataclass(frozen=True)
class VaristorParams:
    """Metal-oxide varistor: ``I = i_ref (V / v_ref)^alpha`` (odd), in parallel with a capacitance.

    Defaults: VDRS 14 V_rms class, 7 mm disc (see the module docstring; ``clamp_v`` at
    ``clamp_a`` and ``capacitance_f`` are class-typical, not read from the VDRS table).

    Parameters
    ----------
    v_ref_v : float
        Varistor voltage at ``i_ref_a``, V.
    i_ref_a : float
        Current at which the varistor voltage is given, A.
    clamp_v : float
        Clamping voltage at ``clamp_a``, V (above ``v_ref_v``).
    clamp_a : float
        Class current at which ``clamp_v`` is given (8/20 us), A (above ``i_ref_a``).
    capacitance_f : float
        Capacitance in parallel with the varistor, F.
    """

    v_ref_v: float = 22.0          # varistor voltage at 1 mA (14 V_rms class, +-10 %)
    i_ref_a: float = 1e-3
    clamp_v: float = 43.0          # maximum clamping voltage at the class current (typical)
    clamp_a: float = 2.5           # 8/20 us class current of a 7 mm disc
    capacitance_f: float = 4.7e-9  # class-typical at 1 kHz (assumption)

    def __post_init__(self):
        for name in ("v_ref_v", "i_ref_a", "clamp_v", "clamp_a", "capacitance_f"):
            check_positive(name, getattr(self, name))
        if not (self.clamp_v > self.v_ref_v and self.clamp_a > self.i_ref_a):
            raise ParameterError("clamp_v", self.clamp_v,
                                 f"is invalid: (clamp_v, clamp_a = {self.clamp_a} A) must lie "
                                 f"above (v_ref_v = {self.v_ref_v} V, i_ref_a = "
                                 f"{self.i_ref_a} A)", "V")

    @property
    def alpha(self) -> float:
        """Nonlinearity exponent through the two datasheet points."""
        return math.log(self.clamp_a / self.i_ref_a) / math.log(self.clamp_v / self.v_ref_v)

    def current(self, v):
        """Current [A] at voltage v (numpy or pydrake.symbolic).

        Parameters
        ----------
        v : float or array_like or symbolic
            Voltage across the varistor, V.
        """
        u = v / self.v_ref_v
        if isinstance(u, (sym.Expression, sym.Variable)):
            return self.i_ref_a * u * sym.pow(u * u, 0.5 * (self.alpha - 1.0))
        u = np.asarray(u, dtype=float)
        return self.i_ref_a * np.sign(u) * np.abs(u) ** self.alpha


@dataclass(frozen=True)
class TvsParams:
    """Bidirectional TVS: ``I = f(V) - f(-V)``, ``f(V) = (w / R_d) softplus((V - V_k) / w)``:
    exponential below the knee V_k, a dynamic resistance R_d above it. V_k and R_d are fitted
    through the datasheet's (V_BR, I_T) and (V_C, I_PP). Defaults: SMAJ6.5CA.

    Parameters
    ----------
    breakdown_v : float
        Breakdown voltage V_BR at ``test_current_a``, V (between ``standoff_v`` and ``clamp_v``).
    test_current_a : float
        Test current I_T of the breakdown voltage, A.
    clamp_v : float
        Clamping voltage V_C at ``peak_pulse_current_a``, V.
    peak_pulse_current_a : float
        Peak pulse current I_PP (10/1000 us), A.
    standoff_v : float
        Stand-off voltage V_RWM, V.
    max_leakage_a : float
        Guaranteed maximum leakage I_R at the stand-off voltage, A (a datasheet limit, not used by
        the law).
    knee_v : float
        Width w of the softplus knee, V.
    capacitance_f : float
        Capacitance in parallel with the TVS, F.
    """

    breakdown_v: float = 7.6        # middle of 7.22-7.98 V, at test_current_a
    test_current_a: float = 10e-3
    clamp_v: float = 11.2           # V_C at peak_pulse_current_a (10/1000 us)
    peak_pulse_current_a: float = 35.71
    standoff_v: float = 6.5         # V_RWM
    max_leakage_a: float = 500e-6   # I_R at V_RWM (guaranteed maximum)
    knee_v: float = 0.1             # softness of the knee (behavioural choice)
    capacitance_f: float = 3.3e-9   # class-typical (assumption)

    def __post_init__(self):
        for name in ("breakdown_v", "test_current_a", "clamp_v", "peak_pulse_current_a",
                     "standoff_v", "max_leakage_a", "knee_v", "capacitance_f"):
            check_positive(name, getattr(self, name))
        if not self.standoff_v < self.breakdown_v < self.clamp_v:
            raise ParameterError("breakdown_v", self.breakdown_v,
                                 f"is invalid: need standoff_v ({self.standoff_v} V) < "
                                 f"breakdown_v < clamp_v ({self.clamp_v} V)", "V")
        self.knee  # fit now, so that bad points fail at construction

    @cached_property
    def knee(self) -> tuple[float, float]:
        """(V_k [V], R_d [ohm]) through the two datasheet points (V > 0 branch)."""
        from scipy.optimize import brentq

        w = self.knee_v

        def r_d(vk):  # from the clamp point, where softplus ~ its argument
            return (self.clamp_v - vk) / self.peak_pulse_current_a

        def miss(vk):
            return math.log(w / r_d(vk) * _softplus((self.breakdown_v - vk) / w)) - math.log(
                self.test_current_a)

        lo, hi = self.breakdown_v - 5 * w, self.clamp_v - 1e-6
        vk = brentq(miss, lo, hi, xtol=1e-12)
        # refine R_d with the exact softplus at the clamp point
        rd = w * _softplus((self.clamp_v - vk) / w) / self.peak_pulse_current_a
        return vk, rd

    def current(self, v):
        """Current [A] at voltage v (numpy or pydrake.symbolic).

        Parameters
        ----------
        v : float or array_like or symbolic
            Voltage across the TVS, V.
        """
        vk, rd = self.knee
        w = self.knee_v
        if isinstance(v, (sym.Expression, sym.Variable)):
            def f(s):
                z = (s - vk) / w
                return w / rd * (sym.max(z, 0.0) + sym.log(1.0 + sym.exp(-sym.abs(z))))
            return f(v) - f(-v)
        v = np.asarray(v, dtype=float)
        return w / rd * (_softplus((v - vk) / w) - _softplus((-v - vk) / w))


def _softplus(z):
    return np.maximum(z, 0.0) + np.log1p(np.exp(-np.abs(z)))


@dataclass(frozen=True)
class CompleteFilterParams(TransientFilter, name="complete",
                           label="complete DO-160 filter (Fig. 2.21)", color="tab:red",
                           doc="series R, varistor, RC and TVS per channel"):
    """Fig. 2.21 per channel: R_s, MOV, R_lp, C_lp || TVS. See the module docstring.

    Parameters
    ----------
    series_resistance_ohm : float
        R_s, from the pin to the varistor node, ohm.
    varistor : VaristorParams
        The varistor (MOV) from the first node to ground.
    lowpass_resistance_ohm : float
        R_lp, from the varistor node to the output node, ohm.
    lowpass_capacitance_f : float
        C_lp, from the output node to ground, F.
    tvs : TvsParams
        The TVS across C_lp.
    """

    clamps = True

    series_resistance_ohm: float = 56.0
    varistor: VaristorParams = field(default_factory=VaristorParams)
    lowpass_resistance_ohm: float = 33.0
    lowpass_capacitance_f: float = 33e-9
    tvs: TvsParams = field(default_factory=TvsParams)

    def __post_init__(self):
        check_positive("series_resistance_ohm", self.series_resistance_ohm, "ohm")
        check_positive("lowpass_resistance_ohm", self.lowpass_resistance_ohm, "ohm")
        check_positive("lowpass_capacitance_f", self.lowpass_capacitance_f, "F")

    @property
    def node1_capacitance_f(self) -> float:
        """Capacitance of the varistor node."""
        return self.varistor.capacitance_f

    @property
    def output_capacitance_f(self) -> float:
        """Capacitance of the output node: C_lp plus the TVS."""
        return self.lowpass_capacitance_f + self.tvs.capacitance_f

    @property
    def network(self) -> Ladder:
        """The netlist: R_s into the varistor node (C = the varistor's), R_lp into the
        output node (C_lp and the TVS's)."""
        return Ladder((self.series_resistance_ohm, self.lowpass_resistance_ohm),
                      (self.node1_capacitance_f, self.output_capacitance_f),
                      (self.varistor, self.tvs))

    @property
    def total_resistance_ohm(self) -> float:
        return self.series_resistance_ohm + self.lowpass_resistance_ohm

    def make_system(self):
        return make_complete_filter(self)

    def steady_state(self, x, load, lvdt, converter):
        return solve_complete_steady_state(x, load, lvdt, self, converter)

    def default_converter(self):
        return matched_range_converter()


def make_complete_filter(p: CompleteFilterParams = CompleteFilterParams()):
    """Two-channel complete filter (``filter_ladder.make_ladder_filter`` of ``p.network``,
    varistor and TVS included) with the ports of ``make_transient_filter``: inputs
    ``secondary_currents`` [A, 2] and ``load_currents`` [A, 2]; outputs ``output_voltages``
    [V, 2] (output-node voltages, state only) and ``input_voltages`` [V, 2] (pin voltages seen
    by the LVDT: v1 + R_s i_in). States: [v1_a, v1_b, v2_a, v2_b].

    Parameters
    ----------
    p : CompleteFilterParams
        The filter.
    """
    return make_ladder_filter(p.network, "complete_transient_filter")


def solve_complete_steady_state(x: float, load: str = "meter", lvdt: LvdtParams = LvdtParams(),
                                flt: CompleteFilterParams = CompleteFilterParams(),
                                converter: RangeConverterParams = RangeConverterParams(),
                                meter_ohm: float = METER_RESISTANCE_OHM,
                                frequency_hz: float | None = None) -> SteadyState:
    """Phasor steady state of LVDT + complete (linearised) filter at core position x, by nodal
    analysis: an independent check of the time-domain models. ``load``: "meter" (10 Mohm at
    the output, Tables 2.9/2.10) or "converter" (the range converter's input, with its DC).

    Parameters
    ----------
    x : float
        Normalised core position, -1..+1.
    load : str
        "meter" (``meter_ohm`` at the output) or "converter" (the range converter's input, with its
        DC).
    lvdt : LvdtParams
        The LVDT.
    flt : CompleteFilterParams
        The complete filter (its clamps at their capacitances only).
    converter : RangeConverterParams
        The range converter (used for the "converter" load).
    meter_ohm : float
        Input resistance of the meter at the output, ohm.
    frequency_hz : float | None
        Frequency of the excitation, Hz; None: the LVDT's ``excitation_hz``.
    """
    check_core_position(x)
    w = 2 * np.pi * (lvdt.excitation_hz if frequency_hz is None else frequency_hz)
    if load == "meter":
        g, i0 = 1.0 / meter_ohm, 0.0
    elif load == "converter":
        _, _, g, i0 = transfer_coefficients(converter)
    else:
        raise ParameterError("load", load, "is unknown: choose 'meter' or 'converter'")
    z = np.diag(lvdt.resistances_ohm) + 1j * w * inductance_matrix(x, lvdt)
    gs, gl = 1 / flt.series_resistance_ohm, 1 / flt.lowpass_resistance_ohm
    y1, y2 = 1j * w * flt.node1_capacitance_f, 1j * w * flt.output_capacitance_f
    # unknowns [i_p, i_a, i_b, u_a, u_b, v1_a, v1_b, v2_a, v2_b]
    a = np.zeros((9, 9), dtype=complex)
    rhs = np.zeros(9, dtype=complex)
    a[:3, :3] = z
    rhs[0] = np.sqrt(2.0) * lvdt.excitation_rms_v
    for k in (0, 1):
        iu, i1, i2 = 3 + k, 5 + k, 7 + k
        a[1 + k, iu] = -1.0                                    # coil: Z i = v_terminal = u
        a[iu, 1 + k], a[iu, iu], a[iu, i1] = -1.0, -gs, gs     # pin: -i - gs (u - v1) = 0
        a[i1, iu], a[i1, i1], a[i1, i2] = gs, -gs - y1 - gl, gl
        a[i2, i1], a[i2, i2] = gl, -gl - y2 - g
    s = np.linalg.solve(a, rhs)
    i, u, vout = s[:3], s[3:5], s[7:9]
    # DC: coils are resistors to ground; the converter's i0 flows back through R_lp, R_s, R_coil
    r_dc = lvdt.resistances_ohm[1:] + flt.total_resistance_ohm
    v_dc = -i0 / (g + 1.0 / r_dc)
    if load == "converter":
        m, b, _, _ = transfer_coefficients(converter)
        return SteadyState(i[0], u, vout, v_dc, m * vout, m * v_dc + b)
    return SteadyState(i[0], u, vout, v_dc)


def table_2_9_2_10(flt: CompleteFilterParams = CompleteFilterParams(),
                   lvdt: LvdtParams = LvdtParams()) -> dict:
    """The complete-filter column of Tables 2.9/2.10 from the model, with the dissertation's
    values and the differences.

    Parameters
    ----------
    flt : CompleteFilterParams
        The complete filter.
    lvdt : LvdtParams
        The LVDT.
    """
    ss = solve_complete_steady_state(1.0, "meter", lvdt, flt)
    vexc = np.sqrt(2.0) * lvdt.excitation_rms_v
    model = dict(mag_db=float(20 * np.log10(abs(ss.filter_output_v[0]) / vexc)),
                 phase_deg=float(ss.phase_deg(ss.filter_output_v[0])),
                 va_rms_v=float(ss.rms(ss.filter_output_v[0])),
                 vb_rms_v=float(ss.rms(ss.filter_output_v[1])))
    diff = {k: model[k] - DISSERTATION_COMPLETE[k] for k in model}
    return dict(model=model, dissertation=dict(DISSERTATION_COMPLETE), difference=diff)


E96 = np.array([1.00, 1.02, 1.05, 1.07, 1.10, 1.13, 1.15, 1.18, 1.21, 1.24, 1.27, 1.30, 1.33,
                1.37, 1.40, 1.43, 1.47, 1.50, 1.54, 1.58, 1.62, 1.65, 1.69, 1.74, 1.78, 1.82,
                1.87, 1.91, 1.96, 2.00, 2.05, 2.10, 2.15, 2.21, 2.26, 2.32, 2.37, 2.43, 2.49,
                2.55, 2.61, 2.67, 2.74, 2.80, 2.87, 2.94, 3.01, 3.09, 3.16, 3.24, 3.32, 3.40,
                3.48, 3.57, 3.65, 3.74, 3.83, 3.92, 4.02, 4.12, 4.22, 4.32, 4.42, 4.53, 4.64,
                4.75, 4.87, 4.99, 5.11, 5.23, 5.36, 5.49, 5.62, 5.76, 5.90, 6.04, 6.19, 6.34,
                6.49, 6.65, 6.81, 6.98, 7.15, 7.32, 7.50, 7.68, 7.87, 8.06, 8.25, 8.45, 8.66,
                8.87, 9.09, 9.31, 9.53, 9.76])


def nearest_e96(value: float) -> float:
    """Closest E96 (1 %) resistor value.

    Parameters
    ----------
    value : float
        Resistance to round, ohm (positive).
    """
    decade = 10.0 ** math.floor(math.log10(value))
    cands = np.concatenate([E96 * decade, [10 * decade]])
    return float(cands[np.argmin(np.abs(np.log(cands / value)))])


def matched_range_converter(input_peak_v: float = 6.0, base: RangeConverterParams =
                            RangeConverterParams()) -> RangeConverterParams:
    """The Section 3.2.2 (TI SLOA097) gain/offset stage re-designed for +-``input_peak_v``
    -> 0.1..9.9 V, keeping R1 and R_f of Table 3.2 and rounding R2 and R_g to E96.

    Ideal op-amp: V_out = (1 + Rf/Rg) (R2 V_in + R1 V_ref) / (R1 + R2), so
    R1/R2 = b / (m V_ref) and 1 + Rf/Rg = m (R1 + R2) / R2.

    Parameters
    ----------
    input_peak_v : float
        Peak input the stage maps onto 0.1..9.9 V, V.
    base : RangeConverterParams
        The range converter whose R1, R_f, reference and op-amp are kept.
    """
    check_positive("input_peak_v", input_peak_v, "V")
    m = (9.9 - 0.1) / (2 * input_peak_v)
    b = 0.1 + m * input_peak_v
    r2 = nearest_e96(base.r1_ohm * m * base.reference_v / b)
    gain = m * (base.r1_ohm + r2) / r2
    if gain <= 1.0:
        raise ParameterError("input_peak_v", input_peak_v, "is invalid: it needs an "
                             "attenuating stage (1 + Rf/Rg <= 1), not this topology", "V")
    rg = nearest_e96(base.rf_ohm / (gain - 1.0))
    from dataclasses import replace
    return replace(base, r2_ohm=r2, rg_ohm=rg)
