"""Files of ``drake-lvdt robustness``: the markdown report, the figures, the traces, the
summary the documentation's tables are generated from, and that generator.

``python -m drake_lvdt.studies.robustness_report SUMMARY [SUMMARY ...] DOC`` rewrites, in the
markdown file DOC, every block between ``<!-- robustness:NAME -->`` and
``<!-- /robustness:NAME -->`` with the table ``NAME`` of ``doc_tables(summary)`` (SUMMARY: a
run's ``robustness_summary.json``; several, runs of the same grid with different
``--controllers``, are merged by ``merge``), so the documentation's numbers are the study's,
never typed in.
"""

from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path

import numpy as np

from drake_lvdt.actuator.aero import CONDITIONS
from drake_lvdt.analysis import stiffness
from drake_lvdt.control import CONTROLLERS
from drake_lvdt.plots import save, subplots

#: The box's parameters, short names for the tables.
SHORT = {"computation_delay_s": "delay [ms]", "bulk_modulus_psi": "beta [kpsi]",
         "flow_gain_scale": "Kq", "null_pressure_gain_ratio": "Kp0 [Ps/%]",
         "pressure_gain_scale": "Kpf", "supply_pressure_psi": "Ps [psi]"}


def _fmt(v, spec=".2f", none="-"):
    return none if v is None else format(v, spec)


def point_text(point: dict | None) -> str:
    """A box point in table units (delay in ms, bulk modulus in kpsi)."""
    if not point:
        return "-"
    parts = []
    for key, label in SHORT.items():
        if key not in point:
            continue
        v = point[key]
        if key == "computation_delay_s":
            v *= 1e3
        elif key == "bulk_modulus_psi":
            v /= 1e3
        parts.append(f"{label.split(' ')[0]} {v:.4g}")
    return ", ".join(parts)


# --- summary ---------------------------------------------------------------------------------

def per_controller(rows: list[dict]) -> list[dict]:
    """Per controller: the worst of each margin over every row, where, and whether every row
    meets its requirement."""
    out = []
    for name in dict.fromkeys(r["controller"] for r in rows):
        sel = [r for r in rows if r["controller"] == name]
        entry = {"controller": name, "requirement": sel[0]["requirement"],
                 "rows": len(sel), "rows_meeting": sum(r["meets"] for r in sel),
                 "stable_rows": sum(r["stable"] for r in sel),
                 "evaluations": sum(r["evaluations"] for r in sel)}
        for key in ("gain_margin_db", "phase_margin_deg", "disk_margin"):
            r = min(sel, key=lambda r: math.inf if r[key] is None else r[key])
            entry[key] = r[key]
            entry[key + "_at"] = {"condition": r["condition"], "trim_deg": r["trim_deg"],
                                  "sensor": r["sensor"],
                                  "point": r["worst_by_margin"][key]["at"]}
        b = min(sel, key=lambda r: math.inf if r["normalised_margin"] is None
                else r["normalised_margin"])
        entry["binding"] = {k: b[k] for k in ("condition", "trim_deg", "sensor", "worst",
                                              "gain_margin_db", "phase_margin_deg",
                                              "disk_margin", "normalised_margin")}
        out.append(entry)
    return out


def summary(result: dict) -> dict:
    """What the documentation's tables need (``doc_tables``): small, committed beside the
    docs."""
    return {"controllers": per_controller(result["rows"]),
            "hybrid": result["hybrid"], "stiffness_ratios": result["stiffness_ratios"],
            "schedules": result.get("schedules", []),
            "requirements": result["requirements"], "grid": result["grid"],
            "uncertainty_set": result["uncertainty_set"]}


# --- markdown --------------------------------------------------------------------------------

