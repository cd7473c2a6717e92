"""``drake-lvdt readings``: how the chapter-4 tables move with each reading of the text.

Sensitivity. The chapter-4 tables under ``READINGS["model"]`` (this repository's earlier
readings), under it with one choice switched to the text's (one at a time), under
``READINGS["text"]`` (all of them: the ``reproduce`` default) and under the text's with the
noise held for 1 us instead of 0.1 us (the bandwidth, which the text leaves open), beside the
dissertation's values; every figure the mean over ``seeds`` independent seeds (8 by default)
with its 95 % Student-t interval. Readings that differ only in the steady-state value share
their simulations (both values are read off each run).

Open loop. The mechanisms apart, on frames from the real chain (``make_acquisition_chain``
with the rod held at 2 in): for each noise level and each reading of the noise, the noise that
reaches the ADC (rms of the codes minus those of the same frames without injected noise; the
ADC's own noise is the same stream in both) and, for each Peak Detector rule, with and
without the crossing merge, and for Oversampling/Averaging and the synchronous demodulator,
the mean position error (95 % t interval over the seeds' means) and its spread (pooled over
the seeds, 95 % chi-square interval corrected for the frames' autocorrelation,
``numerics.sampling``), against the noise-free position; each (noise reading, level) has its
own seeds.

Every run starts from the base configuration (``--config`` / ``--set``); the readings, the
tables' paths (demodulator, decimation, noise, ADC errors), the seed, the duration and the
hinge stiffness are the study's, and a base that sets them is refused (``check_study_base``).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from drake_lvdt.config import LoopConfig
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.demod.frame import demodulate
from drake_lvdt.numerics.sampling import mean_interval, std_interval
from drake_lvdt.runner import run_all
from drake_lvdt.studies.chapter4 import (DISSERTATION_TABLES, READINGS, Reading, aggregate,
                                         run_readings as run_chapter4_readings)
from drake_lvdt.studies.options import add_config_options, print_config, study_base, writable_dir
from drake_lvdt.studies.reference import DISSERTATION, NOISE_LEVELS
from drake_lvdt.studies.study import Study
from drake_lvdt.studies.study_base import check_base
from drake_lvdt.validation import ParameterError

#: The tables of the sensitivity study (the dissertation's own).
SENSITIVITY_TABLES = ("4.5", "4.7", "4.8", "4.9", "4.10", "4.11")
CHOICES = ("noise", "peak_rule", "merge_crossings", "hinge_stiffness", "final_value")
#: Seeds of every figure (independent runs).
DEFAULT_SEEDS = tuple(range(8))
COMMAND = "readings"
SWEEPS = {"acquisition.demod": "the study runs the dissertation's demodulators",
          "acquisition.noise": "the readings and the tables set the noise",
          "acquisition.adc.0.gain_error_lsb": "the tables set the ADC errors",
          "acquisition.adc.0.offset_error_lsb": "the tables set the ADC errors",
          "acquisition.adc.1.gain_error_lsb": "the tables set the ADC errors",
          "acquisition.adc.1.offset_error_lsb": "the tables set the ADC errors",
          "actuator.surface.ch_delta_per_rad": "the hinge-stiffness reading sets it",
          "simulation.seed": "the study runs its own seeds (--seeds)",
          "simulation.duration_s": "the study's runs last 2 s"}


def check_study_base(base: LoopConfig) -> None:
    """Refuse a base that sets what the study sets itself (``SWEEPS``)."""
    check_base(base, LoopConfig(), COMMAND, reads=tuple(LoopConfig.__dataclass_fields__),
               sweeps=SWEEPS)


def sensitivity_readings() -> dict[str, Reading]:
    """The readings of the sensitivity table, by label."""
    model, text = READINGS["model"], READINGS["text"]
    out = {"model": model}
    for choice in CHOICES:
        out[f"model, text's {choice}"] = replace(model, **{choice: getattr(text, choice)})
    out["text"] = text
    out["text, noise held 1 us"] = replace(text, noise_hold_s=1e-6)
    return out


def run_sensitivity(tables=SENSITIVITY_TABLES, seeds=DEFAULT_SEEDS, jobs: int = 1,
                    progress: bool = True, duration_s: float = 2.0,
                    algorithms=tuple(DISSERTATION_TABLES), base: LoopConfig | None = None) -> dict:
    """{label: {table: {column: cell}}} for every reading of ``sensitivity_readings``, for the
    dissertation's demodulators (the readings are about them) or ``algorithms``; a cell is
    ``chapter4.aggregate``'s with ``steady_state_error_pct_ci95``, its 95 % t interval."""
    return run_chapter4_readings(sensitivity_readings(), tables, seeds, jobs, progress,
                                 duration_s, algorithms, base, cell=_cell_with_interval)


def _cell_with_interval(metrics) -> dict:
    cell = aggregate(metrics)
    cell["steady_state_error_pct_ci95"] = mean_interval(
        [m["steady_state_error_pct"] for m in metrics])["ci"]
    return cell


