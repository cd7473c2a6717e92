"""``fdi.md`` and the figures of ``drake-lvdt fdi``: the healthy campaign's false alarms and
bound, the thresholds against the healthy residuals, the minimum detectable OFC amplitude per
frequency, the other failure cases, the surrogate against the chain, the throughput."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from drake_lvdt.actuator.aero import CONDITIONS
from drake_lvdt.plots import save, subplots

#: The campaign's targets: OFC within 3 periods at 0.024 in (0.6 mm) and 0.9 mA.
TARGET_PERIODS = 3.0
TARGET_AMPLITUDE = {"in": 0.024, "mA": 0.9}
OFC_CASES = ("ofc_liquid_position", "ofc_solid_position", "ofc_liquid_current",
             "ofc_solid_current")


def _f(v, fmt="{:.3g}") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return fmt.format(v)


def _in_time(r) -> bool:
    return bool(r["detected"]) and r["periods"] is not None and r["periods"] <= TARGET_PERIODS


def minimum_detectable(detection: list[dict]) -> list[dict]:
    """Per OFC case and frequency: the smallest amplitude of the grid from which on every
    amplitude is detected within ``TARGET_PERIODS`` at every condition, and the periods the
    slowest condition took there and at the target amplitude."""
    out = []
    for case in OFC_CASES:
        mine = [r for r in detection if r["case"] == case and not r["error"]]
        for f in sorted({r["frequency_hz"] for r in mine}):
            at_f = [r for r in mine if r["frequency_hz"] == f]
            amps = sorted({r["amplitude"] for r in at_f})
            ok = {a: all(_in_time(r) for r in at_f if r["amplitude"] == a) for a in amps}
            smallest = None
            for a in reversed(amps):
                if not ok[a]:
                    break
                smallest = a

            def slowest(a):
                periods = [r["periods"] for r in at_f if r["amplitude"] == a]
                return None if any(p is None for p in periods) else max(periods)

            unit = at_f[0]["unit"]
            target = TARGET_AMPLITUDE[unit]
            at_target = [a for a in amps if a >= target]
            out.append({"case": case, "frequency_hz": f, "unit": unit,
                        "minimum_detectable": smallest,
                        "periods_at_minimum": slowest(smallest) if smallest else None,
                        "target": target,
                        "periods_at_target": slowest(at_target[0]) if at_target else None,
                        "target_met": bool(at_target) and ok[at_target[0]]
                        and all(ok[a] for a in amps if a >= target),
                        "tests_at_minimum": sorted({t for r in at_f if r["amplitude"] ==
                                                    smallest for t in r["tests"].split(",")
                                                    if t}) if smallest else []})
    return out


def _threshold_table(th: dict) -> list[str]:
    names = {round(c.q_pa, 3): n for n, c in CONDITIONS.items()}
    lines = ["| condition | q [Pa] | OFC theta_0 [in] | position theta_0 [in] |",
             "|---|---|---|---|"]
    for q, o, p in zip(th["dynamic_pressure_pa"], th["ofc_in"], th["position_in"]):
        lines.append(f"| {names.get(round(q, 3), '-')} | {q:.0f} | {o:.4f} | {p:.4f} |")
    lines += ["", f"current threshold {th['current_ma']:.3f} mA (every condition); motion "
              f"ratio kappa {th['motion_ratio']:g}; budget {th['budget_per_fh']:g} per flight "
              f"hour; {th['source']}."]
    return lines


def _other_cases(detection: list[dict]) -> list[str]:
    lines = ["| case | parameter | condition | detected | time [ms] | tests | "
             "excursion at passivation [deg] | excursion to 50 ms after [deg] | "
             "moved after passivation [deg] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in detection:
        if r["case"] in OFC_CASES:
            continue
        par = "-" if r["amplitude"] is None else f"{r['amplitude']:g} {r['unit']}"
        t = None if r["detection_time_s"] is None else 1e3 * r["detection_time_s"]
        lines.append(f"| {r['case']} | {par} | {r['condition']} | "
                     f"{'yes' if r['detected'] else 'no'} | {_f(t, '{:.0f}')} | "
                     f"{r['tests'] or '-'} | "
                     f"{_f(r.get('excursion_at_passivation_deg'), '{:.3f}')} | "
                     f"{_f(r['excursion_deg'], '{:.3f}')} | "
                     f"{_f(r.get('drift_after_passivation_deg'), '{:.3f}')} |")
    return lines


def _cost(rows, sensor=None):
    """(median CPU seconds per run, total CPU seconds, median wall seconds): CPU time where
    the rows have it (the wall time on this shared machine is CPU time over the share of
    the cores the run got)."""
    mine = [r for r in rows if not r["error"] and (sensor is None or r.get("sensor") == sensor)]
    cpu = [r.get("cpu_s") for r in mine if r.get("cpu_s") is not None]
    wall = [r["wall_s"] for r in mine]
    if not wall:
        return None, 0.0, None
    return (float(np.median(cpu)) if cpu else None, float(np.sum(cpu)) if cpu else 0.0,
            float(np.median(wall)))


def _throughput(calibration, validation, healthy, detection, result) -> list[str]:
    sur = _cost(healthy + calibration, result["campaign"]["sensor"])
    chain = _cost(validation, "chain")
    det = _cost(detection)
    lines = ["| runs | median CPU per run [s] | total CPU [s] | median wall per run [s] |",
             "|---|---|---|---|"]
    for label, c in ((f"healthy + calibration ({result['campaign']['sensor']})", sur),
                     ("validation through the chain", chain),
                     ("detection (chain, 0.238 Vrms)", det)):
        lines.append(f"| {label} | {_f(c[0], '{:.1f}')} | {c[1]:.0f} | {_f(c[2], '{:.1f}')} |")
    n = 2000
    per = {"chain": chain[0], "surrogate": sur[0] if result["campaign"]["sensor"] ==
           "surrogate" else None}
    if all(per.values()):
        lines += ["", f"{n} healthy runs of 10 s cost {n * per['chain'] / 3600:.1f} CPU hours "
                  f"through the chain and {n * per['surrogate'] / 3600:.1f} through the "
                  "surrogate at these medians: on this machine's 2 cores, alone, half that in "
                  "wall time; on a cluster of K single-threaded workers (`--scheduler`) 1/K "
                  "(the runs are independent)."]
    return lines


def report_markdown(result, calibration, validation, healthy, detection) -> str:
    h = result["healthy"]
    lines = ["# Model-based servo-loop monitoring: healthy and failure campaigns", "",
             "## Healthy campaign (false alarms)", "",
             f"- runs: {h['runs']} ({h['failed_runs']} refused), armed flight time "
             f"{h['flight_hours']:.3f} h",
             f"- false alarms: {h['false_alarms']}",
             f"- 95 % upper bound on the false-alarm rate: "
             f"{h['false_alarm_rate_upper95_per_fh']:.3g} per flight hour"
             + (" (rule of three: 3 / hours)" if h["false_alarms"] == 0 else " (Poisson)"),
             f"- sensor of the healthy and calibration runs: {result['campaign']['sensor']}; "
             f"reference runs of the detection campaign: "
             f"{sum(r['false_alarm'] for r in result['references'])} false alarms in "
             f"{len(result['references'])}", "",
             "## Thresholds (from the calibration runs)", ""]
    lines += _threshold_table(result["thresholds"])
    lines += ["", "## OFC: minimum detectable amplitude per frequency", "",
              "Within 3 periods of the onset at every condition, for the amplitude and every "
              "larger one of the grid (0.238 Vrms, nominal parts); '-' none of the grid.", "",
              "| case | f [Hz] | minimum detectable | periods there | target | periods at "
              "target | target met | tests |", "|---|---|---|---|---|---|---|---|"]
    for m in minimum_detectable(detection):
        lines.append(f"| {m['case']} | {m['frequency_hz']:g} | "
                     f"{_f(m['minimum_detectable'], '{:g}')} {m['unit']} | "
                     f"{_f(m['periods_at_minimum'], '{:.2f}')} | {m['target']:g} {m['unit']} | "
                     f"{_f(m['periods_at_target'], '{:.2f}')} | "
                     f"{'yes' if m['target_met'] else 'no'} | "
                     f"{', '.join(m['tests_at_minimum']) or '-'} |")
    lines += ["", "## Runaway, jam, open coil, LVDT failures", ""] + _other_cases(detection)
    v = result["validation"]
    if v.get("pairs", 0) >= 2:
        lines += ["", "## The surrogate against the chain (paired healthy runs)", "",
                  f"{v['pairs']} pairs, same draws and seeds.", "",
                  "| statistic | chain mean | surrogate mean | paired difference (95 % CI) |",
                  "|---|---|---|---|"]
        for key, s in v.items():
            if isinstance(s, dict) and "chain_mean" in s:
                lo, hi = s["difference_ci95"]
                lines.append(f"| {key} | {s['chain_mean']:.4g} | {s['surrogate_mean']:.4g} | "
                             f"{s['difference_mean']:+.3g} [{lo:+.3g}, {hi:+.3g}] |")
        for name in ("r", "rf"):
            k = v[f"ks_{name}"]
            lines.append(f"\nPooled per-frame {'residual' if name == 'r' else 'filtered residual'}"
                         f": Kolmogorov-Smirnov D = {k['statistic']:.4f} (p = "
                         f"{k['p_value']:.3g}) over {k['frames'][0]} and {k['frames'][1]} "
                         "frames (binned at 2 mil).")
    lines += ["", "## Throughput", ""] + _throughput(calibration, validation, healthy,
                                                      detection, result)
    lines += ["", f"Wall time of this invocation: {result['wall_s']:.0f} s (a resumed campaign "
              "counts only the runs it computed).", ""]
    return "\n".join(lines)


def _detection_figure(detection, path: Path):
    fig, axes = subplots(2, 2, figsize=(11, 8), sharey=True)
    for ax, case in zip(axes.flat, OFC_CASES):
        mine = [r for r in detection if r["case"] == case and not r["error"]]
        for f in sorted({r["frequency_hz"] for r in mine}):
            amps = sorted({r["amplitude"] for r in mine if r["frequency_hz"] == f})
            worst = []
            for a in amps:
                p = [r["periods"] for r in mine if r["frequency_hz"] == f and r["amplitude"] == a]
                worst.append(np.nan if any(x is None for x in p) else max(p))
            ax.plot(amps, worst, "o-", label=f"{f:g} Hz")
        unit = mine[0]["unit"] if mine else ""
        ax.axhline(TARGET_PERIODS, color="k", ls="--", lw=0.8)
        if unit:
            ax.axvline(TARGET_AMPLITUDE[unit], color="0.5", ls=":", lw=0.8)
        ax.set_xscale("log")
        ax.set_title(case.replace("_", " "))
        ax.set_xlabel(f"OFC amplitude [{unit}]")
        ax.set_ylabel("periods to detection (slowest condition)")
        ax.grid(True, which="both", alpha=0.3)
    axes.flat[0].legend(title="frequency", fontsize=8)
    fig.suptitle("OFC detection: periods from the onset (dashed: 3 periods; dotted: the "
                 "benchmark's minimum amplitude; missing: not detected within 3 periods)",
                 fontsize=10)
    return save(fig, path)


def _threshold_figure(result, healthy, calibration, path: Path):
    from drake_lvdt.studies.fdi import HIST_EDGES_IN, TAIL_FRACTION, crit_column

    th = result["thresholds"]
    kappa = th["motion_ratio"]
    fig, axes = subplots(1, 3, figsize=(15, 4.5))
    centres = 0.5 * (HIST_EDGES_IN[1:] + HIST_EDGES_IN[:-1])
    for name, label in (("r", "residual"), ("rf", "band-passed residual")):
        cols = [f"hist_{name}_{k:02d}" for k in range(centres.size)]
        counts = np.sum([[r[c] for c in cols] for r in healthy if not r["error"]], axis=0)
        if np.sum(counts):
            axes[0].semilogy(centres, counts / np.sum(counts) / np.diff(HIST_EDGES_IN),
                             drawstyle="steps-mid", label=f"healthy {label}")
    for q, o, p in zip(th["dynamic_pressure_pa"], th["ofc_in"], th["position_in"]):
        axes[0].axvline(o, color="tab:red", lw=0.6)
        axes[0].axvline(-o, color="tab:red", lw=0.6)
        axes[0].axvline(p, color="tab:purple", lw=0.6, ls="--")
    axes[0].set_xlabel("residual [in]")
    axes[0].set_ylabel("density [1/in]")
    axes[0].set_title("healthy residuals (clipped at +-0.06 in); thresholds per condition\n"
                      "(red: OFC theta_0, purple: position theta_0; the tests add kappa |m|)",
                      fontsize=9)
    axes[0].legend(fontsize=8)
    for ax, test, key in ((axes[1], "ofc", "ofc_in"), (axes[2], "position", "position_in")):
        for (name, cond), theta in zip(sorted(CONDITIONS.items(), key=lambda c: c[1].q_pa),
                                       th[key]):
            crit = np.sort([r[crit_column(test, kappa)] for r in calibration
                            if not r["error"] and r["condition"] == name])
            if crit.size < 2:
                continue
            survival = 1.0 - np.arange(1, crit.size + 1) / (crit.size + 1)
            line, = ax.semilogy(crit, survival, "o", ms=3, label=name)
            u = float(np.quantile(crit, 1.0 - TAIL_FRACTION))
            excess = crit[crit > u] - u
            if excess.size:
                x = np.linspace(u, max(theta, crit.max()) * 1.05, 200)
                ax.semilogy(x, TAIL_FRACTION * np.exp(-(x - u) / excess.mean()),
                            color=line.get_color(), lw=0.8)
            ax.axvline(theta, color=line.get_color(), ls=":", lw=0.8)
        ax.set_ylim(1e-10, 1.0)
        ax.set_xlabel(f"per-run critical value of the {test} test [in] (kappa {kappa:g})")
        ax.set_ylabel("fraction of runs above")
        ax.set_title(f"{test} test: calibration runs, exponential tails, thresholds (dotted)",
                     fontsize=9)
        ax.legend(fontsize=7)
    return save(fig, path)


def _surrogate_figure(validation, kappa: float, path: Path):
    from drake_lvdt.studies.fdi import HIST_EDGES_IN, crit_column

    fig, axes = subplots(1, 2, figsize=(11, 4.5))
    centres = 0.5 * (HIST_EDGES_IN[1:] + HIST_EDGES_IN[:-1])
    for sensor in ("chain", "surrogate"):
        rows = [r for r in validation if r["sensor"] == sensor and not r["error"]]
        for name, ls in (("r", "-"), ("rf", "--")):
            cols = [f"hist_{name}_{k:02d}" for k in range(centres.size)]
            counts = np.sum([[r[c] for c in cols] for r in rows], axis=0) if rows else None
            if counts is not None and np.sum(counts):
                axes[0].semilogy(centres, counts / np.sum(counts) / np.diff(HIST_EDGES_IN),
                                 ls=ls, drawstyle="steps-mid", label=f"{sensor}, {name}")
    axes[0].set_xlabel("residual [in] (r; rf band-passed)")
    axes[0].set_ylabel("density [1/in]")
    axes[0].legend(fontsize=8)
    axes[0].set_title("pooled healthy residuals, paired runs", fontsize=9)
    chain = {r["index"]: r for r in validation if r["sensor"] == "chain" and not r["error"]}
    sur = {r["index"]: r for r in validation if r["sensor"] == "surrogate" and not r["error"]}
    pairs = sorted(set(chain) & set(sur))
    for key, marker in ((crit_column("ofc", kappa), "o"),
                        (crit_column("position", kappa), "s"), ("residual_sd_in", "^")):
        a = [chain[i][key] for i in pairs]
        b = [sur[i][key] for i in pairs]
        axes[1].loglog(a, b, marker, ms=4, ls="none", label=key)
    lim = axes[1].get_xlim()
    axes[1].plot(lim, lim, "k-", lw=0.6)
    axes[1].set_xlabel("chain [in]")
    axes[1].set_ylabel("surrogate [in]")
    axes[1].legend(fontsize=8)
    axes[1].set_title("per-run statistics, paired", fontsize=9)
    return save(fig, path)


def write_report(result, calibration, validation, healthy, detection, out) -> None:
    out = Path(out)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    if detection:
        _detection_figure(detection, figures / "detection_time.png")
    if healthy and calibration:
        _threshold_figure(result, healthy, calibration, figures / "thresholds.png")
    if validation:
        _surrogate_figure(validation, result["thresholds"]["motion_ratio"],
                          figures / "surrogate.png")
    (out / "fdi.md").write_text(report_markdown(result, calibration, validation, healthy,
                                                detection))
