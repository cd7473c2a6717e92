"""``report.md`` and the figures of ``drake-lvdt montecarlo`` (histograms, tornado, error
against temperature)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from drake_lvdt.demod import DEMODULATORS


def _f(v, fmt="{:+.3f}") -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def report_markdown(study, summary: dict) -> str:
    lines = [f"# Tolerance stack-up: {summary['method']}, {summary['loop']} loop", "",
             f"- samples: {summary['samples']} ({summary['failed_samples']} refused as "
             f"physically invalid), computed in this run: {summary['computed']}, wall "
             f"{summary['wall_s']:.1f} s",
             f"- error: {summary['error_unit']}; limit +-{summary['limit_pct']:g} %",
             f"- temperature: {summary['temperature']} degC; seed {study.seed}; noise "
             f"{study.base.acquisition.noise.rms_v:g} Vrms",
             f"- tolerance rows: {len(study.rows)}", ""]
    head = ("| demodulator | P(within 1 %) | 95 % CI | |error| p99.7 | mean | std |",
            "|---|---|---|---|---|---|")
    lines += list(head)
    tails = False
    for name, s in summary["per_algorithm"].items():
        ci = s.get("p_within_1pct_ci95")
        ci_text = f"[{ci[0]:.4f}, {ci[1]:.4f}]" if ci else "- (deterministic)"
        tail = _f(s["error_pct_p99_7"], "{:.3f}")
        if s["error_pct_p99_7"] is None and "error_pct_max_abs" in s:
            tail, tails = f"max {s['error_pct_max_abs']:.3f} *", True
        lines.append(f"| {DEMODULATORS[name].label} | {s['p_within_1pct']:.4f} | {ci_text} | "
                     f"{tail} | {_f(s['error_pct_mean'])} | "
                     f"{_f(s.get('error_pct_std'), '{:.3f}')} |")
    if tails:
        from drake_lvdt.studies.montecarlo import P99_7_SAMPLES
        lines += ["", f"\\* the largest |error| of the samples: a p99.7 needs at least "
                  f"{P99_7_SAMPLES} samples (the fewest n with 0.997^n <= 0.05, so that the "
                  f"largest of n bounds the 99.7th percentile at 95 % confidence)."]
    closed = [(n, s) for n, s in summary["per_algorithm"].items()
              if "sensor_error_pct_fs_mean" in s]
    if closed:
        lines += ["", "The sensor's own error at steady state (measured minus true rod, % of "
                  "the stroke; the loop holds the measured rod on the command, so the surface "
                  "is off by the sensor's error times the kinematics' slope, plus the loop's "
                  "own offset):", "", "| demodulator | mean | std |", "|---|---|---|"]
        lines += [f"| {DEMODULATORS[n].label} | {_f(s['sensor_error_pct_fs_mean'])} | "
                  f"{_f(s['sensor_error_pct_fs_std'], '{:.3f}')} |" for n, s in closed]
    if summary["method"] != "mc":
        lines += ["", "Per temperature (the table above is the worst temperature; in open loop "
                  "each position is linearised on its own and the one with the largest bound "
                  "is shown):", "",
                  "| demodulator | T [degC] | rod [in] | nominal | sigma (RSS) | bound |"
                  + (" corner up | corner down | noise allowance | linear bound |"
                     if summary["method"] == "wc" else ""),
                  "|---|---|---|---|---|---|" + ("---|---|---|---|" if summary["method"] == "wc"
                                                 else "")]
        for name, s in summary["per_algorithm"].items():
            for e in s["by_temperature"]:
                extra = (f" {_f(e['corner_up_pct'])} | {_f(e['corner_down_pct'])} | "
                         f"{_f(e['noise_allowance_pct'], '{:.3f}')} | "
                         f"{_f(e['linear_bound_pct'], '{:.3f}')} |"
                         if summary["method"] == "wc" else "")
                rod = "-" if e.get("position_in") is None else f"{e['position_in']:+g}"
                lines.append(f"| {DEMODULATORS[name].label} | {e['temperature_c']:g} | {rod} | "
                             f"{_f(e['error_pct_nominal'])} | {_f(e['error_pct_std'], '{:.3f}')}"
                             f" | {_f(e['error_pct_p99_7'], '{:.3f}')} |" + extra)
    ranged = [(n, s) for n, s in summary["per_algorithm"].items() if "over_temperature_range" in s]
    if ranged:
        lines += ["", "RSS with the temperature uniform over the range, as a Monte Carlo draws "
                  "it (the mean of sigma^2(T) plus the spread of the nominal; no noise):", "",
                  "| demodulator | rod [in] | sigma over the range |", "|---|---|---|"]
        for name, s in ranged:
            for e in s["over_temperature_range"]:
                rod = "-" if e["position_in"] is None else f"{e['position_in']:+g}"
                lines.append(f"| {DEMODULATORS[name].label} | {rod} | "
                             f"{_f(e['error_pct_std'], '{:.3f}')} |")
    if "end_of_life" in summary:
        lines += end_of_life_lines(summary)
    lines += ["", "## Largest contributors (share of the spread, mean over the demodulators)", ""]
    need, valid = summary["contributor_min_samples"], summary["samples"] - summary["failed_samples"]
    if valid < need:
        from drake_lvdt.studies.montecarlo import SAMPLES_PER_PARAMETER
        lines.append(f"Not estimated: the regression on {need // SAMPLES_PER_PARAMETER} "
                     f"parameters (the tolerance rows and the temperature) needs at least "
                     f"{need} valid samples per demodulator ({SAMPLES_PER_PARAMETER} per "
                     f"parameter); this run has {valid}.")
        return "\n".join(lines) + "\n"
    lines += ["| parameter | share |", "|---|---|"]
    lines += [f"| `{p}` | {s:.3f} |" for p, s in summary["top_contributors"]]
    lines += ["", "## Error budget per demodulator (top contributors)", ""]
    for name, s in summary["per_algorithm"].items():
        top = ", ".join(f"`{p}` {v:.2f}" for p, v in s["top_contributors"][:5])
        lines.append(f"- {DEMODULATORS[name].label}: {top}")
    return "\n".join(lines) + "\n"


def write_report(study, rows, summary, out: Path) -> list[str]:
    """report.md and the figures; returns the figure names."""
    from matplotlib.ticker import MaxNLocator

    from drake_lvdt.plots import save, subplots

    (out / "report.md").write_text(report_markdown(study, summary))
    saved = []
    good = [r for r in rows if not r["error"]]
    names = list(summary["per_algorithm"])
    if summary["method"] == "mc" and good:
        # histogram (shared bins), empirical distribution (its rise between the limits is
        # P(within)), error against temperature
        fig, axes = subplots(1, 3, figsize=(15, 4.4))
        errors = {n: np.array([r[f"error_pct:{n}"] for r in good]) for n in names}
        finite = np.concatenate([e[np.isfinite(e)] for e in errors.values()])
        bins = np.linspace(finite.min(), finite.max(), 41) if finite.size else 40
        t = np.array([r["temperature_c"] for r in good])
        for name, e in errors.items():
            ok = np.isfinite(e)
            entry = DEMODULATORS[name]
            axes[0].hist(e[ok], bins=bins, histtype="step", color=entry.color,
                         label=entry.label)
            axes[1].step(np.sort(e[ok]), np.arange(1, ok.sum() + 1) / ok.sum(), where="post",
                         color=entry.color, label=entry.label)
            axes[2].plot(t[ok], e[ok], ".", ms=3, color=entry.color, label=entry.label)
        for k, ax in enumerate(axes):
            for lim in (-summary["limit_pct"], summary["limit_pct"]):
                (ax.axhline if k == 2 else ax.axvline)(lim, color="k", ls="--", lw=0.8)
        axes[0].set(xlabel=f"error [{summary['error_unit']}]", ylabel="samples",
                    title=f"errors of {len(good)} samples (dashed: +-{summary['limit_pct']:g} %)")
        axes[0].yaxis.set_major_locator(MaxNLocator(integer=True))   # counts are whole
        axes[1].set(xlabel=f"error [{summary['error_unit']}]",
                    ylabel="fraction of samples below", title="empirical distribution")
        axes[2].set(xlabel="temperature [degC]", ylabel="error [%]",
                    title="error against the sample's temperature")
        axes[1].legend(fontsize=8)
        save(fig, out / "histogram_temperature.png")
        saved.append("histogram_temperature.png")
    top = summary["top_contributors"]
    if top:
        fig, ax = subplots(figsize=(8, 0.35 * len(top) + 1.2))
        labels = [p.replace("acquisition.", "") for p, _ in top][::-1]
        ax.barh(labels, [s for _, s in top][::-1], color="tab:blue")
        ax.set(xlabel="share of the spread (mean over the demodulators)",
               title=f"contributors ({summary['method']}, {summary['loop']} loop)")
        save(fig, out / "tornado.png")
        saved.append("tornado.png")
    if summary["method"] != "mc":
        fig, ax = subplots(figsize=(7, 4))
        for name in names:
            by_t = summary["per_algorithm"][name]["by_temperature"]
            t = [e["temperature_c"] for e in by_t]
            e0 = np.array([e["error_pct_nominal"] for e in by_t])
            b = np.array([e["error_pct_std"] * 3.0 for e in by_t])
            entry = DEMODULATORS[name]
            ax.errorbar(t, e0, yerr=b, color=entry.color, label=entry.label, capsize=3)
        ax.set(xlabel="temperature [degC]", ylabel="error [%] (nominal +- 3 sigma RSS)",
               title=f"error against temperature ({summary['method']})")
        ax.legend(fontsize=8)
        save(fig, out / "error_vs_temperature.png")
        saved.append("error_vs_temperature.png")
    return saved


def end_of_life_lines(summary: dict) -> list[str]:
    """The report's end-of-life block (``montecarlo_report``).

    Parameters
    ----------
    summary : dict
        The montecarlo summary (its ``end_of_life`` entry).
    """
    eol = summary["end_of_life"]
    kind = {"rss": "|e0| + 3 sigma", "wc": "linear bound |e0| + sum |s|"}.get(eol["method"])
    lines = ["", f"## End of life after {eol['age_hours']:g} h", "",
             f"{len(eol['aged_rows'])} rows aged (`tolerance/ageing.csv`: each tolerance "
             "widened by its ageing bound). "]
    if kind is None:
        lines[-1] += ("The table above is end of life; the new-part figures are the same "
                      "command without `--age-hours`.")
        return lines
    lines[-1] += f"Bound ({kind}, worst temperature and position), same sensitivities:"
    lines += ["", "| demodulator | new part | end of life |", "|---|---|---|"]
    lines += [f"| {DEMODULATORS[n].label} | {e['new_part_bound_pct']:.3f} | "
              f"{e['end_of_life_bound_pct']:.3f} |" for n, e in eol["per_algorithm"].items()]
    return lines
