"""The registry of reproduced tables, and ``reproduce``: what ``drake-lvdt reproduce`` runs.

Each table is a :class:`Table`: an id (the dissertation's number, or an extra one), a title,
the study that computes it and, for a table computed alone, the function that does:
``chapter2`` and ``chapter3`` (the analog front end and the ADC, Drake benches), ``extras``
(open-loop demodulator study, first-stage figure); the ``chapter4`` tables (closed-loop runs;
one pair of extra tables per added demodulator) are computed together, by
``chapter4.run_chapter4``. ``--only`` reads this registry.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.studies.options import option_flag, split_list, writable_dir
from drake_lvdt.studies.study import Study
from drake_lvdt.validation import ParameterError


@dataclass(frozen=True)
class Table:
    """A reproduced table.

    Parameters
    ----------
    id : str
        Its id (``--only``): the dissertation's number, or an extra one.
    title : str
        Its title in ``report.md``.
    study : str
        The study that computes it: "chapter2", "chapter3", "chapter4" or "extras".
    compute : callable or None
        For a table computed alone, ``compute(figures_dir) -> (result, figure names)``
        (``result`` None: the table is figures only); None for the chapter-4 tables, which
        ``chapter4.run_chapter4`` computes together.
    announce : str
        The progress line printed before an ``extras`` table is computed.
    """

    id: str
    title: str
    study: str
    compute: Callable | None = None
    announce: str = ""


def _alone(table_fn) -> Callable:
    """``compute`` of a chapter-2 or chapter-3 table function (its result lists its figures)."""
    def compute(figures_dir):
        result = table_fn(figures_dir=figures_dir)
        return result, [Path(f).name for f in result["figures"]]
    return compute


def _demodulator_study(figures_dir):
    from drake_lvdt.studies.extras import demodulator_noise_study, frame_figures

    result = demodulator_noise_study(figures_dir)
    return result, result["figures"] + frame_figures(figures_dir)


def _first_stage_figures(figures_dir):
    from drake_lvdt.studies.extras import first_stage_comparison

    return None, first_stage_comparison(figures_dir)


def _fixed() -> tuple:
    """The dissertation's tables and the extra ones, in report order."""
    from drake_lvdt.studies import chapter2, chapter3

    return (
        Table("2.4", "Table 2.4: LVDT fully extended (10 Mohm meters)", "chapter2",
              _alone(chapter2.table_2_4)),
        Table("2.6", "Table 2.6: LVDT at null (10 Mohm meters)", "chapter2",
              _alone(chapter2.table_2_6)),
        Table("2.9", "Table 2.9: channel A at 3 kHz, unfiltered and simplified filter", "chapter2",
              _alone(chapter2.table_2_9)),
        Table("2.10", "Table 2.10: simplified filter output, fully extended", "chapter2",
              _alone(chapter2.table_2_10)),
        Table("3.4", "Table 3.4: range converter at the input extremes", "chapter3",
              _alone(chapter3.table_3_4)),
        Table("3.5", "Table 3.5: conditioning circuit over a full-stroke ramp", "chapter3",
              _alone(chapter3.table_3_5)),
        Table("3.8", "Table 3.8: ADC dynamic performance (eq. 3.37 test, 3 kHz, 1 MSPS)",
              "chapter3", _alone(chapter3.table_3_8)),
        Table("4.5", "Table 4.5: 30 deg step, no injected noise, ADC gain/offset errors zero",
              "chapter4"),
        Table("4.7", "Table 4.7: Peak Detector, 60 mVrms, by decimation 1/N", "chapter4"),
        Table("4.8", "Table 4.8: Oversampling/Averaging, 60 mVrms, by decimation 1/N", "chapter4"),
        Table("4.9", "Table 4.9: 1 sample in 8, 0.238 Vrms", "chapter4"),
        Table("4.10", "Table 4.10: Peak Detector by injected noise [Vrms], all samples",
              "chapter4"),
        Table("4.11", "Table 4.11: Oversampling/Averaging by injected noise [Vrms], all samples",
              "chapter4"),
        Table("A.1", "Appendix A.1: short to ground of channel A, Oversampling/Averaging",
              "chapter4"),
        Table("demod", "Demodulators alone (new): position error vs white noise at the ADC, "
              "2.5 in", "extras", _demodulator_study,
              "demodulator noise study (synthetic frames) and Figs. 4.5-4.9"),
        Table("3.42", "Figs. 3.42-3.43: continuous vs Tustin first stage", "extras",
              _first_stage_figures, "Figs. 3.42-3.43: continuous vs Tustin first stage"),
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
    for t in _fixed():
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
        progress(f"{study}: tables {', '.join(ids)}")
        for tid in ids:
            results[tid], names = registry[tid].compute(figures_dir)
            progress(f"  Table {tid} done in {results[tid]['wall_time_s']:.1f} s")
            figures += names
    for t in (t for t in want if t.study == "extras"):
        progress(t.announce)
        result, names = t.compute(figures_dir)
        if result is not None:
            results[t.id] = result
        figures += names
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
        write_report(results, out, figures, titles)
        figures += write_figures(raw, t4, figures_dir)
        header = assess_conclusions(results, reading=READINGS[reading], seeds=seeds)
    path = write_report(results, out, figures, titles, header=header)
    return path, len(figures)



# --- the command --------------------------------------------------------------------------

class Reproduce(Study, name="reproduce",
                help="the dissertation's tables and figures"):
    """The dissertation's tables and figures: every table, or those of ``--only``."""

    def add_arguments(self, p) -> None:
        p.add_argument("--out", default="results", help="output folder")
        p.add_argument("--only", default=None,
                       help="comma-separated table ids, e.g. 2.4,3.8,4.5 (default: all)")
        p.add_argument("--jobs", type=int, default=1, help="parallel processes")
        p.add_argument("--seeds", type=int, default=None,
                       help="chapter 4: each figure the mean over seeds 0 .. N-1 (with its "
                            "spread; default 5)")
        p.add_argument("--reading", default=None,
                       help="chapter 4: how the text is read, 'text' (closest to it) or 'model' "
                            "(this repository's earlier readings); docs/chapter4_readings.md "
                            "(default: text)")
        p.add_argument("--algorithm", action="append", choices=DEMODULATORS.names(), default=None,
                       help="chapter 4: the demodulators of the tables (repeatable; default all)")

    def run(self, args) -> int:
        from drake_lvdt.studies.chapter4 import READINGS
        from drake_lvdt.validation import check_choice, check_int_at_least

        only = check_only(split_list("--only", args.only)) if args.only is not None else None
        chapter4 = only is None or any(tables()[t].study == "chapter4" for t in only)
        for name in ("seeds", "reading", "algorithm"):
            if getattr(args, name) is not None and not chapter4:
                raise ParameterError(option_flag(name), getattr(args, name),
                                     f"has no effect: --only {args.only} selects no "
                                     "chapter-4 table (4.5 to 4.11, A.1, the demodulators' "
                                     "own)", None)
        seeds = 5 if args.seeds is None else args.seeds
        reading = "text" if args.reading is None else args.reading
        check_int_at_least("--seeds", seeds, 1)
        check_choice("--reading", reading, tuple(READINGS))
        check_int_at_least("--jobs", args.jobs, 1)
        out = writable_dir("--out", args.out)
        path, n = reproduce(out, only, args.jobs, progress=lambda m: print(m, flush=True),
                            seeds=range(seeds), reading=reading, algorithms=args.algorithm)
        print(f"wrote {out / 'tables.json'}, {path} and {n} figures in {out / 'figures'}")
        return 0