def sensitivity_markdown(results: dict) -> str:
    labels = list(results)
    lines = ["# Chapter 4 under each reading of the text", "",
             "Steady-state error [%], mean over the seeds [95 % t interval]; the "
             "dissertation's value last. Readings: `model` (this repository's earlier choices), "
             "`model` with one choice switched to the text's, `text` (all of them, the "
             "`reproduce` default) and `text` with the noise held 1 us (the text leaves the "
             "bandwidth open).", "",
             "| table | column | " + " | ".join(labels) + " | dissertation |",
             "|---|---|" + "---|" * (len(labels) + 1)]
    first = results[labels[0]]
    for table in first:
        for column in first[table]:
            cells = []
            for label in labels:
                c = results[label].get(table, {}).get(column)
                if c is None:
                    cells.append("-")
                    continue
                ci = c.get("steady_state_error_pct_ci95")
                cells.append(f"{c['steady_state_error_pct']:+.2f}"
                             + ("" if ci is None else f" [{ci[0]:+.2f}, {ci[1]:+.2f}]"))
            d = DISSERTATION.get(table, {}).get(column, {}).get("steady_state_error_pct")
            lines.append(f"| {table} | {column} | " + " | ".join(cells)
                         + f" | {'-' if d is None else format(d, '+.2f')} |")
    return "\n".join(lines) + "\n"


# --- open loop, on the real chain --------------------------------------------------------------

OPEN_LOOP_ROD_IN = 2.0
DETECTORS = {
    "peak_detector, running_max, merge": ("peak_detector", {}),
    "peak_detector, running_max, no merge": ("peak_detector", {"merge_crossings": False}),
    "peak_detector, first_decrease, merge": ("peak_detector", {"peak_rule": "first_decrease"}),
    "peak_detector, first_decrease, no merge": ("peak_detector", {
        "peak_rule": "first_decrease", "merge_crossings": False}),
    "oversampling_averaging, merge": ("oversampling_averaging", {}),
    "oversampling_averaging, no merge": ("oversampling_averaging", {"merge_crossings": False}),
    "synchronous": ("synchronous", {}),
}


def chain_acquisition(noise_rms_v: float, reading: Reading, base: LoopConfig | None = None):
    """The chain of the open-loop part: ``base``'s, with the ADCs' worst-case gain and
    offset errors of Tables 4.7-4.11 and the noise of ``reading`` at ``noise_rms_v``."""
    from drake_lvdt.config_io import configure
    from drake_lvdt.studies.reference import WORST_ADC_ERRORS_LSB

    paths = {f"acquisition__adc__{k}": v for k, v in WORST_ADC_ERRORS_LSB.items()}
    return configure(base, acquisition__noise__rms_v=noise_rms_v, **paths,
                     **reading.paths("synchronous")).acquisition


def open_loop_point(item) -> dict:
    """One (noise reading, level): every detector on the same frames of ``seeds`` seeds."""
    from drake_lvdt.studies.demod_study import codes_at_rest

    level, noise, frames, seeds, base = item
    reading = READINGS["text"] if noise == "fig_4_14" else READINGS["model"]
    acq = chain_acquisition(0.0, reading, base)
    spec = acq.frame_spec()
    clean = codes_at_rest(acq, OPEN_LOOP_ROD_IN, frames, seeds[:1])[0]
    noisy = codes_at_rest(chain_acquisition(float(level), reading, base), OPEN_LOOP_ROD_IN,
                          frames, seeds)
    clean_all = codes_at_rest(acq, OPEN_LOOP_ROD_IN, frames, seeds)
    row = {"noise": noise, "rms_v": float(level), "seeds": list(seeds), "frames": frames,
           "adc_noise_codes_rms": float(np.sqrt(np.mean((noisy - clean_all) ** 2)))}
    for label, (name, fields) in DETECTORS.items():
        params = replace(DEMODULATORS.default(name), **fields)
        ref = np.mean([demodulate(a, b, spec, params).position_in for a, b in clean])
        est = np.array([[demodulate(a, b, spec, params).position_in for a, b in seed]
                        for seed in noisy])
        err = (est - ref) / OPEN_LOOP_ROD_IN * 100.0
        ok = np.isfinite(err)
        means = [float(np.mean(e[k])) for e, k in zip(err, ok) if k.any()]
        full = err[ok.all(axis=1)]
        spread = std_interval(full) if full.shape[0] and full.shape[1] > 1 else None
        row[label] = {"mean_error_pct": float(np.nanmean(err)),
                      "mean_error_pct_ci95": mean_interval(means)["ci"],
                      "std_error_pct": float(np.nanstd(err)) if spread is None
                      else spread["std"],
                      "std_error_pct_ci95": None if spread is None else spread["ci"],
                      "invalid_frames": int(np.sum(~ok))}
    return row


