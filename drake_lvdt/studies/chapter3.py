"""Chapter 3's tables of the range converter and the ADC (Tables 3.4, 3.5, 3.8 and Figs.
3.7-3.8, 3.11, 3.14, 3.16, 3.25, 3.29-3.31, 3.33), re-measured in Drake simulations; the
results have the layout of ``studies.chapter2`` (Table 3.8 adds ``datasheet``, the ADS8638
column).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from drake_lvdt.adc.adc_bench import run_adc_test, simulate_adc_controller
from drake_lvdt.adc.converter import TEST_FREQUENCY_HZ, AdcParams, generate_inl_dnl
from drake_lvdt.adc.dynamic_test import DATASHEET_TABLE_3_8, adc_dynamic_test, spectral_metrics
from drake_lvdt.sensor.phasor import solve_steady_state
from drake_lvdt.sensor.range_converter import (RangeConverterParams, design_resistors,
                                               ideal_opamp_line, make_range_converter,
                                               output_voltage, required_slew_v_per_us,
                                               resistors_for, transfer_coefficients)
from drake_lvdt.sensor.transient_filter import TransientFilterParams
from drake_lvdt.studies import common
from drake_lvdt.studies.common import CARRIER_HZ, simulate_bench
from drake_lvdt.studies.reference import DISSERTATION, EQ_4_7, VIN_RANGE_V
from drake_lvdt.validation import check_positive, check_range


# --- Table 3.4: the range converter ------------------------------------------------------

def table_3_4(duration_s: float = 1e-3, converter: RangeConverterParams = RangeConverterParams(),
              figures_dir=None) -> dict:
    """Table 3.4: range-converter output at Vin = -4.5 and +4.5 V (Fig. 3.13's test model).

    Drake: a linear input ramp -4.5 -> +4.5 V over ``duration_s`` into the two-channel
    ``make_range_converter`` (static op-amp model of Table 3.3: A = 1e4, R_in 1 Mohm, R_out
    100 ohm, rails, loaded by the 1 Mohm ADC input), logged every microsecond.
    """
    t_start = time.perf_counter()
    check_positive("duration_s", duration_s, "s")
    builder = DiagramBuilder()
    vin = PiecewisePolynomial.FirstOrderHold(
        [0.0, duration_s], np.array([[VIN_RANGE_V[0], VIN_RANGE_V[1]]] * 2))
    src = builder.AddNamedSystem("vin_ramp", TrajectorySource(vin))
    rc = builder.AddSystem(make_range_converter(converter))
    builder.Connect(src.get_output_port(), rc.GetInputPort("input_voltages"))
    log_out = LogVectorOutput(rc.GetOutputPort("output_voltages"), builder, 1e-6)
    log_in = LogVectorOutput(src.get_output_port(), builder, 1e-6)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(duration_s)
    ctx = simulator.get_context()
    vout = log_out.FindLog(ctx).data()[0]
    vin_log = log_in.FindLog(ctx).data()[0]
    m_fit, b_fit = np.polyfit(vin_log, vout, 1)
    model = dict(vout_at_vin_min_v=vout[0], vout_at_vin_max_v=vout[-1])

    m, b, g, i0 = transfer_coefficients(converter)
    m_id, b_id = ideal_opamp_line(converter)
    dm, db, dr2, drg = design_resistors()
    diss = DISSERTATION["3.4"]
    r2_id, rg_id = resistors_for(diss["vout_at_vin_min_v"], diss["vout_at_vin_max_v"],
                                  converter, ideal=True)
    r2_fg, rg_fg = resistors_for(diss["vout_at_vin_min_v"], diss["vout_at_vin_max_v"],
                                  converter, ideal=False)
    alt = replace(converter, r2_ohm=dr2)  # eq. 3.27's unrounded R2, commercial Rg
    m_alt, b_alt, _, _ = transfer_coefficients(alt)
    m_alt_id, b_alt_id = ideal_opamp_line(alt)
    span = diss["vout_at_vin_max_v"] - diss["vout_at_vin_min_v"]
    centre = 0.5 * (diss["vout_at_vin_max_v"] + diss["vout_at_vin_min_v"])
    notes = (
        f"Drake ramp -4.5 -> +4.5 V over {duration_s * 1e3:g} ms into the static op-amp model "
        f"(finite gain 1e4, R_in 1 Mohm, R_out 100 ohm, 1 Mohm ADC load, +-12 V rails). "
        f"Our circuit (Table 3.2 resistors R1 357k, R2 392k, Rf 7.68k, Rg 7.15k): "
        f"Vout = {m:.5f} Vin + {b:.5f} V (fit of the Drake log {m_fit:.5f}, {b_fit:.5f}); "
        f"ideal op-amp {m_id:.5f} Vin + {b_id:.5f} V; dissertation eq. 4.7 {EQ_4_7['m']} Vin + "
        f"{EQ_4_7['b']} V. Input current drawn from the filter i_in = {g:.3e} S * Vin + "
        f"{i0 * 1e6:.3f} uA. Slew needed at 3 kHz, 4.5 V peak: "
        f"{required_slew_v_per_us(4.5, CARRIER_HZ, converter):.3f} V/us (op-amp 10 V/us, "
        f"checked not integrated). SLOA097 design (eqs. 3.25-3.28, design_resistors): m = "
        f"{dm:.4f}, b = {db:.4f} V (eq. 3.26 as printed uses V_out_ZS = 0), R2 = {dr2 / 1e3:.2f} "
        f"kohm -> commercial 392k, Rg = {drg / 1e3:.3f} kohm -> 7.15k. "
        f"Why 0.000 / 9.825 V are not reachable with Table 3.2: they span {span:.3f} V over "
        f"9 V of input, m = {span / 9:.5f}, and centre on b = {centre:.4f} V "
        f"(exactly eq. 4.7, which is the line through Table 3.4's two points). Vout(-4.5) = 0 "
        f"needs b/m = Vref R1/R2 = 4.5 V, i.e. R2 = Vref R1 / 4.5 = {dr2 / 1e3:.2f} kohm, and "
        f"then m = 1.0917 needs 1 + Rf/Rg = m (R1 + R2)/R2, i.e. Rg = {rg_id / 1e3:.4f} kohm "
        f"(ideal op-amp; with our finite-gain model R2 = {r2_fg / 1e3:.2f} k, Rg = "
        f"{rg_fg / 1e3:.4f} k). With R2 = 392k the output crosses 0 V at Vin = "
        f"-{converter.reference_v * converter.r1_ohm / converter.r2_ohm:.4f} V, so Vout(-4.5) "
        f"= {output_voltage(-4.5, converter):.4f} V whatever Rg is. So the dissertation's "
        f"numbers match R2 = {dr2 / 1e3:.2f} kohm (eq. 3.27 *before* rounding to 392k) with "
        f"Rg = 7.15k: ideal {m_alt_id:.5f} Vin + {b_alt_id:.5f} -> "
        f"{m_alt_id * -4.5 + b_alt_id:.4f} / {m_alt_id * 4.5 + b_alt_id:.4f} V; our finite-gain "
        f"model {m_alt * -4.5 + b_alt:.4f} / {m_alt * 4.5 + b_alt:.4f} V. Most likely its "
        f"Simscape model kept the unrounded R2.")
    figures = []
    if figures_dir is not None:
        _fig_range_converter(vin_log, vout, model, diss, (m, b), (m_id, b_id), figures_dir,
                             figures)
    return dict(model=common.floats(model), dissertation=common.floats(diss), notes=notes,
                wall_time_s=time.perf_counter() - t_start, figures=figures)


def _fig_range_converter(vin, vout, model, diss, ours, ideal, figures_dir, saved):
    fig, ax = common.new_figure(2, 1, height=6.4, height_ratios=(1.6, 1))
    a = ax[0, 0]
    a.axhspan(0, 10, color="0.93", label="ADC input range 0-10 V")
    a.plot(vin, vout, color="tab:blue", lw=2.2,
           label=f"ours (Drake, static op-amp): {ours[0]:.4f} Vin + {ours[1]:.4f}")
    a.plot(vin, ideal[0] * vin + ideal[1], "--", color="tab:orange", lw=1.2,
           label=f"ideal op-amp: {ideal[0]:.4f} Vin + {ideal[1]:.4f}")
    a.plot(vin, EQ_4_7["m"] * vin + EQ_4_7["b"], ":", color="k", lw=1.4,
           label=f"dissertation eq. 4.7: {EQ_4_7['m']} Vin + {EQ_4_7['b']}")
    a.plot(VIN_RANGE_V, [diss["vout_at_vin_min_v"], diss["vout_at_vin_max_v"]], "kx", ms=9,
           label="dissertation Table 3.4")
    common.textbox(a, "           ours    diss.\n"
             f"Vin -4.5  {model['vout_at_vin_min_v']:.4f}  {diss['vout_at_vin_min_v']:.3f} V\n"
             f"Vin +4.5  {model['vout_at_vin_max_v']:.4f}  {diss['vout_at_vin_max_v']:.3f} V",
             loc="lower right")
    a.set_ylabel("converter output V_out [V]")
    a.set_title("Counterpart of Fig. 3.14 / Table 3.4: gain and DC offset circuit output "
                "(Table 3.2 resistors)", fontsize=10)
    a.grid(alpha=0.3)
    a.legend(fontsize=8, loc="upper left")
    d = ax[1, 0]
    ref = EQ_4_7["m"] * vin + EQ_4_7["b"]
    d.plot(vin, 1e3 * (vout - ref), color="tab:blue", lw=2.0, label="ours - eq. 4.7")
    d.plot(vin, 1e3 * (ideal[0] * vin + ideal[1] - ref), "--", color="tab:orange", lw=1.2,
           label="ideal op-amp - eq. 4.7")
    d.plot(VIN_RANGE_V, [1e3 * (diss["vout_at_vin_min_v"] - (EQ_4_7["m"] * VIN_RANGE_V[0]
                                                           + EQ_4_7["b"])),
                         1e3 * (diss["vout_at_vin_max_v"] - (EQ_4_7["m"] * VIN_RANGE_V[1]
                                                           + EQ_4_7["b"]))],
           "kx", ms=8, label="Table 3.4 - eq. 4.7")
    d.axhline(0, color="k", lw=0.6)
    d.set_xlabel("converter input V_in [V]")
    d.set_ylabel("difference [mV]")
    d.grid(alpha=0.3)
    d.legend(fontsize=8, loc="upper right")
    common.save(fig, figures_dir, "fig_3_14_gain_offset_output.png", saved)


# --- Table 3.5: LVDT + filter + range converter over a slow ramp ---------------------------

def table_3_5(hold_s: float = 0.01, ramp_s: float = 0.06, skip_s: float = 0.01,
              accuracy: float = 1e-6, figures_dir=None) -> dict:
    """Table 3.5: extremes of channel A at the range-converter output over a full-stroke ramp.

    x: -1 held ``hold_s``, ramp to +1 over ``ramp_s``, held ``hold_s``. Extremes over
    t >= ``skip_s`` (the start-up transient has decayed); utilisation = (max - min) / 10 V.
    """
    t_start = time.perf_counter()
    duration = 2 * hold_s + ramp_s
    check_range("skip_s", skip_s, 0.0, duration - 1.0 / CARRIER_HZ, "s")
    rec, wall, _ = simulate_bench("converter", ("ramp", float(hold_s), float(ramp_s)),
                                  duration, accuracy)
    y = rec.converter_output_v
    after = rec.t >= skip_s - 1e-12
    lo, hi = float(y[0][after].min()), float(y[0][after].max())
    model = dict(min_output_v=lo, max_output_v=hi, adc_range_utilization_pct=(hi - lo) / 10 * 100)
    ss = solve_steady_state(1.0, "converter", flt=TransientFilterParams())
    amp, dc = abs(ss.converter_output_v[0]), float(ss.converter_output_dc_v[0])
    phasor = dict(min_output_v=dc - amp, max_output_v=dc + amp,
                  adc_range_utilization_pct=2 * amp / 10 * 100)
    diss = DISSERTATION["3.5"]
    lo_all = [float(y[k].min()) for k in range(2)]
    hi_all = [float(y[k].max()) for k in range(2)]
    t_lo = [1e6 * float(rec.t[np.argmin(y[k])]) for k in range(2)]
    t_hi = [1e6 * float(rec.t[np.argmax(y[k])]) for k in range(2)]
    lo_b, hi_b = float(y[1][after].min()), float(y[1][after].max())
    vf = abs(ss.filter_output_v[0])
    eq47 = (EQ_4_7["b"] - EQ_4_7["m"] * vf, EQ_4_7["b"] + EQ_4_7["m"] * vf)
    m, b, _, _ = transfer_coefficients()
    notes = (
        f"Ramp x: -1 for {hold_s * 1e3:g} ms, to +1 over {ramp_s * 1e3:g} ms, +1 for "
        f"{hold_s * 1e3:g} ms; LVDT + RC filter + range converter (1 Mohm ADC load), Drake RK3, "
        f"{duration * 1e3:g} ms in {wall:.2f} s wall; extremes of channel A for t >= "
        f"{skip_s * 1e3:g} ms (both reached in the +1 hold; channel B over the same span "
        f"{lo_b:.4f} / {hi_b:.4f} V, its extremes in the -1 hold). Steady state (phasor + DC, "
        f"x = +1): DC {dc:.4f} V +- {amp:.4f} V peak (filter node DC "
        f"{1e3 * float(ss.filter_output_dc_v[0]):.2f} mV from the converter's reference "
        f"current). INCLUDING the start-up transient (the excitation switched on at t = 0 puts "
        f"a decaying DC part in the primary current, tau ~0.4 ms): channel A "
        f"{lo_all[0]:.4f} / {hi_all[0]:.4f} V (at {t_lo[0]:.0f} / {t_hi[0]:.0f} us), channel B "
        f"{lo_all[1]:.4f} / {hi_all[1]:.4f} V (at {t_lo[1]:.0f} / {t_hi[1]:.0f} us; B is the "
        f"large channel at x = -1, where the ramp starts). Over both channels and the whole run: "
        f"{min(lo_all):.4f} / {max(hi_all):.4f} V. Difference to the dissertation: its maximum "
        f"9.4006 V matches our start-up maximum ({max(hi_all):.4f} V), not the steady "
        f"{hi:.4f} V, so its extremes are most likely taken over the whole run including the "
        f"start-up transient; its minimum 0.0199 V is then a start-up value too (plausibly "
        f"its Simscape op-amp, initial output 0 V per Table 3.3, starting from 0 V and a "
        f"different transient shape), while the circuit's steady minimum is {lo:.3f} V. Its own "
        f"eq. 4.7 line ({EQ_4_7['m']} Vin + {EQ_4_7['b']}) applied to our filter output "
        f"amplitude ({vf:.4f} V peak) gives {eq47[0]:.3f} / {eq47[1]:.3f} V, so the fit does "
        f"not explain 0.0199 V either. Our converter line: {m:.4f} Vin + {b:.4f}. The ADC "
        f"range utilisation of the steady signal is {model['adc_range_utilization_pct']:.1f} % "
        f"(dissertation 93.8 %, i.e. its start-up span).")
    figures = []
    if figures_dir is not None:
        key = ("ramp", float(hold_s), float(ramp_s))
        rec_m, _, _ = simulate_bench("meter", key, duration, accuracy)
        rec_f, _, _ = simulate_bench("filter", key, duration, accuracy)
        _fig_channels_and_position(rec_m, figures_dir, figures)
        _fig_sum_difference(rec_m, figures_dir, figures)
        _fig_filter_ramp(rec_f, figures_dir, figures)
        _fig_conditioning_ramp(rec, model, diss, phasor, skip_s, figures_dir, figures)
    return dict(model=common.floats(model), dissertation=common.floats(diss), phasor=common.floats(phasor),
                notes=notes, wall_time_s=time.perf_counter() - t_start, figures=figures)


def _fig_channels_and_position(rec, figures_dir, saved):
    t_ms = 1e3 * rec.t
    fig, ax = common.new_figure(2, 1, height=5.6, height_ratios=(2.2, 1))
    a = ax[0, 0]
    for k, name, c in ((0, "A", "tab:green"), (1, "B", "tab:blue")):
        a.plot(t_ms, rec.lvdt_terminal_v[k], color=c, lw=0.3, alpha=0.45)
        tc, amp, _ = common.envelope(rec.t, rec.lvdt_terminal_v[k])
        a.plot(1e3 * tc, amp, color=c, lw=2.0, label=f"channel {name}: waveform and peak")
        a.plot(1e3 * tc, -amp, color=c, lw=2.0)
    a.set_ylabel("LVDT output [V]")
    a.legend(fontsize=8, loc="lower left")
    a.grid(alpha=0.3)
    a.set_title("Counterpart of Fig. 3.7: channel outputs (10 Mohm loads) and core position "
                "over a full-stroke ramp, Drake", fontsize=10)
    p = ax[1, 0]
    p.plot(t_ms, rec.core_position, color="k", lw=1.5)
    p.set_ylabel("core position x [-]")
    p.set_xlabel("time [ms]")
    p.grid(alpha=0.3)
    p2 = p.secondary_yaxis("right", functions=(lambda v: 5 * v, lambda v: v / 5))
    p2.set_ylabel("core position [in]")
    common.save(fig, figures_dir, "fig_3_7_lvdt_channels_and_position.png", saved)


def _fig_sum_difference(rec, figures_dir, saved):
    t_ms = 1e3 * rec.t
    va, vb = rec.lvdt_terminal_v
    fig, ax = common.new_figure(2, 1, height=6.0)
    for a, y, name, c in ((ax[0, 0], va + vb, "V_a + V_b", "tab:purple"),
                          (ax[1, 0], va - vb, "V_a - V_b", "tab:red")):
        a.plot(t_ms, y, color=c, lw=0.3, alpha=0.45)
        tc, amp, _ = common.envelope(rec.t, y)
        a.plot(1e3 * tc, amp, color=c, lw=2.0, label=f"{name}: waveform and peak")
        a.plot(1e3 * tc, -amp, color=c, lw=2.0)
        a.set_ylabel(f"{name} [V]")
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="lower left")
        common.textbox(a, f"peak {amp.min():.3f} .. {amp.max():.3f} V")
    ax[1, 0].set_xlabel("time [ms]")
    ax[0, 0].set_title("Counterpart of Fig. 3.8: sum and difference of channels A and B over "
                       "the ramp\n(10 Mohm loads, Drake: the sum stays constant, the difference "
                       "is linear in x)", fontsize=10)
    common.save(fig, figures_dir, "fig_3_8_sum_and_difference.png", saved)


def _fig_filter_ramp(rec, figures_dir, saved):
    t_ms = 1e3 * rec.t
    fig, ax = common.new_figure(height=4.6, width=10.5)
    a = ax[0, 0]
    for k, name, c in ((0, "A", "tab:green"), (1, "B", "tab:blue")):
        a.plot(t_ms, rec.filter_output_v[k], color=c, lw=0.3, alpha=0.55,
               label=f"filter output channel {name}")
    a.axhline(VIN_RANGE_V[1], color="k", ls="--", lw=0.9,
              label="+-4.5 V: Table 3.1 input range\n(read from the dissertation's Fig. 3.11)")
    a.axhline(VIN_RANGE_V[0], color="k", ls="--", lw=0.9)
    peak = np.max(np.abs(rec.filter_output_v[:, rec.t > 0.005]))
    peak_all = np.max(np.abs(rec.filter_output_v))
    common.textbox(a, f"peak after 5 ms:  {peak:.3f} V\npeak incl. start-up: {peak_all:.3f} V",
             loc="outside lower right")
    a.set_ylim(-5.5, 5.5)
    a.set_xlabel("time [ms]")
    a.set_ylabel("filter output [V]")
    a.set_title("Counterpart of Fig. 3.11: LVDT and filter test model output over the ramp "
                "(x: -1 -> +1, 10 Mohm load), Drake", fontsize=10)
    a.grid(alpha=0.3)
    a.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    common.save(fig, figures_dir, "fig_3_11_lvdt_filter_output.png", saved)


def _fig_conditioning_ramp(rec, model, diss, phasor, skip_s, figures_dir, saved):
    t_ms = 1e3 * rec.t
    y = rec.converter_output_v
    fig, ax = common.new_figure(height=4.8, width=10.5)
    a = ax[0, 0]
    a.axvspan(0, 1e3 * skip_s, color="0.9", label="start-up (excluded\nfrom the extremes)")
    for k, name, c in ((0, "A", "tab:green"), (1, "B", "tab:blue")):
        a.plot(t_ms, y[k], color=c, lw=0.3, alpha=0.6, label=f"converter output channel {name}")
    a.axhline(model["min_output_v"], color="tab:green", ls="--", lw=1.0,
              label="channel A extremes (ours)")
    a.axhline(model["max_output_v"], color="tab:green", ls="--", lw=1.0)
    a.axhline(diss["min_output_v"], color="k", ls=":", lw=1.2, label="dissertation Table 3.5")
    a.axhline(diss["max_output_v"], color="k", ls=":", lw=1.2)
    k_lo, k_hi = np.unravel_index(np.argmin(y), y.shape), np.unravel_index(np.argmax(y), y.shape)
    for (ch, j), what in ((k_lo, "min"), (k_hi, "max")):
        a.plot(t_ms[j], y[ch, j], "kv" if what == "min" else "k^", ms=6)
    a.plot([], [], "k^", label=f"whole-run extremes (start-up, ch. {'AB'[k_hi[0]]}):\n"
           f"{y[k_lo]:.4f} / {y[k_hi]:.4f} V")
    a.axhline(0, color="0.5", lw=0.6)
    a.axhline(10, color="0.5", lw=0.6)
    common.textbox(a, f"channel A, t >= {skip_s * 1e3:g} ms\n"
             f"        ours    phasor  diss.\nmin [V] {model['min_output_v']:.4f}  "
             f"{phasor['min_output_v']:.4f}  {diss['min_output_v']:.4f}\n"
             f"max [V] {model['max_output_v']:.4f}  {phasor['max_output_v']:.4f}  "
             f"{diss['max_output_v']:.4f}\nuse [%] {model['adc_range_utilization_pct']:.1f}"
             f"    {phasor['adc_range_utilization_pct']:.1f}    "
             f"{diss['adc_range_utilization_pct']:.1f}", loc="outside lower right", fontsize=7)
    a.set_xlabel("time [ms]")
    a.set_ylabel("range converter output [V]")
    a.set_ylim(-0.5, 10.5)
    a.set_title("Counterpart of Fig. 3.16: LVDT and conditioning circuit output over the "
                "ramp (x: -1 -> +1), Drake", fontsize=10)
    a.grid(alpha=0.3)
    a.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    common.save(fig, figures_dir, "fig_3_16_conditioning_output.png", saved)


# --- Table 3.8: the ADC dynamic test, sampled by the Drake systems ------------------------

_METRIC_KEYS = ("snr_db", "thd_db", "sinad_db", "sfdr_db", "enob_bits")


def table_3_8(duration_s: float = 0.1, adc: AdcParams = AdcParams(), seed: int = 0,
              figures_dir=None) -> dict:
    """Table 3.8: SNR, THD, SINAD, SFDR (positive dBc), ENOB of the eq. 3.37 test, sampled by
    the Drake AdcPairSampler (1 MSPS, channel 0 permanently selected) and converted by the
    AdcFrameConverter (Table 3.7: gain error 2 LSB, offset -0.8 LSB, non-ideal LUT)."""
    t_start = time.perf_counter()
    codes, volts, wall = run_adc_test(duration_s, adc, seed)
    met_a = spectral_metrics(codes[0], adc.sample_rate_hz, TEST_FREQUENCY_HZ)
    met_b = spectral_metrics(codes[1], adc.sample_rate_hz, TEST_FREQUENCY_HZ)
    ref = adc_dynamic_test(adc, np.random.default_rng(seed), n_samples=codes.shape[1])
    model = {k: met_a[k] for k in _METRIC_KEYS}
    diss, sheet = DISSERTATION["3.8"], dict(DATASHEET_TABLE_3_8)
    def fmt(m):
        return ", ".join(f"{k.split('_')[0].upper()} {m[k]:.2f}" for k in _METRIC_KEYS)

    notes = (
        f"Drake diagram: Sine(4.9 V, 3 kHz) + ConstantVectorSource(5 V) -> Adder (2 identical "
        f"channels) -> AdcPairSampler (1 MSPS discrete update, schedule channel 0 for the "
        f"whole 2 ms frame) -> AdcFrameConverter (seed {seed}) -> LogVectorOutput every 2 ms; "
        f"{duration_s:g} s simulated ({codes.shape[1]} samples, coherent: 300 cycles in "
        f"100000 samples -> rectangular window, 9 harmonics) in {wall:.2f} s wall. Converter: "
        f"Table 3.7 gain error {adc.gain_error_lsb} LSB, offset {adc.offset_error_lsb} LSB, "
        f"{adc.quantizer} quantizer, internal noise {adc.internal_noise_lsb_rms} LSB rms and "
        f"harmonic gains calibrated to the datasheet (see adc.converter). ADC A: {fmt(met_a)}. "
        f"ADC B (other noise stream): {fmt(met_b)}. Pure numpy reference (adc_dynamic_test, "
        f"ideal sampling): {fmt(ref)}. Harmonics of ADC A [dBc]: "
        + ", ".join(f"H{h} {v:.1f}" for h, v in list(met_a["harmonics_dbc"].items())[:5])
        + ". The dissertation's 'SFDR -83 dB / -82 dB' are spur levels below the carrier, "
        "i.e. SFDR 83 / 82 dBc (positive here).")
    figures = []
    if figures_dir is not None:
        _fig_inl_dnl(adc, figures_dir, figures)
        _fig_adc_input_output(volts[0], codes[0], adc, figures_dir, figures)
        _fig_adc_zoom(volts[0], codes[0], adc, figures_dir, figures)
        _fig_adc_spectrum(codes[0], met_a, diss, sheet, adc, figures_dir, figures)
        _fig_adc_controller(figures_dir, figures)
    return dict(model=common.floats(model), dissertation=common.floats(diss), datasheet=common.floats(sheet),
                notes=notes, wall_time_s=time.perf_counter() - t_start, figures=figures)


def _fig_inl_dnl(adc, figures_dir, saved):
    inl, dnl = generate_inl_dnl(adc)
    fig, ax = common.new_figure(2, 1, height=5.6)
    ax[0, 0].plot(np.arange(1, dnl.size + 1), dnl, color="tab:blue", lw=0.5)
    for v in (adc.dnl_min_lsb, adc.dnl_max_lsb):
        ax[0, 0].axhline(v, color="k", ls="--", lw=0.8)
    ax[0, 0].set_ylabel("DNL [LSB]")
    common.textbox(ax[0, 0], f"range {dnl.min():+.3f} .. {dnl.max():+.3f} LSB\n"
             f"Table 3.6: {adc.dnl_min_lsb:+.1f} .. {adc.dnl_max_lsb:+.1f} LSB (dashed)")
    ax[1, 0].plot(np.arange(1, inl.size + 1), inl, color="tab:red", lw=0.5)
    for v in (adc.inl_min_lsb, adc.inl_max_lsb):
        ax[1, 0].axhline(v, color="k", ls="--", lw=0.8)
    ax[1, 0].set_ylabel("INL [LSB]")
    ax[1, 0].set_xlabel("output code")
    common.textbox(ax[1, 0], f"range {inl.min():+.3f} .. {inl.max():+.3f} LSB\n"
             f"Table 3.6: {adc.inl_min_lsb:+.1f} .. {adc.inl_max_lsb:+.1f} LSB (dashed)")
    ax[0, 0].set_title("Counterpart of Fig. 3.25: generated DNL and INL (eqs. 3.33-3.36, "
                       f"seed {adc.inl_seed})", fontsize=10)
    for a in ax[:, 0]:
        a.grid(alpha=0.3)
    common.save(fig, figures_dir, "fig_3_25_generated_dnl_inl.png", saved)


def _fig_adc_input_output(volts, codes, adc, figures_dir, saved):
    n = 1000  # 1 ms = 3 carrier periods
    t_ms = 1e-3 * np.arange(n)
    fig, ax = common.new_figure(2, 1, height=5.6)
    ax[0, 0].plot(t_ms, volts[:n], color="tab:blue", lw=1.2, label="held input (Drake sampler)")
    ax[0, 0].set_ylabel("ADC input [V]")
    ax[0, 0].legend(fontsize=8, loc="lower left")
    ax[1, 0].step(t_ms, codes[:n], where="post", color="tab:red", lw=1.0, label="output code")
    ax[1, 0].set_ylabel("output code [LSB]")
    ax[1, 0].set_xlabel("time [ms]")
    ax[1, 0].legend(fontsize=8, loc="lower left")
    ax[0, 0].set_title("Counterpart of Fig. 3.29: input signal 5 + 4.9 sin(2 pi 3000 t) and ADC "
                       "output (12 bit, 0-10 V, 1 MSPS)", fontsize=10)
    for a in ax[:, 0]:
        a.grid(alpha=0.3)
    common.save(fig, figures_dir, "fig_3_29_adc_input_output.png", saved)


def _fig_adc_zoom(volts, codes, adc, figures_dir, saved):
    k_peak = 83  # first peak of the 3 kHz sine at 83.3 us
    s = slice(k_peak - 25, k_peak + 26)
    t_us = np.arange(codes.size)[s].astype(float)
    fig, ax = common.new_figure(height=4.4)
    a = ax[0, 0]
    ideal = (volts[s] - adc.input_min_v) / adc.lsb_v
    a.plot(t_us, ideal, "o-", color="tab:blue", ms=3, lw=0.8,
           label="held input / LSB (ideal code, continuous)")
    a.step(t_us, codes[s], where="post", color="tab:red", lw=1.5, label="output code")
    a.set_xlabel("time [us]")
    a.set_ylabel("code [LSB]")
    a.set_title("Counterpart of Fig. 3.30: ADC output zoomed in (around the first peak); "
                "offset/gain error and INL shift the codes", fontsize=9)
    a.grid(alpha=0.3)
    a.legend(fontsize=8, loc="lower center")
    common.save(fig, figures_dir, "fig_3_30_adc_output_zoom.png", saved)


def _fig_adc_spectrum(codes, met, diss, sheet, adc, figures_dir, saved):
    x = np.asarray(codes, dtype=float)
    n = x.size
    spec = np.abs(np.fft.rfft(x)) / n
    spec[1:] *= 2.0  # one-sided amplitude
    full_scale_amp = adc.max_code / 2.0
    with np.errstate(divide="ignore"):
        dbfs = 20 * np.log10(np.maximum(spec, 1e-12) / full_scale_amp)
    f_khz = np.fft.rfftfreq(n, 1.0 / adc.sample_rate_hz) / 1e3
    fig, ax = common.new_figure(2, 1, height=6.4, sharex=False)
    k1 = met["fundamental_bin"]
    for a, f_max in ((ax[0, 0], f_khz[-1]), (ax[1, 0], 33.0)):
        view = f_khz <= f_max
        a.plot(f_khz[view], dbfs[view], color="tab:blue", lw=0.5 if f_max > 100 else 0.8)
        for h, b in zip(met["harmonics_dbc"], met["harmonic_bins"]):
            if f_khz[b] <= f_max:
                a.plot(f_khz[b], dbfs[b], "v", color="tab:red", ms=5)
                if f_max < 100:
                    a.annotate(f"H{h}", (f_khz[b], dbfs[b]), xytext=(0, 6),
                               textcoords="offset points", ha="center", fontsize=7,
                               color="tab:red")
        a.set_xlim(0, f_max)
        a.set_ylim(-160, 10)
        a.set_ylabel("amplitude [dBFS]")
        a.grid(alpha=0.3)
    ax[0, 0].set_xlabel("frequency [kHz] (full band, 0 .. fs/2)")
    ax[1, 0].set_xlabel("frequency [kHz] (zoom: DC, fundamental, harmonics 2-10 in red)")
    ax[1, 0].annotate(f"3 kHz: {dbfs[k1]:.2f} dBFS", (f_khz[k1], dbfs[k1]), xytext=(8, -4),
                      textcoords="offset points", fontsize=8)
    ax[1, 0].annotate(f"DC (5 V offset): {dbfs[0]:.1f} dBFS", (0.0, dbfs[0]), xytext=(8, -24),
                      textcoords="offset points", fontsize=8)
    lines = ["          ours   diss.  sheet"]
    for k, lab in zip(_METRIC_KEYS, ("SNR  [dB]", "THD  [dB]", "SINAD[dB]", "SFDR[dBc]",
                                     "ENOB[bit]")):
        lines.append(f"{lab} {met[k]:6.2f} {diss[k]:6.2f} {sheet[k]:6.2f}")
    common.textbox(ax[0, 0], "\n".join(lines), loc="upper right", fontsize=7)
    ax[0, 0].set_title("Counterpart of Fig. 3.31: ADC model spectral response, f_in = 3 kHz\n"
                       "(Drake-sampled record, 100000 samples, rectangular window; 0 dBFS = "
                       "full-scale sine)", fontsize=10)
    common.save(fig, figures_dir, "fig_3_31_adc_spectrum.png", saved)


def _fig_adc_controller(figures_dir, saved, mst_s: float = 1e-7):
    t, ch, ready = simulate_adc_controller(mst_s)
    t_ms = 1e3 * t
    fig, ax = common.new_figure(2, 1, height=5.4)
    ax[0, 0].step(t_ms, ch, where="post", color="tab:blue", lw=1.2)
    ax[0, 0].set_ylabel("selected channel [-]")
    ax[0, 0].set_yticks(range(8))
    ax[0, 0].annotate("channel 0 (LVDT): 1.2 ms", (0.6, 0), xytext=(0.25, 3.0), fontsize=8,
                      arrowprops=dict(arrowstyle="->", lw=0.8))
    ax[0, 0].annotate("7 dummy tasks: 0.8 ms", (1.6, 4), xytext=(2.3, 5.5), fontsize=8,
                      arrowprops=dict(arrowstyle="->", lw=0.8))
    ax[1, 0].plot(t_ms, ready, color="tab:red", lw=1.0)
    idx = np.flatnonzero(ready > 0.5)
    ax[1, 0].plot(t_ms[idx], ready[idx], "o", color="tab:red", ms=6,
                  label="data ready (one MST wide): " + ", ".join(f"{v:.1f} ms" for v in t_ms[idx]))
    ax[1, 0].set_ylim(-0.1, 1.25)
    ax[1, 0].set_ylabel("data ready [-]")
    ax[1, 0].set_xlabel("time [ms]")
    ax[1, 0].legend(fontsize=8, loc="upper left")
    ax[0, 0].set_title(f"Counterpart of Fig. 3.33: ADC controller output over 2 frames "
                       f"(Drake AdcController, MST = {mst_s:g} s)", fontsize=10)
    for a in ax[:, 0]:
        a.grid(alpha=0.3)
    common.save(fig, figures_dir, "fig_3_33_adc_controller_output.png", saved)
