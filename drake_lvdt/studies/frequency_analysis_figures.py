"""Figures of the frequency analysis (PNG): Bode and Nyquist of the open loop, the closed loop
with the simulated points, the plant under each friction treatment, and the small-step check."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from drake_lvdt.plots import subplots as _subplots

SENSOR_STYLE = {"ideal": dict(color="k", ls="-"), "acquisition": dict(color="tab:blue", ls="--")}
POINT_STYLE = {"ideal": dict(color="k", marker="o"),
               "oversampling_averaging": dict(color="tab:blue", marker="s"),
               "synchronous": dict(color="tab:green", marker="^")}


def _db(h):
    return 20.0 * np.log10(np.abs(h))


def _phase(h):
    return np.degrees(np.unwrap(np.angle(h)))


def _label(sensor: str) -> str:
    return "ideal sensor" if sensor == "ideal" else "acquisition (1 frame + 1.2 ms window)"


def plot_open_loop_bode(freq_hz, loops: dict, metrics: dict, path: Path, title: str = ""):
    """|L| and arg L for each sensor model, with the crossovers and margins marked."""
    fig, (am, ap) = _subplots(2, 1, sharex=True, figsize=(8, 7))
    for name, loop in loops.items():
        L = loop.L(freq_hz)
        st = SENSOR_STYLE.get(name, {})
        am.semilogx(freq_hz, _db(L), label=_label(name), **st)
        ap.semilogx(freq_hz, _phase(L), **st)
        m = metrics[name]
        for g in m["gain_crossovers"]:
            am.plot(g["freq_hz"], 0.0, "o", color=st.get("color"), mfc="none")
        for p in m["phase_crossovers"]:
            am.plot(p["freq_hz"], p["gain_db"], "v", color=st.get("color"))
            am.annotate(f"GM {p['gain_margin_db']:+.1f} dB", (p["freq_hz"], p["gain_db"]),
                        textcoords="offset points", xytext=(5, 5), fontsize=8,
                        color=st.get("color"))
    for k in range(-3, 1):
        ap.axhline(-180 + 360 * k, color="r", lw=0.6, ls=":")
    am.axhline(0.0, color="r", lw=0.6, ls=":")
    am.set_ylabel("|L| [dB]")
    ap.set_ylabel("arg L [deg]")
    ap.set_xlabel("frequency [Hz]")
    am.legend(loc="lower left", fontsize=8)
    am.set_title(title or "open loop L(z) = C_pid H_sensor G_zoh, broken at the rod error")
    for a in (am, ap):
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def plot_nyquist(freq_hz, loops: dict, path: Path, title: str = ""):
    """L(e^{jwT}) for w from 0 to the Nyquist frequency (and its mirror), with -1 and the
    unit circle; two panels: the whole curve and a zoom around -1."""
    fig, axes = _subplots(1, 2, figsize=(11, 5))
    for ax, lim in zip(axes, (12.0, 2.0)):
        for name, loop in loops.items():
            L = loop.L(freq_hz)
            st = SENSOR_STYLE.get(name, {})
            ax.plot(L.real, L.imag, label=_label(name), **st)
            ax.plot(L.real, -L.imag, color=st.get("color"), lw=0.5, alpha=0.5)
        th = np.linspace(0, 2 * np.pi, 200)
        ax.plot(np.cos(th), np.sin(th), color="grey", lw=0.5)
        ax.plot(-1, 0, "r+", ms=12, mew=2)
        ax.set_aspect("equal", adjustable="box")
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("Re L")
        ax.set_ylabel("Im L")
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
    axes[0].set_title(title or "Nyquist plot of L (thin: negative frequencies)")
    axes[1].set_title("zoom around -1")
    axes[0].legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def plot_closed_loop(freq_hz, loops: dict, points: list, path: Path, title: str = ""):
    """|T|, arg T (surface command -> surface angle) of the linear model for each sensor
    model, the simulated points on top, and |S|."""
    fig, (am, ap, asens) = _subplots(3, 1, sharex=True, figsize=(8, 9))
    for name, loop in loops.items():
        T = loop.T(freq_hz)
        st = SENSOR_STYLE.get(name, {})
        am.semilogx(freq_hz, _db(T), label=f"linear, {_label(name)}", **st)
        ap.semilogx(freq_hz, _phase(T), **st)
        asens.semilogx(freq_hz, _db(loop.S(freq_hz)), **st)
    for p in points:
        key = p["algorithm"] or "ideal"
        st = POINT_STYLE.get(key, {})
        lab = f"simulated, {key}"
        if lab in am.get_legend_handles_labels()[1]:
            lab = None
        am.semilogx(p["freq_hz"], p["sim_gain_db"], ls="none", mfc="none", label=lab, **st)
        ap.semilogx(p["freq_hz"], _continue_phase(p["sim_phase_deg"], p["linear_phase_deg"]),
                    ls="none", mfc="none", **st)
    am.set_ylabel("|T| [dB]")
    ap.set_ylabel("arg T [deg]")
    asens.set_ylabel("|S| [dB]")
    asens.set_xlabel("frequency [Hz]")
    am.set_ylim(-20, 15)
    am.legend(loc="lower left", fontsize=8)
    am.set_title(title or "closed loop: surface command -> surface angle (0 deg trim)")
    for a in (am, ap, asens):
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def _continue_phase(sim_deg: float, ref_deg: float) -> float:
    """The simulated phase moved by whole turns next to the unwrapped linear one."""
    return sim_deg + 360.0 * np.round((ref_deg - sim_deg) / 360.0)


def plot_plant_friction(freq_hz, plants: dict, path: Path):
    """Rod position per servo current, G(jw), under each friction treatment (and trims)."""
    fig, (am, ap) = _subplots(2, 1, sharex=True, figsize=(8, 7))
    for label, plant in plants.items():
        G = plant.frequency_response(freq_hz)[:, 0]
        am.semilogx(freq_hz, _db(G), label=label)
        ap.semilogx(freq_hz, _phase(G))
    am.set_ylabel("|x_rod / i| [dB in/mA]")
    ap.set_ylabel("phase [deg]")
    ap.set_xlabel("frequency [Hz]")
    am.legend(fontsize=8)
    am.set_title("linearised actuator: rod position per servo current")
    for a in (am, ap):
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def plot_step_check(lin_t, lin_y, sim, path: Path, amplitude_deg: float):
    """Small surface step: linear sampled-data model against the hybrid simulation."""
    fig, ax = _subplots(figsize=(8, 4.5))
    if sim is not None:
        ax.plot(sim.t - sim.config.command.start_s, sim.surface_deg, "k", lw=1.0,
                label="hybrid simulation (ideal sensor)")
    ax.plot(lin_t, lin_y, "r--", lw=1.0, label="linear sampled-data model")
    ax.axhline(amplitude_deg, color="grey", lw=0.5)
    ax.set_xlim(0, 0.4)
    ax.set_ylim(-0.2 * amplitude_deg, 2.0 * amplitude_deg)
    ax.set_xlabel("time after the step [s]")
    ax.set_ylabel("surface angle [deg]")
    ax.set_title(f"{amplitude_deg} deg surface step from rest at 0 deg")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)

