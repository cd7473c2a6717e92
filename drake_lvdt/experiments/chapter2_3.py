"""Tables 2.4-2.10 and 3.4-3.8 of the dissertation, re-measured in Drake time-domain simulations.

Every table function runs the circuit the way the dissertation measured it (a transient
simulation from rest, read once the start-up transient has decayed) and returns

    {"model": {...}, "dissertation": {...}, "phasor": {...} (where applicable),
     "notes": "...", "wall_time_s": float, "figures": [png paths]}

``model`` holds the Drake result, ``dissertation`` the printed numbers, ``phasor`` the
independent steady-state solution (``sensor.phasor.solve_steady_state``: same circuit, other
method). Table 3.8 adds ``datasheet`` (the ADS8638 column). All values are plain floats
(JSON-serialisable).

Measurement conventions
-----------------------
* Amplitudes and phases: least-squares fit ``c + a sin(wt) + b cos(wt)`` at 3 kHz over the
  last 30 carrier periods (10 ms) of the logged (1 us) signal; phases relative to the fitted
  excitation voltage.
* Benches: ``acquisition_bench.build_bench``; the 10 Mohm meter load is stiff (L/R = 4 ns) and
  runs with Radau3, the filtered benches with RK3; max step 1 us (the log period), target
  accuracy 1e-6 (1e-8 changes the fitted values by < 1e-6 relative, checked; so does
  20 ms instead of 30 ms of simulated time).
* Ramps (Table 3.5, Figs. 3.7, 3.8, 3.11, 3.16): hold at x = -1, linear ramp to +1, hold
  (default 10 + 60 + 10 ms); x(t) is a first-order-hold PiecewisePolynomial whose derivative
  drives the LVDT's dM/dt terms.
* Table 3.8: a Drake diagram (Sine + constant -> AdcPairSampler at 1 MSPS with channel 0
  permanently selected -> AdcFrameConverter) logged once per 2 ms frame.

Benches are cached per (load, position, duration, accuracy) within a process, so tables that
share a run (2.4 / 2.9 / 2.10) simulate it once; ``clear_cache()`` empties the cache.

Run ``python -m drake_lvdt.experiments.chapter2_3 [figures_dir]`` to print all tables as JSON.
"""

from __future__ import annotations

import functools
import json
import os
import sys
import time
from dataclasses import replace

import numpy as np
from matplotlib.figure import Figure
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import (Adder, ConstantVectorSource, LogVectorOutput, Sine,
                                        TrajectorySource)
from pydrake.trajectories import PiecewisePolynomial
from scipy.optimize import fsolve

import drake_lvdt.experiments.acquisition_bench as bench
from drake_lvdt.adc.controller import AdcController, AdcSchedule
from drake_lvdt.adc.converter import AdcParams, generate_inl_dnl
from drake_lvdt.adc.dynamic_test import (DATASHEET_TABLE_3_8, DISSERTATION_TABLE_3_8,
                                         adc_dynamic_test, spectral_metrics)
from drake_lvdt.adc.sampler import AdcFrameConverter, AdcPairSampler
from drake_lvdt.experiments.acquisition_bench import BenchRecord, fit_carrier
from drake_lvdt.sensor.lvdt import LvdtParams, check_core_position
from drake_lvdt.sensor.phasor import solve_steady_state
from drake_lvdt.sensor.range_converter import (RangeConverterParams, design_resistors,
                                               make_range_converter, output_voltage,
                                               required_slew_v_per_us, transfer_coefficients)
from drake_lvdt.validation import check_positive, check_range

CARRIER_HZ = 3000.0
EXCITATION_RMS_V = LvdtParams().excitation_rms_v
FIT_PERIODS = 30

DISSERTATION = {
    "2.4": dict(va_rms_v=2.625, va_phase_deg=7.55, vb_rms_v=0.873, vb_phase_deg=7.55,
                ip_rms_ma=4.601),
    "2.6": dict(va_rms_v=1.752, va_phase_deg=7.55, vb_rms_v=1.752, vb_phase_deg=7.55,
                ip_rms_ma=4.601),
    "2.9": dict(unfiltered_mag_db=-8.519, unfiltered_phase_deg=7.554,
                simple_filter_mag_db=-7.717, simple_filter_phase_deg=-0.66),
    "2.10": dict(va_rms_v=2.879, vb_rms_v=0.958),
    "3.4": dict(vout_at_vin_min_v=0.000, vout_at_vin_max_v=9.825),
    "3.5": dict(min_output_v=0.0199, max_output_v=9.4006, adc_range_utilization_pct=93.8),
    "3.8": dict(DISSERTATION_TABLE_3_8),
}
#: Columns of Tables 2.9/2.10 that are not modelled (the complete DO-160 filter).
COMPLETE_FILTER_2_9 = dict(mag_db=-4.549, phase_deg=-11.37)
COMPLETE_FILTER_2_10 = dict(va_rms_v=4.146, vb_rms_v=1.380)
#: Eq. 4.7 (the dissertation's range-converter line) and Table 3.4's input range.
EQ_4_7 = dict(m=1.0917, b=4.9125)
VIN_RANGE_V = (-4.5, 4.5)


# ------------------------------------------------------------------------------------------
# Simulation helpers

def ramp_trajectory(hold_s: float = 0.01, ramp_s: float = 0.06) -> PiecewisePolynomial:
    """x(t): hold -1 for ``hold_s``, ramp to +1 over ``ramp_s``, hold +1 for ``hold_s``."""
    check_positive("hold_s", hold_s, "s")
    check_positive("ramp_s", ramp_s, "s")
    breaks = [0.0, hold_s, hold_s + ramp_s, 2 * hold_s + ramp_s]
    return PiecewisePolynomial.FirstOrderHold(breaks, np.array([[-1.0, -1.0, 1.0, 1.0]]))


def _position_key(position):
    if isinstance(position, tuple):
        return position
    return float(position)


