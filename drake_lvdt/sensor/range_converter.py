"""Gain/offset range converter: one op-amp per channel (Section 3.2.2, Fig. 3.12, Tables 3.1-3.5).

Topology (TI SLOA097, positive gain / positive offset): V_in -> R1 -> (+); V_ref -> R2 -> (+);
R_f from the output to (-); R_g from (-) to ground. The op-amp of Table 3.3 is modelled
statically: finite open-loop gain A, differential input resistance R_in, output resistance
R_out driving the ADC input stage (1 Mohm, Section 3.3.1), and output rails.

Why static: with A = 1e4 and the 100 kHz open-loop bandwidth of Table 3.3 the closed loop sits
near 5e8 Hz; as a state it would be absurdly stiff, and at 3 kHz its phase lag is 1e-5 deg.
The slew limit (10 V/us) is checked rather than integrated: the 3 kHz carrier at full
amplitude needs 2 pi f_c x 4.4 V = 0.08 V/us, 1/120 of it (``required_slew_v_per_us``).

Solving the linear network gives ``V_out = m V_in + b`` and the input current the converter
draws from the filter, ``i_in = g V_in + i0`` (R1 + R2 ~ 749 kohm to V_ref). With an ideal
op-amp the Table 3.2 resistors give m = 1.0855, b = 4.943 V (``ideal_opamp_line``); the dissertation
reports 1.0917 and 4.9125 V from its Simscape op-amp (eq. 4.7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import AffineSystem, Demultiplexer, Saturation

from drake_lvdt.validation import ParameterError, check_positive, check_range


@dataclass(frozen=True)
class OpAmpParams:
    """Table 3.3; ``offset_voltage_v`` (in series with the + input) and ``bias_current_a``
    (into each input) are zero there (an ideal DC op-amp) and are the tolerance study's
    (``tolerance/tolerances.csv``).

    Parameters
    ----------
    open_loop_gain : float
        Open-loop DC gain A, V/V.
    input_resistance_ohm : float
        Differential input resistance R_in, ohm.
    output_resistance_ohm : float
        Output resistance R_out, ohm.
    output_min_v : float
        Lowest output (negative rail), V.
    output_max_v : float
        Highest output (positive rail), V.
    slew_rate_v_per_us : float
        Slew-rate limit, V/us (checked, not integrated).
    offset_voltage_v : float
        Input offset voltage in series with the + input, V, -0.1..0.1.
    bias_current_a : float
        Bias current into each input, A, -1e-6..1e-6.
    """

    open_loop_gain: float = 1e4
    input_resistance_ohm: float = 1e6
    output_resistance_ohm: float = 100.0
    output_min_v: float = -12.0
    output_max_v: float = 12.0
    slew_rate_v_per_us: float = 10.0
    offset_voltage_v: float = 0.0
    bias_current_a: float = 0.0

    def __post_init__(self):
        for name in ("open_loop_gain", "input_resistance_ohm", "output_resistance_ohm",
                     "slew_rate_v_per_us"):
            check_positive(name, getattr(self, name))
        check_range("offset_voltage_v", self.offset_voltage_v, -0.1, 0.1, "V")
        check_range("bias_current_a", self.bias_current_a, -1e-6, 1e-6, "A")
        if not self.output_min_v < self.output_max_v:
            raise ParameterError("output_min_v", self.output_min_v,
                                 f"is invalid: must be below output_max_v = "
                                 f"{self.output_max_v} V", "V")


@dataclass(frozen=True)
class RangeConverterParams:
    """Tables 3.1-3.2 (commercial resistor values) and the ADC input stage load.

    Parameters
    ----------
    r1_ohm : float
        R1, from the input (the filter node) to the + input, ohm.
    r2_ohm : float
        R2, from the reference to the + input, ohm.
    rf_ohm : float
        R_f, feedback resistor from the output to the - input, ohm.
    rg_ohm : float
        R_g, from the - input to ground, ohm.
    reference_v : float
        Reference voltage V_ref, V.
    load_resistance_ohm : float
        Resistance of the ADC input stage the output drives, ohm.
    opamp : OpAmpParams
        The op-amp.
    """

    r1_ohm: float = 357e3
    r2_ohm: float = 392e3
    rf_ohm: float = 7.68e3
    rg_ohm: float = 7.15e3
    reference_v: float = 5.0
    load_resistance_ohm: float = 1e6  # ADC input stage (Section 3.3.1)
    opamp: OpAmpParams = OpAmpParams()

    def __post_init__(self):
        for name in ("r1_ohm", "r2_ohm", "rf_ohm", "rg_ohm", "load_resistance_ohm"):
            check_positive(name, getattr(self, name), "ohm")


def design_resistors(vin_zs=-4.5, vin_fs=4.5, vout_zs=0.1, vout_fs=9.9, vref=5.0,
                     r1_ohm=357e3, rf_ohm=7.68e3):
    """SLOA097 design steps of Section 3.2.2: m, b, R2, Rg before rounding (eqs. 3.25-3.28).

    Returns (m, b, r2_ohm, rg_ohm). Note eq. 3.26 as printed uses V_out_ZS = 0 (b = 4.901);
    with 0.1 V it is 5.0; we follow the printed numbers (m = 1.089, b = 4.901) to reproduce
    R2 = 396.6 kohm and Rg = 7.11 kohm.

    Parameters
    ----------
    vin_zs : float
        Input at zero scale, V.
    vin_fs : float
        Input at full scale, V.
    vout_zs : float
        Output wanted at zero scale, V (eq. 3.26 as printed uses 0).
    vout_fs : float
        Output wanted at full scale, V.
    vref : float
        Reference voltage, V.
    r1_ohm : float
        R1 chosen, ohm.
    rf_ohm : float
        R_f chosen, ohm.
    """
    m = (vout_fs - vout_zs) / (vin_fs - vin_zs)
    b = 0.0 - m * vin_zs  # as printed in eq. 3.26
    r2 = vref * r1_ohm * m / b
    rg_for_commercial_r2 = 392e3 * rf_ohm / (m * (r1_ohm + 392e3) - 392e3)
    return m, b, r2, rg_for_commercial_r2


def transfer_coefficients(p: RangeConverterParams = RangeConverterParams()):
    """Affine DC/AC transfer of the loaded op-amp stage, before the rails.

    Returns (m, b, g, i0): V_out = m V_in + b and i_in = g V_in + i0 (current drawn from the
    filter node). Nodal analysis of (+), (-) and the output node; the op-amp's output source
    is A (v+ - v- + V_os), its bias current I_b leaves both input nodes.

    Parameters
    ----------
    p : RangeConverterParams
        The range converter.
    """
    def solve(vin: float):
        a = p.opamp
        g1, g2, gf, gg = 1 / p.r1_ohm, 1 / p.r2_ohm, 1 / p.rf_ohm, 1 / p.rg_ohm
        gin, gout, gl = 1 / a.input_resistance_ohm, 1 / a.output_resistance_ohm, \
            1 / p.load_resistance_ohm
        # unknowns [v_plus, v_minus, v_out]
        m = np.array([
            [g1 + g2 + gin, -gin, 0.0],
            [-gin, gin + gf + gg, -gf],
            [-a.open_loop_gain * gout, a.open_loop_gain * gout - gf, gout + gf + gl],
        ])
        vos, ib = a.offset_voltage_v, a.bias_current_a
        rhs = np.array([g1 * vin + g2 * p.reference_v - ib, -ib,
                        a.open_loop_gain * gout * vos])
        vp, _, vo = np.linalg.solve(m, rhs)
        return vo, (vin - vp) * g1

    vo0, i0 = solve(0.0)
    vo1, i1 = solve(1.0)
    return vo1 - vo0, vo0, i1 - i0, i0


def digital_offset_code(converter: RangeConverterParams, adc) -> float:
    """V_off_d of eq. 4.8: the code ``adc`` (an ``adc.converter.AdcParams``) outputs for the
    range converter's zero input.

    Derived from the modelled range converter (its b of V_out = m V_in + b), not typed in:
    2023.7 codes with the Table 3.2 resistors and Table 3.3 op-amp; the dissertation's 2012
    comes from its fitted eq. 4.7 (b = 4.9125 V). ADC gain/offset errors are deliberately not
    calibrated out (Section 4.4 studies them).

    Parameters
    ----------
    converter : RangeConverterParams
        The range converter.
    adc : AdcParams
        The ADC (``adc.converter.AdcParams``): its input range and LSB.
    """
    _, b, _, _ = transfer_coefficients(converter)
    return (b - adc.input_min_v) / adc.lsb_v


def ideal_opamp_line(p: RangeConverterParams):
    """Vout = m Vin + b of Fig. 3.12 with an ideal op-amp (SLOA097).

    Parameters
    ----------
    p : RangeConverterParams
        The range converter (its op-amp taken ideal).
    """
    gain = 1.0 + p.rf_ohm / p.rg_ohm
    m = gain * p.r2_ohm / (p.r1_ohm + p.r2_ohm)
    b = gain * p.reference_v * p.r1_ohm / (p.r1_ohm + p.r2_ohm)
    return m, b


def resistors_for(vout_lo, vout_hi, p: RangeConverterParams, ideal: bool,
                  vin_range_v=(-4.5, 4.5)):
    """(R2, Rg) that put Vout(vin_lo) = vout_lo and Vout(vin_hi) = vout_hi, R1 and Rf kept
    (the redesign that explains Table 3.4), with the ideal op-amp line or the modelled one.

    Parameters
    ----------
    vout_lo : float
        Output wanted at the lowest input, V.
    vout_hi : float
        Output wanted at the highest input, V.
    p : RangeConverterParams
        The range converter whose R1 and R_f are kept (and R2, R_g the initial guess).
    ideal : bool
        True: with the ideal op-amp line; False: with the modelled op-amp.
    vin_range_v : tuple of float
        (lowest, highest) input, V.
    """
    from dataclasses import replace

    from scipy.optimize import fsolve

    def line(r2, rg):
        q = replace(p, r2_ohm=float(r2), rg_ohm=float(rg))
        return ideal_opamp_line(q) if ideal else transfer_coefficients(q)[:2]

    def residual(z):
        m, b = line(z[0] * 1e3, z[1] * 1e3)
        return [m * vin_range_v[0] + b - vout_lo, m * vin_range_v[1] + b - vout_hi]

    r2, rg = fsolve(residual, [p.r2_ohm / 1e3, p.rg_ohm / 1e3], xtol=1e-12)
    return 1e3 * r2, 1e3 * rg




def output_voltage(vin, p: RangeConverterParams = RangeConverterParams()):
    """Static output including the rails (works on arrays).

    Parameters
    ----------
    vin : float or array_like
        Input voltage(s), V.
    p : RangeConverterParams
        The range converter.
    """
    m, b, _, _ = transfer_coefficients(p)
    return np.clip(m * np.asarray(vin) + b, p.opamp.output_min_v, p.opamp.output_max_v)


def required_slew_v_per_us(peak_input_v: float, frequency_hz: float,
                           p: RangeConverterParams = RangeConverterParams()) -> float:
    """Largest output slew a sine of this peak and frequency asks of the op-amp.

    Parameters
    ----------
    peak_input_v : float
        Peak of the sine at the input, V.
    frequency_hz : float
        Frequency of the sine, Hz.
    p : RangeConverterParams
        The range converter.
    """
    m, _, _, _ = transfer_coefficients(p)
    return 2 * np.pi * frequency_hz * m * peak_input_v * 1e-6


def channel_converters(p) -> tuple:
    """(channel A's, channel B's) converter: ``p`` is one ``RangeConverterParams`` for both
    channels or a pair of them.

    Parameters
    ----------
    p : RangeConverterParams or tuple
        One range converter for both channels, or a pair (A, B).
    """
    return tuple(p) if isinstance(p, tuple) else (p, p)


def converter_lines(p):
    """((m, b), load) of the two channels' converters, ``p`` as ``channel_converters``: m and
    b the channels' V_out = m V_in + b (arrays [A, B]), load their (g, i0), the current each
    draws from its filter node (``transfer_coefficients``).

    Parameters
    ----------
    p : RangeConverterParams or tuple
        One range converter for both channels, or a pair (A, B).
    """
    m, b, g, i0 = np.array([transfer_coefficients(c) for c in channel_converters(p)]).T
    return (m, b), ((g[0], i0[0]), (g[1], i0[1]))


def channel_rails(p):
    """(lowest, highest) output [V] of the two channels' op-amps (arrays [A, B]).

    Parameters
    ----------
    p : RangeConverterParams or tuple
        One range converter for both channels, or a pair (A, B).
    """
    pair = channel_converters(p)
    return (np.array([c.opamp.output_min_v for c in pair]),
            np.array([c.opamp.output_max_v for c in pair]))


def channel_loads(load) -> tuple:
    """((g, i0) of channel A, (g, i0) of channel B), the currents the converters draw from
    the filter nodes (``transfer_coefficients``): ``load`` is one (g, i0) for both channels
    or a pair of them.

    Parameters
    ----------
    load : tuple
        One (g, i0) for both channels (g in S, i0 in A), or a pair of them (A, B).
    """
    return tuple(tuple(c) for c in load) if np.ndim(load) == 2 else (tuple(load),) * 2


def make_range_converter(p: RangeConverterParams = RangeConverterParams()):
    """One op-amp stage per channel, ``p`` for both or a pair (A, B). Input ``input_voltages``
    [V, 2] (filter output); outputs ``output_voltages`` [V, 2] (to the ADCs, within the rails)
    and ``input_currents`` [A, 2] (back into the filter node). Stateless, and built from
    Drake's C++ primitives because the ADCs sample it every microsecond.

    Parameters
    ----------
    p : RangeConverterParams or tuple
        One range converter for both channels, or a pair (A, B).
    """
    (m, b), loads = converter_lines(p)
    g, i0 = np.array(loads).T
    builder = DiagramBuilder()
    d = np.vstack([np.diag(m), np.diag(g)])
    network = builder.AddNamedSystem("opamp_networks", AffineSystem(
        np.zeros((0, 0)), np.zeros((0, 2)), np.zeros(0), np.zeros((4, 0)), d,
        np.concatenate([b, i0])))
    demux = builder.AddNamedSystem("range_converter_outputs", Demultiplexer([2, 2]))
    rails = builder.AddNamedSystem("output_rails", Saturation(*channel_rails(p)))
    builder.Connect(network.get_output_port(), demux.get_input_port(0))
    builder.Connect(demux.get_output_port(0), rails.get_input_port())
    builder.ExportInput(network.get_input_port(), "input_voltages")
    builder.ExportOutput(rails.get_output_port(), "output_voltages")
    builder.ExportOutput(demux.get_output_port(1), "input_currents")
    diagram = builder.Build()
    diagram.set_name("range_converter")
    return diagram