def controllers_table(entries: list[dict]) -> list[str]:
    lines = ["| controller | requirement | rows meeting it | min GM [dB] (where) | min PM [deg] "
             "(where) | min disk margin (where) | binding point |",
             "|---|---|---|---|---|---|---|"]
    for e in entries:
        cells = []
        for key, spec in (("gain_margin_db", ".2f"), ("phase_margin_deg", ".1f"),
                          ("disk_margin", ".3f")):
            at = e[key + "_at"]
            cells.append(f"{_fmt(e[key], spec)} ({at['condition']} {at['trim_deg']:+g}, "
                         f"{at['sensor'].replace('acquisition:', 'acq. ')})")
        req = "6 dB / 45 deg / 0.5" if e["requirement"] == "normal" else "3 dB / 30 deg"
        b = e["binding"]
        lines.append(f"| `{e['controller']}` | {req} | {e['rows_meeting']}/{e['rows']} | "
                     + " | ".join(cells) + f" | {b['condition']} {b['trim_deg']:+g}: "
                     f"{point_text(b['worst'])} |")
    return lines


def hybrid_table(runs: list[dict], kinds=("worst_point", "degraded", "ripple")) -> list[str]:
    lines = ["| run | controller | condition | trim [deg] | sensor | friction [lbf] | "
             "p-p last 0.5 s [deg] | at [Hz] | limit cycle | max current [mA] |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in (r for r in runs if r["kind"] in kinds):
        lines.append(f"| {r['kind']} | `{r['controller']}` | {r['condition']} | "
                     f"{r['trim_deg']:+g} | {r['sensor']} | {r['friction_lbf']:g} | "
                     f"{r['tail_peak_to_peak_deg']:.5f} | {_fmt(r['tail_frequency_hz'], '.1f')} "
                     f"| {'yes' if r['limit_cycle'] else 'no'} | {r['max_current_ma']:.2f} |")
    return lines


def performance_table(runs: list[dict]) -> list[str]:
    lines = ["| controller | settling (1 %) [s] | overshoot [%] | steady-state error [% of "
             "command] | current at the limit [s] |", "|---|---|---|---|---|"]
    for r in (r for r in runs if r["kind"] == "step_30deg"):
        lines.append(f"| `{r['controller']}` | {_fmt(r['settling_time_s'], '.3f')} | "
                     f"{r['overshoot_pct']:.3f} | {r['final_error_pct']:+.4f} | "
                     f"{r['saturated_s']:.3f} |")
    return lines


def stiffness_table(ratios: list[dict]) -> list[str]:
    conditions = [c for c in CONDITIONS if any(r["condition"] == c for r in ratios)]
    lines = ["| controller | " + " | ".join(conditions) + " |",
             "|---|" + "---|" * len(conditions)]
    for name in dict.fromkeys(r["controller"] for r in ratios):
        cells = []
        for c in conditions:
            r = next(r for r in ratios if r["controller"] == name and r["condition"] == c)
            v = r[f"min_ratio_to_{stiffness.REFERENCE}_1_10_hz"]
            cells.append("-" if v is None else f"{v:.2f}")
        lines.append(f"| `{name}` | " + " | ".join(cells) + " |")
    return lines


def uncertainty_table(ranges: list[dict]) -> list[str]:
    lines = ["| parameter | low | nominal | high | unit | source |", "|---|---|---|---|---|---|"]
    for r in ranges:
        lines.append(f"| `{r['parameter']}` | {r['low']:g} | {r['nominal']:g} | "
                     f"{r['high']:g} | {r['unit']} | {r['source']} |")
    return lines


def schedule_table(points: list[dict]) -> list[str]:
    lines = ["| controller | q [Pa] | Kp [mA/in] | Kd [mA s/in] | Ki [mA/(in s)] | "
             "K [mA / 1000 psi] | high-pass [Hz] | low-pass [Hz] | error low-pass [Hz] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for p in points:
        lines.append(f"| `{p['controller']}` | {p['dynamic_pressure_pa']:.0f} | "
                     + " | ".join(f"{p[k]:.4g}" for k in (
                         "kp_ma_per_in", "kd", "ki", "gain_ma_per_kpsi", "highpass_hz",
                         "lowpass_hz", "error_lowpass_hz")) + " |")
    return lines


def doc_tables(s: dict) -> dict:
    """The documentation's tables from a summary, by name."""
    return {"uncertainty": uncertainty_table(s["uncertainty_set"]),
            "margins": controllers_table(s["controllers"]),
            "hybrid": hybrid_table(s["hybrid"]),
            "performance": performance_table(s["hybrid"]),
            "stiffness": stiffness_table(s["stiffness_ratios"]),
            "schedule": schedule_table(s.get("schedules", []))}


def markdown(result: dict) -> str:
    s = summary(result)
    tables = doc_tables(s)
    g = result["grid"]
    lines = ["# Robustness over the flight envelope and the uncertainty set", "",
             f"{len(result['rows'])} rows: conditions {', '.join(g['conditions'])}; trims "
             + ", ".join(f"{t:+g}" for t in g["trims_deg"]) + " deg; sensors "
             + ", ".join(g["sensors"]) + "; each row the worst over the box's corners and "
             f"a bounded Powell search ({g['optimiser_evaluations']} evaluations) from the "
             "worst corner. Requirements: 6 dB / 45 deg / disk margin 0.5 (MIL-F-9490D, SAE "
             "AS94900); the fallback law 3 dB / 30 deg (the failure-state figure of "
             "MIL-F-9490D was not found: 3 dB / 30 deg assumed).", "",
             "## The uncertainty set", ""] + tables["uncertainty"] + [
             "", "## Worst margins per controller", ""] + tables["margins"] + [
             "", "## Hybrid loop at the worst points", ""] + tables["hybrid"] + [
             "", "## 30 deg step at the sizing point (ideal sensor)", ""] \
        + tables["performance"] + [
             "", "## Dynamic stiffness: min over 1-10 Hz of |H/theta| / pid_tuned's "
             "(0 deg, nominal)", ""] + tables["stiffness"] + [
             "", "## Gain schedules (linear in q between the points, constant outside)",
             ""] + tables["schedule"] + [
             "", "Figures: robustness_margins.png, robustness_stiffness.png, "
             "robustness_hybrid.png; traces of every hybrid run in traces/.", ""]
    return "\n".join(lines)


# --- figures and traces -------------------------------------------------------------------------

def write_traces(folder: Path, runs: list[dict]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for k, run in enumerate(runs):
        tr = run["traces"]
        name = (f"{k:02d}_{run['kind']}_{run['controller']}_{run['condition']}_"
                f"trim{run['trim_deg']:+.0f}_{run.get('friction_lbf', 0):g}lbf.csv")
        names = list(tr)
        np.savetxt(folder / name, np.column_stack([tr[n] for n in names]), delimiter=",",
                   header=",".join(names), comments="", fmt="%.9g")


def margins_figure(rows, path: Path):
    """Normalised margin (1: the requirement) per controller over condition x trim, the worst
    over the sensors."""
    names = list(dict.fromkeys(r["controller"] for r in rows))
    conditions = [c for c in CONDITIONS if any(r["condition"] == c for r in rows)]
    trims = sorted({r["trim_deg"] for r in rows})
    fig, axes = subplots(1, len(names), squeeze=False, figsize=(3.0 * len(names) + 1, 3.6),
                         layout="constrained")
    for ax, name in zip(axes[0], names):
        m = np.full((len(trims), len(conditions)), np.nan)
        for r in rows:
            if r["controller"] == name and r["normalised_margin"] is not None:
                i, j = trims.index(r["trim_deg"]), conditions.index(r["condition"])
                m[i, j] = np.nanmin([m[i, j], r["normalised_margin"]])
        im = ax.imshow(np.clip(m, -1, 3), cmap="RdYlGn", vmin=-1, vmax=3, aspect="auto",
                       origin="lower")
        for i in range(len(trims)):
            for j in range(len(conditions)):
                ax.text(j, i, "-" if np.isnan(m[i, j]) else f"{m[i, j]:.2f}", ha="center",
                        va="center", fontsize=6)
        ax.set_xticks(range(len(conditions)), conditions, rotation=45, fontsize=7)
        ax.set_yticks(range(len(trims)), [f"{t:+g}" for t in trims], fontsize=7)
        ax.set_title(name, fontsize=8)
    fig.colorbar(im, ax=axes, shrink=0.8, label="normalised margin (>= 1 meets)")
    fig.suptitle("Worst normalised margin over the uncertainty set and the sensor models")
    return save(fig, path)


def hybrid_figure(runs, path: Path):
    sel = [r for r in runs if r["kind"] in ("worst_point", "degraded", "ripple")]
    if not sel:
        return None
    fig, axes = subplots(len(sel), 1, squeeze=False, figsize=(7, 1.9 * len(sel)))
    for ax, r in zip(axes[:, 0], sel):
        tr = r["traces"]
        ax.plot(tr["t_s"], tr["surface_deg"], lw=0.8, color=CONTROLLERS[r["controller"]].color)
        ax.plot(tr["t_s"], tr["command_deg"], lw=0.6, color="0.5", ls="--")
        ax.set_ylabel("deg", fontsize=7)
        ax.set_title(f"{r['kind']}: {r['controller']}, {r['condition']} {r['trim_deg']:+g} deg, "
                     f"{r['sensor']}, friction {r['friction_lbf']:g} lbf, p-p last 0.5 s "
                     f"{r['tail_peak_to_peak_deg']:.4f} deg", fontsize=7)
    axes[-1][0].set_xlabel("t [s]")
    return save(fig, path)


def figures(out: Path, result: dict, runs: list[dict]) -> list[str]:
    paths = [margins_figure(result["rows"], out / "robustness_margins.png"),
             stiffness.figure(result["stiffness"], out / "robustness_stiffness.png"),
             hybrid_figure(runs, out / "robustness_hybrid.png")]
    return [str(p) for p in paths if p is not None]


# --- the documentation's tables --------------------------------------------------------------------

BLOCK = re.compile(r"(<!-- robustness:(\w+) -->\n)(.*?)(<!-- /robustness:\2 -->)", re.S)


def fill_blocks(text: str, s: dict) -> str:
    """``text`` with every robustness block replaced by its table (module docstring)."""
    tables = doc_tables(s)

    def table(match):
        name = match.group(2)
        if name not in tables:
            from drake_lvdt.validation import ParameterError
            raise ParameterError("robustness block", name, "is unknown: choose one of "
                                 + ", ".join(tables))
        return match.group(1) + "\n".join(tables[name]) + "\n" + match.group(4)

    return BLOCK.sub(table, text)


def merge(summaries: list[dict]) -> dict:
    """One summary from several runs over the same grid and set with different controllers:
    a later run's controllers replace an earlier run's entries of the same controllers (its
    rows, hybrid runs and stiffness ratios); the rest is kept in order."""
    from drake_lvdt.validation import ParameterError

    out = json.loads(json.dumps(summaries[0]))
    for s in summaries[1:]:
        for key in ("requirements", "uncertainty_set"):
            if s[key] != out[key]:
                raise ParameterError("summary " + key, s[key], "differs between the runs "
                                     "merged: merge only runs of the same set")
        for key in ("conditions", "trims_deg", "sensors", "optimiser_evaluations"):
            if s["grid"][key] != out["grid"][key]:
                raise ParameterError("summary grid " + key, s["grid"][key], "differs "
                                     "between the runs merged: merge only runs of one grid")
        names = set(s["grid"]["controllers"])
        for key in ("controllers", "hybrid", "stiffness_ratios", "schedules"):
            out.setdefault(key, [])
            s = dict(s, **{key: s.get(key, [])})
            replaced = {e["controller"] for e in s[key]} & (names | {stiffness.REFERENCE})
            out[key] = [e for e in out[key] if e["controller"] not in replaced] + [
                e for e in s[key] if e["controller"] in replaced]
        out["grid"]["controllers"] = list(dict.fromkeys(out["grid"]["controllers"]
                                                        + s["grid"]["controllers"]))
    order = {n: k for k, n in enumerate(out["grid"]["controllers"])}
    order.setdefault(stiffness.REFERENCE, -1)
    for key in ("controllers", "stiffness_ratios"):
        out[key].sort(key=lambda e: order.get(e["controller"], len(order)))
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) < 2:
        print("usage: python -m drake_lvdt.studies.robustness_report SUMMARY [SUMMARY ...] "
              "DOC  (several summaries: merged, a later run's controllers replacing an "
              "earlier's)", file=sys.stderr)
        return 2
    s = merge([json.loads(Path(a).read_text()) for a in argv[:-1]])
    doc = Path(argv[-1])
    doc.write_text(fill_blocks(doc.read_text(), s))
    return 0


if __name__ == "__main__":
    sys.exit(main())