@functools.lru_cache(maxsize=12)
def _bench_cached(load: str, position, duration_s: float, accuracy: float):
    if isinstance(position, tuple):  # ("ramp", hold_s, ramp_s)
        x = ramp_trajectory(position[1], position[2])
    else:
        x = position
    diagram, logs = bench.build_bench(load=load, position=x)
    simulator = Simulator(diagram)
    integrator = "radau3" if load == "meter" else "runge_kutta3"
    ResetIntegratorFromFlags(simulator, integrator, 1e-6)
    simulator.get_mutable_integrator().set_target_accuracy(accuracy)
    t0 = time.perf_counter()
    simulator.AdvanceTo(duration_s)
    wall = time.perf_counter() - t0
    context = simulator.get_context()

    def data(name):
        return logs[name].FindLog(context).data() if name in logs else None

    record = BenchRecord(
        t=logs["excitation"].FindLog(context).sample_times(), excitation_v=data("excitation")[0],
        primary_current_a=data("ip")[0], lvdt_terminal_v=data("terminal"),
        filter_output_v=data("filter"), converter_output_v=data("converter"),
        core_position=data("x")[0] if "x" in logs else np.zeros(0))
    return record, wall, integrator


def simulate_bench(load: str, position=1.0, duration_s: float = 0.03,
                   accuracy: float = 1e-6):
    """Drake bench run (cached). ``position``: constant x, or ("ramp", hold_s, ramp_s).

    Returns (BenchRecord, wall seconds of the original run, integrator name).
    """
    check_positive("duration_s", duration_s, "s")
    check_range("accuracy", accuracy, 1e-12, 1e-2)
    if not isinstance(position, tuple):
        check_core_position(position)  # ValueError naming core_position, before building
    return _bench_cached(load, _position_key(position), float(duration_s), float(accuracy))


def clear_cache():
    _bench_cached.cache_clear()


def _fit(record: BenchRecord, signal: np.ndarray, periods: int = FIT_PERIODS):
    """(rms, phase relative to the excitation [deg], dc) over the last ``periods`` periods."""
    dt = record.t[1] - record.t[0]
    n = int(round(periods / CARRIER_HZ / dt))
    if n > record.t.size - 1:
        raise ValueError(f"duration too short for a {periods}-period fit")
    t = record.t[-n:]
    _, exc_phase, _ = fit_carrier(t, record.excitation_v[-n:], CARRIER_HZ)
    rms, phase, dc = fit_carrier(t, signal[-n:], CARRIER_HZ)
    return float(rms), float(_wrap_deg(phase - exc_phase)), float(dc)


def _wrap_deg(a):
    return (a + 180.0) % 360.0 - 180.0


def _envelope(t, y, window_periods: int = 3):
    """Carrier amplitude (peak) and DC fitted over consecutive windows of whole periods."""
    dt = t[1] - t[0]
    n = int(round(window_periods / CARRIER_HZ / dt))
    centers, amp, dc = [], [], []
    for k in range(0, t.size - n + 1, n):
        rms, _, c = fit_carrier(t[k:k + n], y[k:k + n], CARRIER_HZ)
        centers.append(t[k:k + n].mean())
        amp.append(np.sqrt(2) * rms)
        dc.append(c)
    return np.array(centers), np.array(amp), np.array(dc)


def _rel_pct(a, b):
    return 100.0 * (a - b) / b if b != 0 else float("nan")


def _floats(d):
    return {k: float(v) for k, v in d.items()}


# ------------------------------------------------------------------------------------------
# Figure helpers (matplotlib Figure objects, Agg canvas: no pyplot state)

def _new_figure(nrows=1, ncols=1, height=4.2, width=8.0, sharex=True, height_ratios=None):
    fig = Figure(figsize=(width, height * (1 if nrows == 1 else 0.62 * nrows)),
                 layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False,
                        gridspec_kw=None if height_ratios is None
                        else {"height_ratios": height_ratios})
    return fig, axes


def _save(fig, figures_dir, name, saved):
    if figures_dir is None:
        return
    os.makedirs(figures_dir, exist_ok=True)
    path = os.path.join(figures_dir, name)
    fig.savefig(path, dpi=120)
    saved.append(path)


def _textbox(ax, text, loc="upper right", fontsize=8):
    xy = {"upper right": (0.99, 0.98, "right", "top"), "upper left": (0.01, 0.98, "left", "top"),
          "lower right": (0.99, 0.02, "right", "bottom"),
          "lower left": (0.01, 0.02, "left", "bottom"),
          "outside lower right": (1.02, 0.0, "left", "bottom"),
          "outside upper right": (1.02, 1.0, "left", "top")}[loc]
    ax.text(xy[0], xy[1], text, transform=ax.transAxes, ha=xy[2], va=xy[3], fontsize=fontsize,
            family="monospace", bbox=dict(boxstyle="round", fc="white", ec="0.6", alpha=0.9))


def _last_periods(record: BenchRecord, periods: float = 2.0):
    n = int(round(periods / CARRIER_HZ / (record.t[1] - record.t[0])))
    return slice(record.t.size - n - 1, record.t.size)


def _phasor_sweep(freqs_hz, x: float, load: str):
    """Channel A (and B) voltage / excitation vs frequency from the phasor solution."""
    out_a, out_b = [], []
    for f in freqs_hz:
        ss = solve_steady_state(x, load, lvdt=LvdtParams(excitation_hz=float(f)))
        v = ss.secondary_voltages_v if load == "meter" else ss.filter_output_v
        out_a.append(v[0])
        out_b.append(v[1])
    vexc = np.sqrt(2.0) * EXCITATION_RMS_V
    return np.array(out_a) / vexc, np.array(out_b) / vexc


# ------------------------------------------------------------------------------------------
# Tables 2.4 and 2.6: the LVDT into 10 Mohm meters

