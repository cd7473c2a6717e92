"""Chapter 2's tables of the analog front end (Tables 2.4, 2.6, 2.9, 2.10 and Figs. 2.9-2.14,
2.26-2.27), re-measured in Drake time-domain simulations.

Every table function runs the circuit the way the dissertation measured it (a transient
simulation from rest, read once the start-up transient has decayed; conventions in
``studies.common``) and returns

    {"model": {...}, "dissertation": {...}, "phasor": {...}, "notes": "...",
     "wall_time_s": float, "figures": [png paths]}

``model`` holds the Drake result, ``dissertation`` the printed numbers
(``studies.reference``), ``phasor`` the independent steady-state solution
(``sensor.phasor.solve_steady_state``: same circuit, other method).
"""

from __future__ import annotations

import time

import numpy as np

from drake_lvdt.sensor.phasor import solve_steady_state
from drake_lvdt.sensor.transient_filter import TransientFilterParams
from drake_lvdt.studies import common
from drake_lvdt.studies.common import CARRIER_HZ, EXCITATION_RMS_V, FIT_PERIODS, simulate_bench
from drake_lvdt.studies.reference import COMPLETE_FILTER_2_9, COMPLETE_FILTER_2_10, DISSERTATION


# --- Tables 2.4 and 2.6: the LVDT into 10 Mohm meters ---------------------------------------

def _lvdt_table(table_id, x, label, fig_ids, duration_s, accuracy, figures_dir):
    t_start = time.perf_counter()
    rec, wall, integ = simulate_bench("meter", x, duration_s, accuracy)
    va = common.fit(rec, rec.lvdt_terminal_v[0])
    vb = common.fit(rec, rec.lvdt_terminal_v[1])
    ip = common.fit(rec, rec.primary_current_a)
    model = dict(va_rms_v=va[0], va_phase_deg=va[1], vb_rms_v=vb[0], vb_phase_deg=vb[1],
                 ip_rms_ma=1e3 * ip[0])
    ss = solve_steady_state(x, "meter")
    v = ss.secondary_voltages_v
    phasor = dict(va_rms_v=ss.rms(v[0]), va_phase_deg=ss.phase_deg(v[0]),
                  vb_rms_v=ss.rms(v[1]), vb_phase_deg=ss.phase_deg(v[1]),
                  ip_rms_ma=1e3 * ss.rms(ss.primary_current_a))
    diss = DISSERTATION[table_id]
    amp_keys = ("va_rms_v", "vb_rms_v", "ip_rms_ma")
    dev = ", ".join(f"{k} {common.rel_pct(model[k], diss[k]):+.3f} %" for k in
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
        f"{max(abs(common.rel_pct(model[k], phasor[k])) for k in amp_keys):.1e} %. "
        "Expected (datasheet) column: Va 2.625/1.750, Vb 0.875/1.750 Vrms, phase < 15 deg, "
        "ip < 7 mA rms.")
    figures = []
    if figures_dir is not None:
        _fig_lvdt_waveforms(rec, model, diss, label, fig_ids[0], figures_dir, figures)
        _fig_lvdt_bode(x, model, diss, label, fig_ids[1], figures_dir, figures)
        _fig_primary_current(rec, model, diss, ip[1], label, fig_ids[2], figures_dir, figures)
    return dict(model=common.floats(model), dissertation=common.floats(diss), phasor=common.floats(phasor),
                notes=notes, wall_time_s=time.perf_counter() - t_start, figures=figures)


def _fig_lvdt_waveforms(rec, model, diss, label, fig_id, figures_dir, saved):
    s = common.last_periods(rec)
    t_ms = 1e3 * rec.t[s]
    fig, ax = common.new_figure()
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
    common.textbox(ax, f"          ours    diss.\nVa [Vrms] {model['va_rms_v']:.3f}  "
             f"{diss['va_rms_v']:.3f}"
             f"\nVb [Vrms] {model['vb_rms_v']:.3f}  {diss['vb_rms_v']:.3f}"
             f"\nphase [deg] {model['va_phase_deg']:.2f}  {diss['va_phase_deg']:.2f}")
    common.save(fig, figures_dir, fig_id[1], saved)


