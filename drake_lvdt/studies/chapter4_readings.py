"""``drake-lvdt readings``: how the chapter-4 tables move with each reading of the text.

Sensitivity. The chapter-4 tables under ``READINGS["model"]`` (this repository's earlier
readings), under it with one choice switched to the text's (one at a time), under
``READINGS["text"]`` (all of them: the ``reproduce`` default) and under the text's with the
noise held for 1 us instead of 0.1 us (the bandwidth, which the text leaves open), beside the
dissertation's values; every figure the mean over the seeds, with its standard deviation.
Readings that differ only in the steady-state value share their simulations (both values are
read off each run).

Open loop. The mechanisms apart, on frames from the real chain (``make_acquisition_chain``
with the rod held at 2 in): for each noise level and each reading of the noise, the noise that
reaches the ADC (rms of the codes minus those of the same frames without injected noise; the
ADC's own noise is the same stream in both) and, for each Peak Detector rule, with and
without the crossing merge, and for Oversampling/Averaging and the synchronous demodulator,
the mean position error and its spread over the frames, against the noise-free position.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.demod.frame import demodulate
from drake_lvdt.studies.chapter4 import (DEFAULT_SEEDS, DISSERTATION_TABLES, READINGS, Reading,
                                         _run_one, aggregate, planned_runs)
from drake_lvdt.studies.open_loop import chain_codes
from drake_lvdt.studies.reference import DISSERTATION, NOISE_LEVELS
from drake_lvdt.studies.runner import run_all

#: The tables of the sensitivity study (the dissertation's own).
SENSITIVITY_TABLES = ("4.5", "4.7", "4.8", "4.9", "4.10", "4.11")
CHOICES = ("noise", "peak_rule", "merge_crossings", "hinge_stiffness", "final_value")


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
                    algorithms=tuple(DISSERTATION_TABLES)) -> dict:
    """{label: {table: {column: cell}}} for every reading of ``sensitivity_readings``, for the
    dissertation's demodulators (the readings are about them) or ``algorithms``."""
    readings = sensitivity_readings()
    # One simulation per distinct reading without its final value: both are read off it.
    sims = {}
    for label, r in readings.items():
        sims.setdefault(replace(r, final_value="tail_mean"), []).append(label)
    items, owners = [], []
    for sim_reading in sims:
        for run in planned_runs(tables, duration_s, tuple(seeds), sim_reading, algorithms):
            if run.table not in tables:     # the other demodulators' own tables
                continue
            items.append(run)
            owners.append(sim_reading)
    raw = run_all(_run_one, items, jobs, progress, desc="readings runs")
    out = {}
    for label, reading in readings.items():
        sim_reading = replace(reading, final_value="tail_mean")
        cells: dict = {}
        for r, owner in zip(raw, owners):
            if owner == sim_reading and "by_final_value" in r:
                cells.setdefault((r["table"], r["column"]), []).append(
                    r["by_final_value"][reading.final_value])
        table_out: dict = {}
        for (table, column), metrics in cells.items():
            table_out.setdefault(table, {})[column] = aggregate(metrics)
        out[label] = table_out
    return out


def sensitivity_markdown(results: dict) -> str:
    labels = list(results)
    lines = ["# Chapter 4 under each reading of the text", "",
             "Steady-state error [%], mean +- standard deviation over the seeds; the "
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
                sd = c.get("steady_state_error_pct_std")
                cells.append(f"{c['steady_state_error_pct']:+.2f}"
                             + ("" if sd is None else f" +- {sd:.2f}"))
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


def chain_frames(noise_rms_v: float, reading: Reading, frames: int, seed: int = 0):
    """Channel-0 windows (frames, 2, window) of the real chain's codes with the rod held at
    ``OPEN_LOOP_ROD_IN``, the ADCs with the worst-case gain and offset errors of Tables
    4.7-4.11, and the noise of ``reading`` at ``noise_rms_v``."""
    from drake_lvdt.config import configure
    from drake_lvdt.studies.reference import WORST_ADC_ERRORS_LSB

    paths = {f"acquisition__adc__{k}": v for k, v in WORST_ADC_ERRORS_LSB.items()}
    acq = configure(acquisition__noise__rms_v=noise_rms_v, **paths,
                    **reading.paths("synchronous")).acquisition
    return chain_codes(acq, OPEN_LOOP_ROD_IN, frames, seed)[0], acq.frame_spec()


def open_loop_point(item) -> dict:
    level, noise, frames = item
    reading = READINGS["text"] if noise == "fig_4_14" else READINGS["model"]
    clean, spec = chain_frames(0.0, reading, frames)
    noisy, _ = chain_frames(float(level), reading, frames)
    row = {"noise": noise, "rms_v": float(level),
           "adc_noise_codes_rms": float(np.sqrt(np.mean((noisy - clean) ** 2)))}
    for label, (name, fields) in DETECTORS.items():
        params = replace(DEMODULATORS.default(name), **fields)
        ref = np.array([demodulate(a, b, spec, params).position_in for a, b in clean])
        est = np.array([demodulate(a, b, spec, params).position_in for a, b in noisy])
        err = (est - ref.mean()) / OPEN_LOOP_ROD_IN * 100.0
        row[label] = {"mean_error_pct": float(np.nanmean(err)),
                      "std_error_pct": float(np.nanstd(err)),
                      "invalid_frames": int(np.sum(np.isnan(err)))}
    return row


def run_open_loop(levels=NOISE_LEVELS, frames: int = 50, jobs: int = 1,
                  progress: bool = True) -> list[dict]:
    items = [(lvl, noise, frames) for noise in ("series", "fig_4_14") for lvl in levels]
    return run_all(open_loop_point, items, jobs, progress, desc="open-loop frames")


def open_loop_markdown(rows: list[dict]) -> str:
    labels = list(DETECTORS)
    lines = ["## Open loop: detector bias against the noise that reaches the ADC", "",
             f"Real chain, rod held at {OPEN_LOOP_ROD_IN:g} in, worst-case ADC gain/offset "
             "errors; position error [% of the position], mean +- standard deviation over "
             "the frames, against the same frames without injected noise.", "",
             "| noise | rms [V] | at the ADC [codes rms] | " + " | ".join(labels) + " |",
             "|---|---|---|" + "---|" * len(labels)]
    for r in rows:
        cells = [f"{r[k]['mean_error_pct']:+.2f} +- {r[k]['std_error_pct']:.2f}"
                 + (f" ({r[k]['invalid_frames']} invalid)" if r[k]["invalid_frames"] else "")
                 for k in labels]
        lines.append(f"| {r['noise']} | {r['rms_v']:.3f} | {r['adc_noise_codes_rms']:.1f} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def run_readings(out: Path, tables=SENSITIVITY_TABLES, seeds=DEFAULT_SEEDS, jobs: int = 1,
                 frames: int = 50, progress: bool = True) -> dict:
    """Both studies; writes ``readings.json`` and ``readings.md`` in ``out``."""
    out = Path(out)
    open_loop = run_open_loop(frames=frames, jobs=jobs, progress=progress)
    sens = run_sensitivity(tables, seeds, jobs, progress)
    (out / "readings.json").write_text(json.dumps({"sensitivity": sens, "open_loop": open_loop},
                                                  indent=1) + "\n")
    md = sensitivity_markdown(sens) + "\n" + open_loop_markdown(open_loop)
    (out / "readings.md").write_text(md)
    return {"sensitivity": sens, "open_loop": open_loop, "markdown": md}