def _lvdt_table(table_id, x, label, fig_ids, duration_s, accuracy, figures_dir):
    t_start = time.perf_counter()
    rec, wall, integ = simulate_bench("meter", x, duration_s, accuracy)
    va = _fit(rec, rec.lvdt_terminal_v[0])
    vb = _fit(rec, rec.lvdt_terminal_v[1])
    ip = _fit(rec, rec.primary_current_a)
    model = dict(va_rms_v=va[0], va_phase_deg=va[1], vb_rms_v=vb[0], vb_phase_deg=vb[1],
                 ip_rms_ma=1e3 * ip[0])
    ss = solve_steady_state(x, "meter")
    v = ss.secondary_voltages_v
    phasor = dict(va_rms_v=ss.rms(v[0]), va_phase_deg=ss.phase_deg(v[0]),
                  vb_rms_v=ss.rms(v[1]), vb_phase_deg=ss.phase_deg(v[1]),
                  ip_rms_ma=1e3 * ss.rms(ss.primary_current_a))
    diss = DISSERTATION[table_id]
    amp_keys = ("va_rms_v", "vb_rms_v", "ip_rms_ma")
    dev = ", ".join(f"{k} {_rel_pct(model[k], diss[k]):+.3f} %" for k in
                    ("va_rms_v", "vb_rms_v", "ip_rms_ma"))
    notes = (
        f"LVDT {label} (x = {x:+g}), secondaries into 10 Mohm meters (Table "
        f"{'2.3' if x > 0 else '2.5'}), Drake {integ} from rest, {duration_s * 1e3:g} ms "
        f"simulated in {wall:.2f} s wall, fit over the last {FIT_PERIODS} carrier periods. "
        f"Primary current phase: {ip[1]:+.3f} deg (phasor "
        f"{ss.phase_deg(ss.primary_current_a):+.3f} deg) relative to the excitation, i.e. it "
        f"lags by ~82 deg (the dissertation's SPICE plot shows it inverted). "
        f"Model vs dissertation: {dev}; phases {va[1] - diss['va_phase_deg']:+.3f} deg. "
        f"Model vs phasor: max |rel| "
        f"{max(abs(_rel_pct(model[k], phasor[k])) for k in amp_keys):.1e} %. "
        "Expected (datasheet) column: Va 2.625/1.750, Vb 0.875/1.750 Vrms, phase < 15 deg, "
        "ip < 7 mA rms.")
    figures = []
    if figures_dir is not None:
        _fig_lvdt_waveforms(rec, model, diss, label, fig_ids[0], figures_dir, figures)
        _fig_lvdt_bode(x, model, diss, label, fig_ids[1], figures_dir, figures)
        _fig_primary_current(rec, model, diss, ip[1], label, fig_ids[2], figures_dir, figures)
    return dict(model=_floats(model), dissertation=_floats(diss), phasor=_floats(phasor),
                notes=notes, wall_time_s=time.perf_counter() - t_start, figures=figures)