def _fig_lvdt_bode(x, model, diss, label, fig_id, figures_dir, saved):
    f = np.logspace(1, 5, 161)
    ha, hb = common.phasor_sweep(f, x, "meter")
    fig, ax = common.new_figure(2, 1, height=5.5)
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
    common.save(fig, figures_dir, fig_id[1], saved)


def _fig_primary_current(rec, model, diss, phase, label, fig_id, figures_dir, saved):
    s = common.last_periods(rec)
    t_ms = 1e3 * rec.t[s]
    fig, ax = common.new_figure(2, 1, height=5.0)
    ax[0, 0].plot(t_ms, 1e3 * rec.primary_current_a[s], color="tab:red", lw=1.6,
                  label="primary current i_p (into the + terminal)")
    ax[0, 0].set_ylabel("current [mA]")
    ax[0, 0].legend(loc="lower left", fontsize=8)
    common.textbox(ax[0, 0], f"ours  {model['ip_rms_ma']:.3f} mA rms, {phase:+.1f} deg\n"
             f"diss. {diss['ip_rms_ma']:.3f} mA rms")
    ax[1, 0].plot(t_ms, rec.excitation_v[s], color="0.4", lw=1.2, label="excitation V_exc")
    ax[1, 0].set_ylabel("voltage [V]")
    ax[1, 0].set_xlabel("time [ms]")
    ax[1, 0].legend(loc="lower left", fontsize=8)
    ax[0, 0].set_title(f"Counterpart of Fig. {fig_id[0]}: LVDT primary current ({label}), "
                       "Drake", fontsize=10)
    for a in ax[:, 0]:
        a.grid(alpha=0.3)
    common.save(fig, figures_dir, fig_id[1], saved)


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


# --- Tables 2.9 and 2.10: the simplified transient filter -----------------------------------

def table_2_9(duration_s: float = 0.03, accuracy: float = 1e-6, figures_dir=None) -> dict:
    """Table 2.9: channel A (fully extended) relative to the excitation, at 3 kHz:
    unfiltered (LVDT into the 10 Mohm meter) and simple RC filter (output loaded by 10 Mohm).
    Magnitude = 20 log10(Va / Vexc)."""
    t_start = time.perf_counter()
    rec_u, wall_u, _ = simulate_bench("meter", 1.0, duration_s, accuracy)
    rec_f, wall_f, _ = simulate_bench("filter", 1.0, duration_s, accuracy)
    exc = common.fit(rec_u, rec_u.excitation_v)[0]
    ua = common.fit(rec_u, rec_u.lvdt_terminal_v[0])
    fa = common.fit(rec_f, rec_f.filter_output_v[0])
    exc_f = common.fit(rec_f, rec_f.excitation_v)[0]
    model = dict(unfiltered_mag_db=20 * np.log10(ua[0] / exc), unfiltered_phase_deg=ua[1],
                 simple_filter_mag_db=20 * np.log10(fa[0] / exc_f),
                 simple_filter_phase_deg=fa[1])
    su = solve_steady_state(1.0, "meter")
    sf = solve_steady_state(1.0, "filter", flt=TransientFilterParams())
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
    return dict(model=common.floats(model), dissertation=common.floats(diss), phasor=common.floats(phasor),
                notes=notes, wall_time_s=time.perf_counter() - t_start, figures=figures)


