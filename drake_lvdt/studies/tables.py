"""The registry of reproduced tables, and ``reproduce``: what ``drake-lvdt reproduce`` runs.

Each table has an id (the dissertation's number, or an extra one), a title and the study that
computes it: ``chapter2`` and ``chapter3`` (the analog front end and the ADC, Drake benches),
``chapter4`` (closed-loop runs; one pair of extra tables per added demodulator),
``extras`` (open-loop demodulator study, first-stage figure). ``--only`` reads this registry.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.validation import ParameterError


@dataclass(frozen=True)
class Table:
    id: str
    title: str
    study: str


_FIXED = (
    Table("2.4", "Table 2.4: LVDT fully extended (10 Mohm meters)", "chapter2"),
    Table("2.6", "Table 2.6: LVDT at null (10 Mohm meters)", "chapter2"),
    Table("2.9", "Table 2.9: channel A at 3 kHz, unfiltered and simplified filter", "chapter2"),
    Table("2.10", "Table 2.10: simplified filter output, fully extended", "chapter2"),
    Table("3.4", "Table 3.4: range converter at the input extremes", "chapter3"),
    Table("3.5", "Table 3.5: conditioning circuit over a full-stroke ramp", "chapter3"),
    Table("3.8", "Table 3.8: ADC dynamic performance (eq. 3.37 test, 3 kHz, 1 MSPS)",
          "chapter3"),
    Table("4.5", "Table 4.5: 30 deg step, no injected noise, ADC gain/offset errors zero",
          "chapter4"),
    Table("4.7", "Table 4.7: Peak Detector, 60 mVrms, by decimation 1/N", "chapter4"),
    Table("4.8", "Table 4.8: Oversampling/Averaging, 60 mVrms, by decimation 1/N", "chapter4"),
    Table("4.9", "Table 4.9: 1 sample in 8, 0.238 Vrms", "chapter4"),
    Table("4.10", "Table 4.10: Peak Detector by injected noise [Vrms], all samples", "chapter4"),
    Table("4.11", "Table 4.11: Oversampling/Averaging by injected noise [Vrms], all samples",
          "chapter4"),
    Table("A.1", "Appendix A.1: short to ground of channel A, Oversampling/Averaging",
          "chapter4"),
    Table("demod", "Demodulators alone (new): position error vs white noise at the ADC, 2.5 in",
          "extras"),
    Table("3.42", "Figs. 3.42-3.43: continuous vs Tustin first stage", "extras"),
)


def tables() -> dict[str, Table]:
    """Every table, in report order (the demodulators' extra tables after the dissertation's
    chapter 4)."""
    from drake_lvdt.studies.chapter4 import DISSERTATION_TABLES, demodulator_tables

    extra = {"4.8": [], "4.11": []}
    for name in DEMODULATORS.names():
        if name in DISSERTATION_TABLES:
            continue
        label = DEMODULATORS[name].label
        by_decimation, by_noise = demodulator_tables(name)
        extra["4.8"].append(Table(by_decimation, f"Table {by_decimation} (new): {label}, "
                                  "60 mVrms, by decimation 1/N", "chapter4"))
        extra["4.11"].append(Table(by_noise, f"Table {by_noise} (new): {label} by injected "
                                   "noise [Vrms]", "chapter4"))
    out = {}
    for t in _FIXED:
        out[t.id] = t
        for e in extra.get(t.id, ()):
            out[e.id] = e
    return out


def check_only(only) -> list[str] | None:
    """The ids of ``--only`` (None: all), refused by name if unknown."""
    if not only:
        return None
    known = tables()
    bad = [t for t in only if t not in known]
    if bad:
        raise ParameterError("--only", ",".join(bad), "is unknown: choose from "
                             + ", ".join(known))
    return list(only)


def reproduce(out: Path, only=None, jobs: int = 1, progress=print, seeds=None,
              reading: str = "text", algorithms=None) -> tuple[Path, int]:
    """Run the tables (all, or ``only``), write ``tables.json``, ``report.md`` and the figures
    under ``out``; returns (report path, number of figures). Chapter 4 runs under the
    ``reading`` of ``chapter4.READINGS`` (the text's by default), each figure the mean over
    ``seeds`` (default ``chapter4.DEFAULT_SEEDS``), for the demodulators ``algorithms``
    (default: every registered one)."""
    from drake_lvdt.studies.report import write_report

    only = check_only(only)
    registry = tables()
    want = [t for t in registry.values() if only is None or t.id in only]
    out = Path(out)
    figures_dir = out / "figures"
    figures_dir.mkdir(parents=True, exist_ok=True)
    results, figures = {}, []
    titles = {k: t.title for k, t in registry.items()}
    for study in ("chapter2", "chapter3"):
        ids = [t.id for t in want if t.study == study]
        if not ids:
            continue
        from importlib import import_module
        module = import_module(f"drake_lvdt.studies.{study}")
        progress(f"{study}: tables {', '.join(ids)}")
        for tid in ids:
            results[tid] = module.TABLES[tid](figures_dir=figures_dir)
            progress(f"  Table {tid} done in {results[tid]['wall_time_s']:.1f} s")
            figures += [Path(f).name for f in results[tid]["figures"]]
    if any(t.id == "demod" for t in want):
        from drake_lvdt.studies.extras import demodulator_noise_study, frame_figures
        progress("demodulator noise study (synthetic frames) and Figs. 4.5-4.9")
        results["demod"] = demodulator_noise_study(figures_dir)
        figures += results["demod"]["figures"] + frame_figures(figures_dir)
    if any(t.id == "3.42" for t in want):
        from drake_lvdt.studies.extras import first_stage_comparison
        progress("Figs. 3.42-3.43: continuous vs Tustin first stage")
        figures += first_stage_comparison(figures_dir)
    ch4 = [t.id for t in want if t.study == "chapter4"]
    header = ""
    if ch4:
        from drake_lvdt.studies.chapter4 import (DEFAULT_SEEDS, READINGS, assess_conclusions,
                                                 run_chapter4)
        from drake_lvdt.studies.chapter4_figures import write_figures
        seeds = DEFAULT_SEEDS if seeds is None else tuple(seeds)
        progress(f"chapter 4: tables {', '.join(ch4)}, reading {reading!r}, seeds "
                 f"{', '.join(map(str, seeds))} ({jobs} parallel jobs)")
        t4, raw = run_chapter4(only=ch4, jobs=jobs, seeds=seeds, reading=READINGS[reading],
                               algorithms=algorithms)
        results.update(t4)
        # the finished runs go to disk before anything else can fail
        write_report(_reported(results), out, figures, titles)
        figures += write_figures(raw, t4, figures_dir)
        header = assess_conclusions(results, reading=READINGS[reading], seeds=seeds)
    path = write_report(_reported(results), out, figures, titles, header=header)
    return path, len(figures)


def _reported(results: dict) -> dict:
    return {k: v for k, v in results.items() if k != "3.42"}
