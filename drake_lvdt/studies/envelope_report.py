"""Files of ``drake-lvdt envelope``: heat maps, step figure, traces and the markdown report."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.colors import TwoSlopeNorm

from drake_lvdt.actuator.aero import CONDITIONS
from drake_lvdt.control import CONTROLLERS
from drake_lvdt.plots import save, subplots

REQUIRED_GAIN_MARGIN_DB = 6.0       # MIL-F-9490D / SAE AS94900
REQUIRED_PHASE_MARGIN_DEG = 45.0


def meets_requirement(row: dict) -> bool:
    """Whether a grid point is stable with the required gain and phase margins."""
    gm, pm = row["gain_margin_db"], row["phase_margin_deg"]
    return (row["stable"] and (gm is None or gm >= REQUIRED_GAIN_MARGIN_DB)
            and (pm is None or pm >= REQUIRED_PHASE_MARGIN_DEG))


def _fmt(v, spec=".2f", none="-"):
    return none if v is None else format(v, spec)


def _stat(run: dict, key: str, spec: str = ".2f") -> str:
    """A hybrid figure: its value, or over several seeds their mean [95 % interval]."""
    ci = run.get(f"{key}_ci95")
    if ci is None:
        return _fmt(run[key], spec)
    return f"{run[key]:{spec}} [{ci[0]:{spec}}, {ci[1]:{spec}}]"


def _settled(run: dict) -> str:
    if run.get("seeds", 1) == 1:
        return "yes" if run["settled"] else "no"
    lo, hi = run["settled_ci95"]
    return f"{run['settled_seeds']}/{run['seeds']} [{lo:.2f}, {hi:.2f}]"


def _run_name(run: dict) -> str:
    sensor = run["sensor"].replace(":", "_")
    return (f"{run['condition']}_{run['controller']}_{sensor}_trim{run['trim_deg']:+.0f}_"
            f"{run['amplitude_deg']:+g}deg")


def write_traces(folder: Path, runs: list[dict]) -> None:
    """One CSV per step run: t, command, surface, servo current."""
    folder.mkdir(parents=True, exist_ok=True)
    for run in runs:
        if "traces" not in run:
            continue
        tr = run["traces"]
        names = list(tr)
        np.savetxt(folder / f"{_run_name(run)}.csv", np.column_stack([tr[n] for n in names]),
                   delimiter=",", header=",".join(names), comments="", fmt="%.9g")


def _grid(rows, controller, sensor, key, conditions, trims):
    """Matrix [trim, condition] of ``key`` (NaN where missing); unstable points keep their
    (negative) value."""
    m = np.full((len(trims), len(conditions)), np.nan)
    for r in rows:
        if r["controller"] == controller and r["sensor"] == sensor and r[key] is not None:
            m[trims.index(r["trim_deg"]), conditions.index(r["condition"])] = r[key]
    return m


def heat_map(rows, grid, key: str, required: float, path: Path, title: str, unit: str):
    """Controllers (rows of panels) x sensors (columns): ``key`` over condition x trim,
    coloured around the requirement, each cell annotated; unstable cells marked."""
    conditions = [c for c in CONDITIONS if c in grid.conditions]
    trims = list(grid.trims_deg)
    fig, axes = subplots(len(grid.controllers), len(grid.sensors), squeeze=False,
                         figsize=(3.2 * len(grid.sensors) + 1, 2.4 * len(grid.controllers) + 1),
                         layout="constrained")
    span = 3.0 * required / 2.0
    grids = {(c, s): _grid(rows, c, s, key, conditions, trims)
             for c in grid.controllers for s in grid.sensors}
    values = np.concatenate([m[np.isfinite(m)] for m in grids.values()] + [np.zeros(0)])
    # one diverging scale over every panel, centred on the requirement and spanning all the
    # values: -21 dB and -2 dB do not look alike
    norm = TwoSlopeNorm(vcenter=required,
                        vmin=min(required - span, values.min(initial=required - span)),
                        vmax=max(required + span, values.max(initial=required + span)))
    for i, controller in enumerate(grid.controllers):
        for j, sensor in enumerate(grid.sensors):
            ax = axes[i][j]
            m = grids[(controller, sensor)]
            stable = _grid(rows, controller, sensor, "stable", conditions, trims)
            im = ax.imshow(m, cmap="RdYlGn", norm=norm, aspect="auto", origin="lower")
            for a in range(len(trims)):
                for b in range(len(conditions)):
                    text = "-" if np.isnan(m[a, b]) else f"{m[a, b]:.0f}"
                    if stable[a, b] == 0:
                        text += "\nunst."
                    ax.text(b, a, text, ha="center", va="center", fontsize=7)
            ax.set_xticks(range(len(conditions)), conditions, rotation=45, fontsize=7)
            ax.set_yticks(range(len(trims)), [f"{t:+.0f}" for t in trims], fontsize=7)
            if i == 0:
                ax.set_title(sensor.replace("acquisition:", "acq. "), fontsize=8)
            if j == 0:
                ax.set_ylabel(f"{CONTROLLERS[controller].label}\ntrim [deg]", fontsize=7)
    bar = fig.colorbar(im, ax=axes, shrink=0.6, label=f"{title} [{unit}] (requirement "
                                                       f"{required:g}, the yellow centre)")
    bar.ax.axhline(required, color="k", lw=1.0)
    fig.suptitle(title + " over flight condition (q rising to the right) and trim")
    return save(fig, path)


def step_figure(runs, path: Path, tail_s: float):
    """The 0.5 deg steps at 0 deg trim, ideal sensor, each controller, ground and sizing
    (``tail_s``: the window of the residual oscillation [s])."""
    steps = [r for r in runs if r["kind"] == "step" and r["trim_deg"] == 0.0
             and abs(r["amplitude_deg"]) < 5.0 and "traces" in r]
    conditions = sorted({r["condition"] for r in steps}, key=list(CONDITIONS).index)
    sensors = sorted({r["sensor"] for r in steps})
    fig, axes = subplots(len(sensors), len(conditions), squeeze=False, sharey=True,
                         figsize=(5.5 * len(conditions), 3.2 * len(sensors)))
    for i, sensor in enumerate(sensors):
        for j, condition in enumerate(conditions):
            ax = axes[i][j]
            for r in steps:
                if r["condition"] != condition or r["sensor"] != sensor:
                    continue
                entry = CONTROLLERS[r["controller"]]
                ax.plot(r["traces"]["t_s"], r["traces"]["surface_deg"], color=entry.color,
                        label=f"{entry.label} (p-p last {tail_s:g} s "
                              f"{r['tail_peak_to_peak_deg']:.3f} deg"
                              + (f", mean of {r['seeds']} seeds; the first seed's trace"
                                 if r.get("seeds", 1) > 1 else "") + ")", lw=1)
            ax.set_title(f"{condition}, {sensor}", fontsize=9)
            ax.set_xlabel("t [s]")
            ax.set_ylabel("surface [deg]")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6, loc="lower right")
    fig.suptitle("0.5 deg step at 0 deg trim (hybrid simulation)")
    return save(fig, path)


def figures(out: Path, rows, runs, grid, tail_s: float) -> list[str]:
    paths = [heat_map(rows, grid, "gain_margin_db", REQUIRED_GAIN_MARGIN_DB,
                      out / "envelope_gain_margin.png", "gain margin", "dB"),
             heat_map(rows, grid, "phase_margin_deg", REQUIRED_PHASE_MARGIN_DEG,
                      out / "envelope_phase_margin.png", "phase margin", "deg"),
             step_figure(runs, out / "envelope_small_steps.png", tail_s)]
    return [str(p) for p in paths]


def summary(rows, grid) -> list[dict]:
    """Per controller and sensor: the worst margins over the grid and where."""
    out = []
    for controller in grid.controllers:
        for sensor in grid.sensors:
            sel = [r for r in rows if r["controller"] == controller and r["sensor"] == sensor]
            gm = min(sel, key=lambda r: np.inf if r["gain_margin_db"] is None
                     else r["gain_margin_db"])
            pm = min(sel, key=lambda r: np.inf if r["phase_margin_deg"] is None
                     else r["phase_margin_deg"])
            out.append({"controller": controller, "sensor": sensor,
                        "stable_points": sum(r["stable"] for r in sel), "points": len(sel),
                        "min_gain_margin_db": gm["gain_margin_db"],
                        "at_gain": f"{gm['condition']} {gm['trim_deg']:+.0f}",
                        "min_phase_margin_deg": pm["phase_margin_deg"],
                        "at_phase": f"{pm['condition']} {pm['trim_deg']:+.0f}",
                        "min_disk_margin": min(r["disk_margin"] or 0.0 for r in sel),
                        "max_sensitivity_db": max(r["sensitivity_peak_db"] for r in sel),
                        "min_bandwidth_hz": min((r["bandwidth_hz"] for r in sel
                                                 if r["bandwidth_hz"] is not None),
                                                default=None),
                        "meets": all(meets_requirement(r) for r in sel)})
    return out


def markdown(rows, runs, grid, tail_s: float) -> str:
    q = {r["condition"]: r["dynamic_pressure_pa"] for r in rows}
    lines = ["# Flight-envelope margins", "",
             f"Linear sampled-data loop broken at the plant input (servo current), "
             f"{len(rows)} points: conditions "
             + ", ".join(f"{c} ({q[c]:.0f} Pa)" for c in CONDITIONS if c in q)
             + f"; trims {', '.join(f'{t:+g}' for t in grid.trims_deg)} deg; sensors "
             + ", ".join(grid.sensors) + f". Requirement: GM >= {REQUIRED_GAIN_MARGIN_DB:g} dB "
             f"and PM >= {REQUIRED_PHASE_MARGIN_DEG:g} deg at every point (MIL-F-9490D). "
             "Unstable loops carry negative margins.", "",
             "| controller | sensor | stable | min GM [dB] (where) | min PM [deg] (where) | "
             "min disk margin | max abs(S) [dB] | min bandwidth [Hz] | meets 6 dB / 45 deg |",
             "|---|---|---|---|---|---|---|---|---|"]
    for s in summary(rows, grid):
        lines.append(f"| {s['controller']} | {s['sensor']} | {s['stable_points']}/{s['points']} "
                     f"| {_fmt(s['min_gain_margin_db'])} ({s['at_gain']}) | "
                     f"{_fmt(s['min_phase_margin_deg'], '.1f')} ({s['at_phase']}) | "
                     f"{s['min_disk_margin']:.2f} | {s['max_sensitivity_db']:.1f} | "
                     f"{_fmt(s['min_bandwidth_hz'])} | {'yes' if s['meets'] else 'no'} |")
    lines += ["", "## Gain margin [dB] by condition, worst over trims and sensors", "",
              "| controller | " + " | ".join(c for c in CONDITIONS if c in q) + " |",
              "|---|" + "---|" * len(q)]
    for controller in grid.controllers:
        cells = []
        for c in (c for c in CONDITIONS if c in q):
            sel = [r for r in rows if r["controller"] == controller and r["condition"] == c]
            worst = min((r["gain_margin_db"] for r in sel if r["gain_margin_db"] is not None),
                        default=None)
            cells.append(_fmt(worst) + ("" if all(r["stable"] for r in sel) else " (unstable)"))
        lines.append(f"| {controller} | " + " | ".join(cells) + " |")
    lines += ["", "## Hybrid simulation at the corners", "",
              "Steps: overshoot, 1 % settling, peak to peak over the last "
              f"{tail_s:g} s (and its dominant frequency), the linear model's overshoot and "
              "settling beside. A run through the acquisition chain draws noise: its figures "
              "are the mean over its seeds [95 % t interval], over the seeds where the "
              "figure is defined (settling: those that settled; frequency: those that "
              "oscillate), and 'settled' the count with its Clopper-Pearson interval; a run "
              "with the ideal sensor is deterministic and run once.", "",
              "| condition | sensor | controller | trim [deg] | step [deg] | seeds | settled | "
              "settling [s] | overshoot [%] | p-p last 0.5 s [deg] | at [Hz] | linear: stable, "
              "overshoot [%], settling [s] |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in (r for r in runs if r["kind"] == "step"):
        lin = ("stable" if r.get("linear_stable") else "UNSTABLE")
        if "linear_overshoot_pct" in r and r.get("linear_stable"):
            lin += f", {_fmt(r['linear_overshoot_pct'])}, {_fmt(r['linear_settling_time_s'], '.3f')}"
        lines.append(f"| {r['condition']} | {r['sensor']} | {r['controller']} | "
                     f"{r['trim_deg']:+.0f} | {r['amplitude_deg']:+g} | {r.get('seeds', 1)} | "
                     f"{_settled(r)} | {_stat(r, 'settling_time_s', '.3f')} | "
                     f"{_stat(r, 'overshoot_pct')} | {_stat(r, 'tail_peak_to_peak_deg', '.4f')} | "
                     f"{_stat(r, 'tail_frequency_hz', '.1f')} | {lin} |")
    lines += ["", "Sines at 0 deg trim, 0.5 deg: closed-loop gain and phase, hybrid beside "
              "linear (over several seeds: mean [95 % t interval]).", "",
              "| condition | sensor | controller | f [Hz] | seeds | hybrid [dB] | linear [dB] | "
              "hybrid [deg] | linear [deg] | residual [deg rms] |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for r in (r for r in runs if r["kind"] == "sine"):
        lines.append(f"| {r['condition']} | {r['sensor']} | {r['controller']} | "
                     f"{r['freq_hz']:g} | {r.get('seeds', 1)} | {_stat(r, 'gain_db', '+.2f')} | "
                     f"{r['linear_gain_db']:+.2f} | {_stat(r, 'phase_deg', '+.1f')} | "
                     f"{r['linear_phase_deg']:+.1f} | {_stat(r, 'residual_rms_deg', '.4f')} |")
    lines += ["", "Figures: envelope_gain_margin.png, envelope_phase_margin.png, "
              "envelope_small_steps.png; traces of every step in traces/.", ""]
    return "\n".join(lines)