def _fig_filter_bode(model, diss, figures_dir, saved):
    f = np.logspace(2, 5, 151)
    hu, _ = common.phasor_sweep(f, 1.0, "meter")
    hf, _ = common.phasor_sweep(f, 1.0, "filter")
    fig, ax = common.new_figure(2, 1, height=5.5)
    for h, name, c in ((hu, "unfiltered LVDT", "tab:green"),
                       (hf, "simplified RC filter", "tab:blue")):
        ax[0, 0].semilogx(f, 20 * np.log10(np.abs(h)), color=c, label=f"{name} (phasor sweep)")
        ax[1, 0].semilogx(f, np.degrees(np.angle(h)), color=c, label=name)
    for key, c in (("unfiltered", "tab:green"), ("simple_filter", "tab:blue")):
        ax[0, 0].plot(CARRIER_HZ, model[f"{key}_mag_db"], "o", color=c, mfc="none", ms=9)
        ax[1, 0].plot(CARRIER_HZ, model[f"{key}_phase_deg"], "o", color=c, mfc="none", ms=9)
        ax[0, 0].plot(CARRIER_HZ, diss[f"{key}_mag_db"], "x", color="k", ms=7)
        ax[1, 0].plot(CARRIER_HZ, diss[f"{key}_phase_deg"], "x", color="k", ms=7)
    common.textbox(ax[0, 0], "@ 3 kHz       ours     diss.\n"
             f"unfiltered  {model['unfiltered_mag_db']:7.3f}  {diss['unfiltered_mag_db']:7.3f} dB\n"
             f"simple flt. {model['simple_filter_mag_db']:7.3f}  "
             f"{diss['simple_filter_mag_db']:7.3f} dB\n"
             f"complete filter (not modelled): {COMPLETE_FILTER_2_9['mag_db']} dB",
             loc="lower right")
    common.textbox(ax[1, 0], "@ 3 kHz       ours     diss.\n"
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
    common.save(fig, figures_dir, "fig_2_27_filter_response.png", saved)


def table_2_10(duration_s: float = 0.03, accuracy: float = 1e-6, figures_dir=None) -> dict:
    """Table 2.10: Va, Vb (rms) at the simple filter output, fully extended, 10 Mohm load."""
    t_start = time.perf_counter()
    rec, wall, _ = simulate_bench("filter", 1.0, duration_s, accuracy)
    fa, fb = common.fit(rec, rec.filter_output_v[0]), common.fit(rec, rec.filter_output_v[1])
    model = dict(va_rms_v=fa[0], vb_rms_v=fb[0])
    ss = solve_steady_state(1.0, "filter", flt=TransientFilterParams())
    phasor = dict(va_rms_v=ss.rms(ss.filter_output_v[0]), vb_rms_v=ss.rms(ss.filter_output_v[1]))
    diss = DISSERTATION["2.10"]
    ta, tb = common.fit(rec, rec.lvdt_terminal_v[0]), common.fit(rec, rec.lvdt_terminal_v[1])
    notes = (
        f"Simple RC filter output (10 Mohm load), LVDT fully extended, Drake RK3, "
        f"{duration_s * 1e3:g} ms in {wall:.2f} s wall. Phase of both channels "
        f"{fa[1]:+.3f} deg re the excitation. Model vs dissertation: Va "
        f"{common.rel_pct(fa[0], diss['va_rms_v']):+.3f} %, Vb "
        f"{common.rel_pct(fb[0], diss['vb_rms_v']):+.3f} %. "
        f"With the filter attached the LVDT terminals carry {ta[0]:.3f} / {tb[0]:.3f} Vrms. "
        f"Other columns of Table 2.10: unfiltered output 2.625 / 0.873 Vrms (Table 2.4, ours in "
        f"'2.4'); complete filter {COMPLETE_FILTER_2_10['va_rms_v']} / "
        f"{COMPLETE_FILTER_2_10['vb_rms_v']} Vrms: not modelled.")
    figures = []
    if figures_dir is not None:
        rec_u, _, _ = simulate_bench("meter", 1.0, duration_s, accuracy)
        _fig_filter_waveforms(rec_u, rec, model, diss, figures_dir, figures)
    return dict(model=common.floats(model), dissertation=common.floats(diss), phasor=common.floats(phasor),
                notes=notes, wall_time_s=time.perf_counter() - t_start, figures=figures)


def _fig_filter_waveforms(rec_u, rec_f, model, diss, figures_dir, saved):
    s = common.last_periods(rec_f)
    t_ms = 1e3 * rec_f.t[s]
    fig, ax = common.new_figure(2, 1, height=5.4)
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
        common.textbox(a, f"filter out: ours {model[key]:.3f} Vrms, diss. {diss[key]:.3f}")
    ax[1, 0].set_xlabel("time [ms]")
    ax[0, 0].set_title("Counterpart of Fig. 2.26 / Table 2.10: unfiltered LVDT vs simplified "
                       "filter output (fully extended), Drake", fontsize=10)
    common.save(fig, figures_dir, "fig_2_26_filter_waveforms_extended.png", saved)