def run_open_loop(levels=NOISE_LEVELS, frames: int = 50, jobs: int = 1,
                  progress: bool = True, seeds: int = len(DEFAULT_SEEDS),
                  base: LoopConfig | None = None) -> list[dict]:
    """Every (noise reading, level), each with its own ``seeds`` seeds."""
    pairs = [(lvl, noise) for noise in ("series", "fig_4_14") for lvl in levels]
    items = [(lvl, noise, frames, list(range(i * seeds, (i + 1) * seeds)), base)
             for i, (lvl, noise) in enumerate(pairs)]
    return run_all(open_loop_point, items, jobs, progress, desc="open-loop frames")


def _open_loop_cell(c: dict) -> str:
    def span(ci, spec):
        return "" if ci is None else f" [{format(ci[0], spec)}, {format(ci[1], spec)}]"
    return (f"{c['mean_error_pct']:+.3f}{span(c['mean_error_pct_ci95'], '+.3f')}, sd "
            f"{c['std_error_pct']:.3f}{span(c['std_error_pct_ci95'], '.3f')}"
            + (f" ({c['invalid_frames']} invalid)" if c["invalid_frames"] else ""))


def open_loop_markdown(rows: list[dict]) -> str:
    labels = list(DETECTORS)
    lines = ["## Open loop: detector bias against the noise that reaches the ADC", "",
             f"Real chain, rod held at {OPEN_LOOP_ROD_IN:g} in, worst-case ADC gain/offset "
             "errors; position error [% of the position] against the frames without injected "
             "noise: mean [95 % t interval over the seeds] and standard deviation [95 % "
             "chi-square interval, autocorrelation-corrected], pooled over the seeds.", "",
             "| noise | rms [V] | at the ADC [codes rms] | " + " | ".join(labels) + " |",
             "|---|---|---|" + "---|" * len(labels)]
    for r in rows:
        cells = [_open_loop_cell(r[k]) for k in labels]
        lines.append(f"| {r['noise']} | {r['rms_v']:.3f} | {r['adc_noise_codes_rms']:.1f} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def run_readings(out: Path, tables=SENSITIVITY_TABLES, seeds=DEFAULT_SEEDS, jobs: int = 1,
                 frames: int = 50, progress: bool = True,
                 base: LoopConfig | None = None) -> dict:
    """Both studies about ``base`` (default ``LoopConfig()``); writes ``readings.json`` and
    ``readings.md`` in ``out``."""
    base = LoopConfig() if base is None else base
    check_study_base(base)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = tuple(seeds)
    open_loop = run_open_loop(frames=frames, jobs=jobs, progress=progress, seeds=len(seeds),
                              base=base)
    sens = run_sensitivity(tables, seeds, jobs, progress, base=base)
    (out / "readings.json").write_text(json.dumps({"sensitivity": sens, "open_loop": open_loop,
                                                   "seeds": len(seeds)}, indent=1) + "\n")
    md = sensitivity_markdown(sens) + "\n" + open_loop_markdown(open_loop)
    (out / "readings.md").write_text(md)
    return {"sensitivity": sens, "open_loop": open_loop, "markdown": md}


# --- the command --------------------------------------------------------------------------

class Readings(Study, name="readings",
               help="chapter 4 under each reading of the text (sensitivity table) and the "
                    "detectors' open-loop bias"):
    """Chapter 4 under each reading of the text, and the open-loop mechanisms."""

    def add_arguments(self, p) -> None:
        p.add_argument("--out", default="results/readings", help="output folder")
        p.add_argument("--jobs", type=int, default=2, help="parallel processes")
        p.add_argument("--seeds", type=int, default=8, help="seeds 0 .. N-1 per figure (>= 2)")
        p.add_argument("--frames", type=int, default=50, help="open-loop frames per point")
        p.add_argument("--only", default=None, help="comma-separated tables (default: 4.5 to "
                       "4.11)")
        add_config_options(p)

    def run(self, args) -> int:
        from drake_lvdt.config import LoopConfig
        from drake_lvdt.validation import check_int_at_least

        base = study_base(args, LoopConfig(), check_study_base)
        if args.dump_config:
            return print_config(base)
        check_int_at_least("--seeds", args.seeds, 2)
        check_int_at_least("--frames", args.frames, 2)
        check_int_at_least("--jobs", args.jobs, 1)
        tables = (tuple(t.strip() for t in args.only.split(",")) if args.only is not None
                  else SENSITIVITY_TABLES)
        for t in tables:
            if t not in SENSITIVITY_TABLES:
                raise ParameterError("--only", t, "is not a table of the study: choose from "
                                     + ", ".join(SENSITIVITY_TABLES))
        out = writable_dir("--out", args.out)
        res = run_readings(out, tables, range(args.seeds), args.jobs, args.frames, base=base)
        print(res["markdown"])
        print(f"wrote {out / 'readings.json'} and {out / 'readings.md'}")
        return 0