def _fig_lvdt_waveforms(rec, model, diss, label, fig_id, figures_dir, saved):
    s = _last_periods(rec)
    t_ms = 1e3 * rec.t[s]
    fig, ax = _new_figure()
    ax = ax[0, 0]
    ax.plot(t_ms, rec.excitation_v[s], color="0.4", lw=1.2, label="excitation V_exc (7 Vrms)")
    ax.plot(t_ms, rec.lvdt_terminal_v[0][s], color="tab:green", lw=1.6, label="channel A V_a")
    ax.plot(t_ms, rec.lvdt_terminal_v[1][s], color="tab:blue", lw=1.6, label="channel B V_b")
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("voltage [V]")
    ax.set_title(f"Counterpart of Fig. {fig_id[0]}: LVDT waveform output ({label}), "
                 "Drake, 10 Mohm loads", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    _textbox(ax, f"          ours    diss.\nVa [Vrms] {model['va_rms_v']:.3f}  "
             f"{diss['va_rms_v']:.3f}"
             f"\nVb [Vrms] {model['vb_rms_v']:.3f}  {diss['vb_rms_v']:.3f}"
             f"\nphase [deg] {model['va_phase_deg']:.2f}  {diss['va_phase_deg']:.2f}")
    _save(fig, figures_dir, fig_id[1], saved)


def _fig_lvdt_bode(x, model, diss, label, fig_id, figures_dir, saved):
    f = np.logspace(1, 5, 161)
    ha, hb = _phasor_sweep(f, x, "meter")
    fig, ax = _new_figure(2, 1, height=5.5)
    for h, name, c in ((ha, "V_a / V_exc", "tab:green"), (hb, "V_b / V_exc", "tab:blue")):
        ax[0, 0].semilogx(f, 20 * np.log10(np.abs(h)), color=c, label=f"{name} (phasor sweep)")
        ax[1, 0].semilogx(f, np.degrees(np.angle(h)), color=c, label=name,
                          ls="-" if c == "tab:green" else "--")
    for key, c in (("va", "tab:green"), ("vb", "tab:blue")):
        mag = 20 * np.log10(model[f"{key}_rms_v"] / EXCITATION_RMS_V)
        ax[0, 0].plot(CARRIER_HZ, mag, "o", color=c, mfc="none", ms=9)
        ax[1, 0].plot(CARRIER_HZ, model[f"{key}_phase_deg"], "o", color=c, mfc="none", ms=9)
        dmag = 20 * np.log10(diss[f"{key}_rms_v"] / EXCITATION_RMS_V)
        ax[0, 0].plot(CARRIER_HZ, dmag, "x", color="k", ms=7)
        if key == "vb" and abs(model["vb_rms_v"] - model["va_rms_v"]) < 1e-3:
            continue  # at null A and B coincide: one label
        ax[0, 0].annotate(f"{key[1].upper()}: diss. {diss[f'{key}_rms_v']:.3f} Vrms "
                          f"({dmag:.2f} dB), ours {model[f'{key}_rms_v']:.3f} Vrms",
                          (CARRIER_HZ, dmag), xytext=(12, -14),
                          textcoords="offset points", fontsize=8)
    ax[1, 0].plot(CARRIER_HZ, diss["va_phase_deg"], "x", color="k", ms=7,
                  label="dissertation @ 3 kHz")
    ax[1, 0].annotate(f"diss. {diss['va_phase_deg']:.2f} deg; ours {model['va_phase_deg']:.3f}",
                      (CARRIER_HZ, diss["va_phase_deg"]), xytext=(12, 8),
                      textcoords="offset points", fontsize=8)
    ax[0, 0].plot([], [], "o", color="0.3", mfc="none", label="Drake time-domain fit @ 3 kHz")
    ax[0, 0].plot([], [], "x", color="k", label="dissertation @ 3 kHz")
    ax[0, 0].set_ylabel("magnitude [dB re V_exc]")
    ax[1, 0].set_ylabel("phase [deg]")
    ax[1, 0].set_xlabel("excitation frequency [Hz]")
    ax[0, 0].set_title(f"Counterpart of Fig. {fig_id[0]}: LVDT magnitude-phase output "
                       f"({label}), 10 Mohm loads", fontsize=10)
    for a in ax[:, 0]:
        a.grid(alpha=0.3, which="both")
    ax[0, 0].legend(fontsize=8, loc="lower left")
    ax[1, 0].legend(fontsize=8, loc="upper right", title="phases of A and B coincide",
                    title_fontsize=8)
    _save(fig, figures_dir, fig_id[1], saved)


def _fig_primary_current(rec, model, diss, phase, label, fig_id, figures_dir, saved):
    s = _last_periods(rec)
    t_ms = 1e3 * rec.t[s]
    fig, ax = _new_figure(2, 1, height=5.0)
    ax[0, 0].plot(t_ms, 1e3 * rec.primary_current_a[s], color="tab:red", lw=1.6,
                  label="primary current i_p (into the + terminal)")
    ax[0, 0].set_ylabel("current [mA]")
    ax[0, 0].legend(loc="lower left", fontsize=8)
    _textbox(ax[0, 0], f"ours  {model['ip_rms_ma']:.3f} mA rms, {phase:+.1f} deg\n"
             f"diss. {diss['ip_rms_ma']:.3f} mA rms")
    ax[1, 0].plot(t_ms, rec.excitation_v[s], color="0.4", lw=1.2, label="excitation V_exc")
    ax[1, 0].set_ylabel("voltage [V]")
    ax[1, 0].set_xlabel("time [ms]")
    ax[1, 0].legend(loc="lower left", fontsize=8)
    ax[0, 0].set_title(f"Counterpart of Fig. {fig_id[0]}: LVDT primary current ({label}), "
                       "Drake", fontsize=10)
    for a in ax[:, 0]:
        a.grid(alpha=0.3)
    _save(fig, figures_dir, fig_id[1], saved)


def table_2_4(duration_s: float = 0.03, accuracy: float = 1e-6, figures_dir=None) -> dict:
    """Table 2.4: LVDT fully extended (x = +1), 10 Mohm meters, 30 ms (Table 2.3)."""
    return _lvdt_table("2.4", 1.0, "fully extended",
                       (("2.9", "fig_2_9_lvdt_waveforms_extended.png"),
                        ("2.10", "fig_2_10_lvdt_magnitude_phase_extended.png"),
                        ("2.11", "fig_2_11_lvdt_primary_current_extended.png")),
                       duration_s, accuracy, figures_dir)


def table_2_6(duration_s: float = 0.03, accuracy: float = 1e-6, figures_dir=None) -> dict:
    """Table 2.6: LVDT at null (x = 0), 10 Mohm meters, 30 ms (Table 2.5)."""
    return _lvdt_table("2.6", 0.0, "at null",
                       (("2.12", "fig_2_12_lvdt_waveforms_null.png"),
                        ("2.13", "fig_2_13_lvdt_magnitude_phase_null.png"),
                        ("2.14", "fig_2_14_lvdt_primary_current_null.png")),
                       duration_s, accuracy, figures_dir)


# ------------------------------------------------------------------------------------------
# Tables 2.9 and 2.10: the simplified transient filter

def table_2_9(duration_s: float = 0.03, accuracy: float = 1e-6, figures_dir=None) -> dict:
    """Table 2.9: channel A (fully extended) relative to the excitation, at 3 kHz:
    unfiltered (LVDT into the 10 Mohm meter) and simple RC filter (output loaded by 10 Mohm).
    Magnitude = 20 log10(Va / Vexc)."""
    t_start = time.perf_counter()
    rec_u, wall_u, _ = simulate_bench("meter", 1.0, duration_s, accuracy)
    rec_f, wall_f, _ = simulate_bench("filter", 1.0, duration_s, accuracy)
    exc = _fit(rec_u, rec_u.excitation_v)[0]
    ua = _fit(rec_u, rec_u.lvdt_terminal_v[0])
    fa = _fit(rec_f, rec_f.filter_output_v[0])
    exc_f = _fit(rec_f, rec_f.excitation_v)[0]
    model = dict(unfiltered_mag_db=20 * np.log10(ua[0] / exc), unfiltered_phase_deg=ua[1],
                 simple_filter_mag_db=20 * np.log10(fa[0] / exc_f),
                 simple_filter_phase_deg=fa[1])
    su, sf = solve_steady_state(1.0, "meter"), solve_steady_state(1.0, "filter")
    vexc = np.sqrt(2.0) * EXCITATION_RMS_V
    phasor = dict(unfiltered_mag_db=20 * np.log10(abs(su.secondary_voltages_v[0]) / vexc),
                  unfiltered_phase_deg=su.phase_deg(su.secondary_voltages_v[0]),
                  simple_filter_mag_db=20 * np.log10(abs(sf.filter_output_v[0]) / vexc),
                  simple_filter_phase_deg=sf.phase_deg(sf.filter_output_v[0]))
    diss = DISSERTATION["2.9"]
    notes = (
        f"Channel A, LVDT fully extended, 3 kHz; magnitude 20 log10(Va/Vexc), phase re the "
        f"excitation. Unfiltered: LVDT into the 10 Mohm meter (Radau3); simple filter: R_f 510 "
        f"ohm + C_f 10 nF (Table 2.8) loaded by 10 Mohm, the LVDT secondary current flowing "
        f"through it (RK3). {duration_s * 1e3:g} ms each, {wall_u:.2f} s + {wall_f:.2f} s wall "
        f"(runs shared with Tables 2.4/2.10 when cached). The filter *raises* the 3 kHz "
        f"magnitude (+{model['simple_filter_mag_db'] - model['unfiltered_mag_db']:.3f} dB): "
        f"La = 40 mH with C_f resonates near 8 kHz. Model - dissertation: "
        + ", ".join(f"{k} {model[k] - diss[k]:+.3f}" for k in diss)
        + f". Complete DO-160 filter column (varistor + zener + RC, Fig. 2.21): "
        f"{COMPLETE_FILTER_2_9['mag_db']} dB, {COMPLETE_FILTER_2_9['phase_deg']} deg: not "
        "modelled here (the dissertation's chapter 3 uses only the simplified filter).")
    figures = []
    if figures_dir is not None:
        _fig_filter_bode(model, diss, figures_dir, figures)
    return dict(model=_floats(model), dissertation=_floats(diss), phasor=_floats(phasor),
                notes=notes, wall_time_s=time.perf_counter() - t_start, figures=figures)


def _fig_filter_bode(model, diss, figures_dir, saved):
    f = np.logspace(2, 5, 151)
    hu, _ = _phasor_sweep(f, 1.0, "meter")
    hf, _ = _phasor_sweep(f, 1.0, "filter")
    fig, ax = _new_figure(2, 1, height=5.5)
    for h, name, c in ((hu, "unfiltered LVDT", "tab:green"),
                       (hf, "simplified RC filter", "tab:blue")):
        ax[0, 0].semilogx(f, 20 * np.log10(np.abs(h)), color=c, label=f"{name} (phasor sweep)")
        ax[1, 0].semilogx(f, np.degrees(np.angle(h)), color=c, label=name)
    for key, c in (("unfiltered", "tab:green"), ("simple_filter", "tab:blue")):
        ax[0, 0].plot(CARRIER_HZ, model[f"{key}_mag_db"], "o", color=c, mfc="none", ms=9)
        ax[1, 0].plot(CARRIER_HZ, model[f"{key}_phase_deg"], "o", color=c, mfc="none", ms=9)
        ax[0, 0].plot(CARRIER_HZ, diss[f"{key}_mag_db"], "x", color="k", ms=7)
        ax[1, 0].plot(CARRIER_HZ, diss[f"{key}_phase_deg"], "x", color="k", ms=7)
    _textbox(ax[0, 0], "@ 3 kHz       ours     diss.\n"
             f"unfiltered  {model['unfiltered_mag_db']:7.3f}  {diss['unfiltered_mag_db']:7.3f} dB\n"
             f"simple flt. {model['simple_filter_mag_db']:7.3f}  "
             f"{diss['simple_filter_mag_db']:7.3f} dB\n"
             f"complete filter (not modelled): {COMPLETE_FILTER_2_9['mag_db']} dB",
             loc="lower right")
    _textbox(ax[1, 0], "@ 3 kHz       ours     diss.\n"
             f"unfiltered  {model['unfiltered_phase_deg']:7.3f}  "
             f"{diss['unfiltered_phase_deg']:7.3f} deg\n"
             f"simple flt. {model['simple_filter_phase_deg']:7.3f}  "
             f"{diss['simple_filter_phase_deg']:7.3f} deg\n"
             f"complete filter (not modelled): {COMPLETE_FILTER_2_9['phase_deg']} deg",
             loc="lower left")
    ax[0, 0].set_ylim(-80, 5)
    ax[0, 0].plot([], [], "o", color="0.3", mfc="none", label="Drake time-domain fit @ 3 kHz")
    ax[0, 0].plot([], [], "x", color="k", label="dissertation Table 2.9")
    ax[0, 0].set_ylabel("magnitude V_a/V_exc [dB]")
    ax[1, 0].set_ylabel("phase [deg]")
    ax[1, 0].set_xlabel("frequency [Hz]")
    ax[0, 0].set_title("Counterpart of Fig. 2.27: unfiltered LVDT and simplified filter "
                       "response\n(channel A, fully extended, 10 Mohm load; phasor sweep, "
                       "Drake fits at 3 kHz)", fontsize=10)
    for a in ax[:, 0]:
        a.grid(alpha=0.3, which="both")
    ax[0, 0].legend(fontsize=8, loc="upper left")
    _save(fig, figures_dir, "fig_2_27_filter_response.png", saved)


def table_2_10(duration_s: float = 0.03, accuracy: float = 1e-6, figures_dir=None) -> dict:
    """Table 2.10: Va, Vb (rms) at the simple filter output, fully extended, 10 Mohm load."""
    t_start = time.perf_counter()
    rec, wall, _ = simulate_bench("filter", 1.0, duration_s, accuracy)
    fa, fb = _fit(rec, rec.filter_output_v[0]), _fit(rec, rec.filter_output_v[1])
    model = dict(va_rms_v=fa[0], vb_rms_v=fb[0])
    ss = solve_steady_state(1.0, "filter")
    phasor = dict(va_rms_v=ss.rms(ss.filter_output_v[0]), vb_rms_v=ss.rms(ss.filter_output_v[1]))
    diss = DISSERTATION["2.10"]
    ta, tb = _fit(rec, rec.lvdt_terminal_v[0]), _fit(rec, rec.lvdt_terminal_v[1])
    notes = (
        f"Simple RC filter output (10 Mohm load), LVDT fully extended, Drake RK3, "
        f"{duration_s * 1e3:g} ms in {wall:.2f} s wall. Phase of both channels "
        f"{fa[1]:+.3f} deg re the excitation. Model vs dissertation: Va "
        f"{_rel_pct(fa[0], diss['va_rms_v']):+.3f} %, Vb "
        f"{_rel_pct(fb[0], diss['vb_rms_v']):+.3f} %. "
        f"With the filter attached the LVDT terminals carry {ta[0]:.3f} / {tb[0]:.3f} Vrms. "
        f"Other columns of Table 2.10: unfiltered output 2.625 / 0.873 Vrms (Table 2.4, ours in "
        f"'2.4'); complete filter {COMPLETE_FILTER_2_10['va_rms_v']} / "
        f"{COMPLETE_FILTER_2_10['vb_rms_v']} Vrms: not modelled.")
    figures = []
    if figures_dir is not None:
        rec_u, _, _ = simulate_bench("meter", 1.0, duration_s, accuracy)
        _fig_filter_waveforms(rec_u, rec, model, diss, figures_dir, figures)
    return dict(model=_floats(model), dissertation=_floats(diss), phasor=_floats(phasor),
                notes=notes, wall_time_s=time.perf_counter() - t_start, figures=figures)


def _fig_filter_waveforms(rec_u, rec_f, model, diss, figures_dir, saved):
    s = _last_periods(rec_f)
    t_ms = 1e3 * rec_f.t[s]
    fig, ax = _new_figure(2, 1, height=5.4)
    for k, name in ((0, "A"), (1, "B")):
        a = ax[k, 0]
        a.plot(t_ms, rec_u.lvdt_terminal_v[k][s], color="tab:green", lw=1.4,
               label=f"unfiltered V_{name.lower()} (10 Mohm)")
        a.plot(t_ms, rec_f.filter_output_v[k][s], color="tab:blue", lw=1.4,
               label=f"simple filter output V_{name.lower()}")
        a.set_ylabel(f"channel {name} [V]")
        a.grid(alpha=0.3)
        a.legend(loc="lower left", fontsize=8)
        key = f"v{name.lower()}_rms_v"
        _textbox(a, f"filter out: ours {model[key]:.3f} Vrms, diss. {diss[key]:.3f}")
    ax[1, 0].set_xlabel("time [ms]")
    ax[0, 0].set_title("Counterpart of Fig. 2.26 / Table 2.10: unfiltered LVDT vs simplified "
                       "filter output (fully extended), Drake", fontsize=10)
    _save(fig, figures_dir, "fig_2_26_filter_waveforms_extended.png", saved)


# ------------------------------------------------------------------------------------------
# Table 3.4: the range converter

def _ideal_opamp_line(p: RangeConverterParams):
    """Vout = m Vin + b of Fig. 3.12 with an ideal op-amp (SLOA097)."""
    gain = 1.0 + p.rf_ohm / p.rg_ohm
    m = gain * p.r2_ohm / (p.r1_ohm + p.r2_ohm)
    b = gain * p.reference_v * p.r1_ohm / (p.r1_ohm + p.r2_ohm)
    return m, b


def _resistors_for(vout_lo, vout_hi, p: RangeConverterParams, ideal: bool):
    """(R2, Rg) that put Vout(-4.5) = vout_lo and Vout(+4.5) = vout_hi (R1, Rf kept)."""
    def line(r2, rg):
        q = replace(p, r2_ohm=float(r2), rg_ohm=float(rg))
        return _ideal_opamp_line(q) if ideal else transfer_coefficients(q)[:2]

    def residual(z):
        m, b = line(z[0] * 1e3, z[1] * 1e3)
        return [m * VIN_RANGE_V[0] + b - vout_lo, m * VIN_RANGE_V[1] + b - vout_hi]

    r2, rg = fsolve(residual, [p.r2_ohm / 1e3, p.rg_ohm / 1e3], xtol=1e-12)
    return 1e3 * r2, 1e3 * rg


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
    m_id, b_id = _ideal_opamp_line(converter)
    dm, db, dr2, drg = design_resistors()
    diss = DISSERTATION["3.4"]
    r2_id, rg_id = _resistors_for(diss["vout_at_vin_min_v"], diss["vout_at_vin_max_v"],
                                  converter, ideal=True)
    r2_fg, rg_fg = _resistors_for(diss["vout_at_vin_min_v"], diss["vout_at_vin_max_v"],
                                  converter, ideal=False)
    alt = replace(converter, r2_ohm=dr2)  # eq. 3.27's unrounded R2, commercial Rg
    m_alt, b_alt, _, _ = transfer_coefficients(alt)
    m_alt_id, b_alt_id = _ideal_opamp_line(alt)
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
    return dict(model=_floats(model), dissertation=_floats(diss), notes=notes,
                wall_time_s=time.perf_counter() - t_start, figures=figures)


def _fig_range_converter(vin, vout, model, diss, ours, ideal, figures_dir, saved):
    fig, ax = _new_figure(2, 1, height=6.4, height_ratios=(1.6, 1))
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
    _textbox(a, "           ours    diss.\n"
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
    _save(fig, figures_dir, "fig_3_14_gain_offset_output.png", saved)


# ------------------------------------------------------------------------------------------
# Table 3.5: LVDT + filter + range converter over a slow ramp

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
    ss = solve_steady_state(1.0, "converter")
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
    return dict(model=_floats(model), dissertation=_floats(diss), phasor=_floats(phasor),
                notes=notes, wall_time_s=time.perf_counter() - t_start, figures=figures)


def _fig_channels_and_position(rec, figures_dir, saved):
    t_ms = 1e3 * rec.t
    fig, ax = _new_figure(2, 1, height=5.6, height_ratios=(2.2, 1))
    a = ax[0, 0]
    for k, name, c in ((0, "A", "tab:green"), (1, "B", "tab:blue")):
        a.plot(t_ms, rec.lvdt_terminal_v[k], color=c, lw=0.3, alpha=0.45)
        tc, amp, _ = _envelope(rec.t, rec.lvdt_terminal_v[k])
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
    _save(fig, figures_dir, "fig_3_7_lvdt_channels_and_position.png", saved)


def _fig_sum_difference(rec, figures_dir, saved):
    t_ms = 1e3 * rec.t
    va, vb = rec.lvdt_terminal_v
    fig, ax = _new_figure(2, 1, height=6.0)
    for a, y, name, c in ((ax[0, 0], va + vb, "V_a + V_b", "tab:purple"),
                          (ax[1, 0], va - vb, "V_a - V_b", "tab:red")):
        a.plot(t_ms, y, color=c, lw=0.3, alpha=0.45)
        tc, amp, _ = _envelope(rec.t, y)
        a.plot(1e3 * tc, amp, color=c, lw=2.0, label=f"{name}: waveform and peak")
        a.plot(1e3 * tc, -amp, color=c, lw=2.0)
        a.set_ylabel(f"{name} [V]")
        a.grid(alpha=0.3)
        a.legend(fontsize=8, loc="lower left")
        _textbox(a, f"peak {amp.min():.3f} .. {amp.max():.3f} V")
    ax[1, 0].set_xlabel("time [ms]")
    ax[0, 0].set_title("Counterpart of Fig. 3.8: sum and difference of channels A and B over "
                       "the ramp\n(10 Mohm loads, Drake: the sum stays constant, the difference "
                       "is linear in x)", fontsize=10)
    _save(fig, figures_dir, "fig_3_8_sum_and_difference.png", saved)


def _fig_filter_ramp(rec, figures_dir, saved):
    t_ms = 1e3 * rec.t
    fig, ax = _new_figure(height=4.6, width=10.5)
    a = ax[0, 0]
    for k, name, c in ((0, "A", "tab:green"), (1, "B", "tab:blue")):
        a.plot(t_ms, rec.filter_output_v[k], color=c, lw=0.3, alpha=0.55,
               label=f"filter output channel {name}")
    a.axhline(VIN_RANGE_V[1], color="k", ls="--", lw=0.9,
              label="+-4.5 V: Table 3.1 input range\n(read from the dissertation's Fig. 3.11)")
    a.axhline(VIN_RANGE_V[0], color="k", ls="--", lw=0.9)
    peak = np.max(np.abs(rec.filter_output_v[:, rec.t > 0.005]))
    peak_all = np.max(np.abs(rec.filter_output_v))
    _textbox(a, f"peak after 5 ms:  {peak:.3f} V\npeak incl. start-up: {peak_all:.3f} V",
             loc="outside lower right")
    a.set_ylim(-5.5, 5.5)
    a.set_xlabel("time [ms]")
    a.set_ylabel("filter output [V]")
    a.set_title("Counterpart of Fig. 3.11: LVDT and filter test model output over the ramp "
                "(x: -1 -> +1, 10 Mohm load), Drake", fontsize=10)
    a.grid(alpha=0.3)
    a.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    _save(fig, figures_dir, "fig_3_11_lvdt_filter_output.png", saved)


def _fig_conditioning_ramp(rec, model, diss, phasor, skip_s, figures_dir, saved):
    t_ms = 1e3 * rec.t
    y = rec.converter_output_v
    fig, ax = _new_figure(height=4.8, width=10.5)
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
    _textbox(a, f"channel A, t >= {skip_s * 1e3:g} ms\n"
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
    _save(fig, figures_dir, "fig_3_16_conditioning_output.png", saved)


# ------------------------------------------------------------------------------------------
# Table 3.8: the ADC dynamic test, sampled by the Drake systems

def _adc_test_diagram(adc: AdcParams, seed: int):
    schedule = AdcSchedule(windows=((0, 2e-3),))  # channel 0 permanently selected
    builder = DiagramBuilder()
    w = 2 * np.pi * 3000.0
    sine = builder.AddNamedSystem("test_sine", Sine(4.9, w, 0.0, 2))
    offset = builder.AddNamedSystem("test_offset", ConstantVectorSource([5.0, 5.0]))
    adder = builder.AddNamedSystem("eq_3_37", Adder(2, 2))
    builder.Connect(sine.get_output_port(0), adder.get_input_port(0))
    builder.Connect(offset.get_output_port(), adder.get_input_port(1))
    sampler = builder.AddNamedSystem("adc_sampler", AdcPairSampler(schedule, (adc, adc)))
    conv = builder.AddNamedSystem("adc_converter", AdcFrameConverter(schedule, (adc, adc), seed))
    builder.Connect(adder.get_output_port(), sampler.GetInputPort("channel0_voltages"))
    builder.Connect(sampler.GetOutputPort("frame_voltages"), conv.GetInputPort("frame_voltages"))
    period = schedule.frame_period_s
    log_codes = LogVectorOutput(conv.GetOutputPort("frame_codes"), builder, period)
    log_volts = LogVectorOutput(sampler.GetOutputPort("frame_voltages"), builder, period)
    return builder.Build(), schedule, log_codes, log_volts


def run_adc_test(duration_s: float = 0.1, adc: AdcParams = AdcParams(), seed: int = 0):
    """Simulate the Table 3.8 diagram; returns (codes (2, n), held volts (2, n), wall s).

    A publish at t = 2k ms sees the complete frame k - 1 (the sample of t = 2k ms is a
    discrete update at the start of the next step); the t = 0 publish is skipped.
    """
    check_positive("duration_s", duration_s, "s")
    diagram, schedule, log_codes, log_volts = _adc_test_diagram(adc, seed)
    frames = duration_s / schedule.frame_period_s
    if abs(frames - round(frames)) > 1e-9 or round(frames) < 1:
        raise ValueError(f"duration_s = {duration_s} must be a whole number (>= 1) of "
                         f"{schedule.frame_period_s * 1e3:g} ms frames")
    simulator = Simulator(diagram)
    t0 = time.perf_counter()
    simulator.AdvanceTo(duration_s)
    wall = time.perf_counter() - t0
    ctx = simulator.get_context()
    t = log_codes.FindLog(ctx).sample_times()
    keep = t > 0.5 * schedule.frame_period_s
    n = schedule.samples_per_frame

    def unpack(log):
        d = log.FindLog(ctx).data()[:, keep]  # (2n, frames)
        return np.vstack([d[:n].T.ravel(), d[n:].T.ravel()])

    codes, volts = unpack(log_codes), unpack(log_volts)
    if codes.shape[1] != int(round(duration_s / schedule.sample_period_s)):
        raise RuntimeError(f"expected {duration_s / schedule.sample_period_s:.0f} samples, "
                           f"got {codes.shape[1]}")
    return codes, volts, wall


_METRIC_KEYS = ("snr_db", "thd_db", "sinad_db", "sfdr_db", "enob_bits")


def table_3_8(duration_s: float = 0.1, adc: AdcParams = AdcParams(), seed: int = 0,
              figures_dir=None) -> dict:
    """Table 3.8: SNR, THD, SINAD, SFDR (positive dBc), ENOB of the eq. 3.37 test, sampled by
    the Drake AdcPairSampler (1 MSPS, channel 0 permanently selected) and converted by the
    AdcFrameConverter (Table 3.7: gain error 2 LSB, offset -0.8 LSB, non-ideal LUT)."""
    t_start = time.perf_counter()
    codes, volts, wall = run_adc_test(duration_s, adc, seed)
    met_a = spectral_metrics(codes[0], adc.sample_rate_hz, 3000.0)
    met_b = spectral_metrics(codes[1], adc.sample_rate_hz, 3000.0)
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
    return dict(model=_floats(model), dissertation=_floats(diss), datasheet=_floats(sheet),
                notes=notes, wall_time_s=time.perf_counter() - t_start, figures=figures)


def _fig_inl_dnl(adc, figures_dir, saved):
    inl, dnl = generate_inl_dnl(adc)
    fig, ax = _new_figure(2, 1, height=5.6)
    ax[0, 0].plot(np.arange(1, dnl.size + 1), dnl, color="tab:blue", lw=0.5)
    for v in (adc.dnl_min_lsb, adc.dnl_max_lsb):
        ax[0, 0].axhline(v, color="k", ls="--", lw=0.8)
    ax[0, 0].set_ylabel("DNL [LSB]")
    _textbox(ax[0, 0], f"range {dnl.min():+.3f} .. {dnl.max():+.3f} LSB\n"
             f"Table 3.6: {adc.dnl_min_lsb:+.1f} .. {adc.dnl_max_lsb:+.1f} LSB (dashed)")
    ax[1, 0].plot(np.arange(1, inl.size + 1), inl, color="tab:red", lw=0.5)
    for v in (adc.inl_min_lsb, adc.inl_max_lsb):
        ax[1, 0].axhline(v, color="k", ls="--", lw=0.8)
    ax[1, 0].set_ylabel("INL [LSB]")
    ax[1, 0].set_xlabel("output code")
    _textbox(ax[1, 0], f"range {inl.min():+.3f} .. {inl.max():+.3f} LSB\n"
             f"Table 3.6: {adc.inl_min_lsb:+.1f} .. {adc.inl_max_lsb:+.1f} LSB (dashed)")
    ax[0, 0].set_title("Counterpart of Fig. 3.25: generated DNL and INL (eqs. 3.33-3.36, "
                       f"seed {adc.inl_seed})", fontsize=10)
    for a in ax[:, 0]:
        a.grid(alpha=0.3)
    _save(fig, figures_dir, "fig_3_25_generated_dnl_inl.png", saved)


def _fig_adc_input_output(volts, codes, adc, figures_dir, saved):
    n = 1000  # 1 ms = 3 carrier periods
    t_ms = 1e-3 * np.arange(n)
    fig, ax = _new_figure(2, 1, height=5.6)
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
    _save(fig, figures_dir, "fig_3_29_adc_input_output.png", saved)


def _fig_adc_zoom(volts, codes, adc, figures_dir, saved):
    k_peak = 83  # first peak of the 3 kHz sine at 83.3 us
    s = slice(k_peak - 25, k_peak + 26)
    t_us = np.arange(codes.size)[s].astype(float)
    fig, ax = _new_figure(height=4.4)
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
    _save(fig, figures_dir, "fig_3_30_adc_output_zoom.png", saved)


def _fig_adc_spectrum(codes, met, diss, sheet, adc, figures_dir, saved):
    x = np.asarray(codes, dtype=float)
    n = x.size
    spec = np.abs(np.fft.rfft(x)) / n
    spec[1:] *= 2.0  # one-sided amplitude
    full_scale_amp = adc.max_code / 2.0
    with np.errstate(divide="ignore"):
        dbfs = 20 * np.log10(np.maximum(spec, 1e-12) / full_scale_amp)
    f_khz = np.fft.rfftfreq(n, 1.0 / adc.sample_rate_hz) / 1e3
    fig, ax = _new_figure(2, 1, height=6.4, sharex=False)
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
    _textbox(ax[0, 0], "\n".join(lines), loc="upper right", fontsize=7)
    ax[0, 0].set_title("Counterpart of Fig. 3.31: ADC model spectral response, f_in = 3 kHz\n"
                       "(Drake-sampled record, 100000 samples, rectangular window; 0 dBFS = "
                       "full-scale sine)", fontsize=10)
    _save(fig, figures_dir, "fig_3_31_adc_spectrum.png", saved)


def simulate_adc_controller(mst_s: float = 1e-7, frames: int = 2):
    """AdcController (default schedule: channel 0 for 1.2 ms, 7 dummy windows) simulated in
    Drake with the dissertation's MST; returns (t, selected_channel, data_ready)."""
    schedule = AdcSchedule(sample_period_s=mst_s)
    builder = DiagramBuilder()
    ctrl = builder.AddNamedSystem("adc_controller", AdcController(schedule))
    log_c = LogVectorOutput(ctrl.GetOutputPort("selected_channel"), builder, mst_s)
    log_r = LogVectorOutput(ctrl.GetOutputPort("data_ready"), builder, mst_s)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(frames * schedule.frame_period_s)
    ctx = simulator.get_context()
    return (log_c.FindLog(ctx).sample_times(), log_c.FindLog(ctx).data()[0],
            log_r.FindLog(ctx).data()[0])


def _fig_adc_controller(figures_dir, saved, mst_s: float = 1e-7):
    t, ch, ready = simulate_adc_controller(mst_s)
    t_ms = 1e3 * t
    fig, ax = _new_figure(2, 1, height=5.4)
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
    _save(fig, figures_dir, "fig_3_33_adc_controller_output.png", saved)


# ------------------------------------------------------------------------------------------

TABLES = {"2.4": table_2_4, "2.6": table_2_6, "2.9": table_2_9, "2.10": table_2_10,
          "3.4": table_3_4, "3.5": table_3_5, "3.8": table_3_8}


def run_all(only=None, figures_dir=None, progress=None) -> dict:
    """Run the tables (all, or the ids in ``only``) and return {table_id: result}.

    ``figures_dir``: save the figures there as PNG; ``progress``: callable taking a message.
    """
    ids = list(TABLES) if only is None else [str(i) for i in only]
    unknown = [i for i in ids if i not in TABLES]
    if unknown:
        raise ValueError(f"only = {only!r} contains unknown table ids {unknown}: choose from "
                         f"{', '.join(TABLES)}")
    results = {}
    for i in ids:
        if progress is not None:
            progress(f"Table {i} ...")
        results[i] = TABLES[i](figures_dir=figures_dir)
        if progress is not None:
            progress(f"Table {i} done in {results[i]['wall_time_s']:.1f} s")
    return results


if __name__ == "__main__":  # pragma: no cover
    out = run_all(figures_dir=sys.argv[1] if len(sys.argv) > 1 else None,
                  progress=lambda m: print(m, file=sys.stderr))
    print(json.dumps(out, indent=1))
