"""Command line: ``drake-lvdt {run, step, reproduce, diagram, analyze, bench}``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

CH23 = ("2.4", "2.6", "2.9", "2.10", "3.4", "3.5", "3.8")
CH4 = ("4.5", "4.7", "4.8", "4.9", "4.10", "4.11", "A.1")
EXTRAS = ("3.42", "demod")  # Tustin first stage figure; open-loop demodulator noise study


def _step_config(args):
    from drake_lvdt.control.command import CommandProfile
    from drake_lvdt.loop import LoopConfig

    return LoopConfig(sensor=args.sensor, algorithm=args.algorithm, decimation=args.decimation,
                      noise_vrms=args.noise_vrms, seed=args.seed, duration_s=args.duration,
                      command=CommandProfile(amplitude_deg=args.amplitude,
                                             start_s=args.step_time),
                      front_end=args.front_end, first_stage=args.first_stage)


def cmd_step(args) -> int:
    from drake_lvdt.loop import simulate

    cfg = _step_config(args)  # validates everything before any simulation starts
    result = simulate(cfg, progress=not args.json)
    metrics = result.step_metrics().as_dict()
    metrics.update(wall_s=result.wall_s, integrator_steps=result.steps, events=result.events)
    if args.json:
        print(json.dumps(metrics, indent=2))
    else:
        for k, v in metrics.items():
            print(f"{k:>24s}: {v}")
    if args.plot:
        from drake_lvdt.plots import plot_steps
        plot_steps([result], Path(args.plot))
        if not args.json:
            print(f"plot written to {args.plot}")
    return 0


def cmd_run(args) -> int:
    """The main job: the 30 deg step with the ideal sensor and each demodulator."""
    from concurrent.futures import ProcessPoolExecutor

    from drake_lvdt.loop import LoopConfig, simulate
    from drake_lvdt.plots import plot_steps

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    configs = [LoopConfig(sensor="ideal")] + [
        LoopConfig(algorithm=a) for a in ("peak_detector", "oversampling_averaging",
                                          "synchronous")]
    print("30 deg step at 0.202 s, 2 s runs: ideal sensor and the three demodulators "
          f"({args.jobs} parallel jobs)")
    with ProcessPoolExecutor(args.jobs) as pool:
        from tqdm import tqdm
        results = list(tqdm(pool.map(simulate, configs), total=len(configs), unit="run"))
    lines = ["| sensor | steady state [deg] | error [%] | settling (1 %) [s] | overshoot [%] |",
             "|---|---|---|---|---|"]
    for r in results:
        m = r.step_metrics()
        name = "ideal" if r.config.sensor == "ideal" else r.config.algorithm
        settle = "never" if m.settling_time_s is None else f"{m.settling_time_s:.3f}"
        lines.append(f"| {name} | {m.steady_state_deg:.3f} | {m.steady_state_error_pct:+.3f} |"
                     f" {settle} | {m.overshoot_pct:.3f} |")
    table = "\n".join(lines)
    print(table)
    (out / "step_comparison.md").write_text(table + "\n")
    plot_steps(results, out / "step_comparison.png")
    print(f"table: {out / 'step_comparison.md'}\nplot:  {out / 'step_comparison.png'}\n"
          "Dissertation tables and figures: drake-lvdt reproduce --out results --jobs 2")
    return 0


def cmd_reproduce(args) -> int:
    from drake_lvdt.experiments.report import write_report

    only = [s.strip() for s in args.only.split(",")] if args.only else None
    known = set(CH23) | set(CH4) | set(EXTRAS) | {"4.8s", "4.11s"}
    if only:
        bad = [t for t in only if t not in known]
        if bad:
            print(f"error: --only: unknown table(s) {', '.join(bad)}; choose from "
                  f"{', '.join(sorted(known))}", file=sys.stderr)
            return 2
    out = Path(args.out)
    figures_dir = out / "figures"
    figures_dir.mkdir(parents=True, exist_ok=True)
    tables, figures = {}, []
    want23 = [t for t in CH23 if not only or t in only]
    if want23:
        from drake_lvdt.experiments.chapter2_3 import run_all
        print(f"chapters 2-3: tables {', '.join(want23)}")
        tables.update(run_all(only=want23, figures_dir=figures_dir,
                              progress=lambda m: print(f"  {m}", flush=True)))
        figures += sorted(p.name for p in figures_dir.glob("fig_[23]_*.png"))
    if not only or "demod" in only:
        from drake_lvdt.experiments.extras import demodulator_noise_study
        from drake_lvdt.experiments.extras import frame_figures
        print("demodulator noise study (synthetic frames) and Figs. 4.5-4.9")
        tables["demod"] = demodulator_noise_study(figures_dir)
        figures += tables["demod"]["figures"] + frame_figures(figures_dir)
    if not only or "3.42" in only:
        from drake_lvdt.experiments.extras import first_stage_comparison
        print("Figs. 3.42-3.43: continuous vs Tustin first stage")
        figures += first_stage_comparison(figures_dir)
    want4 = [t for t in CH4 + ("4.8s", "4.11s") if not only or t in only]
    if want4:
        from drake_lvdt.experiments.chapter4 import run_chapter4
        from drake_lvdt.experiments.figures4 import write_figures
        print(f"chapter 4: tables {', '.join(want4)} ({args.jobs} parallel jobs)")
        t4, raw = run_chapter4(only=want4, jobs=args.jobs)
        tables.update(t4)
        figures += write_figures(raw, t4, figures_dir)
    header = ""
    if want4:
        from drake_lvdt.experiments.chapter4 import assess_conclusions
        header = assess_conclusions(tables)
    path = write_report(tables, out, figures, header=header)
    print(f"wrote {out / 'tables.json'}, {path} and {len(figures)} figures in {figures_dir}")
    return 0


def cmd_bench(args) -> int:
    from drake_lvdt.bench import format_table, run_bench

    result = run_bench(repeats=args.repeats, with_reproduce=not args.quick,
                       scaling=args.scaling, progress=lambda m: print(m, file=sys.stderr))
    print(json.dumps(result, indent=2) if args.json else format_table(result))
    return 0


def cmd_diagram(args) -> int:
    """Graphviz .dot (and .svg/.png) of the loop, the acquisition chain and the actuator."""
    import shutil

    from drake_lvdt.diagrams import write_diagrams

    render = not args.no_render
    if render and shutil.which("dot") is None:
        raise ValueError("graphviz 'dot' was not found: install graphviz (apt-get install "
                         "graphviz) or pass --no-render to write the .dot files only")
    paths = write_diagrams(Path(args.out), render=render)
    for path in paths:
        print(path)
    return 0


def _parse_freqs(text: str) -> tuple:
    try:
        freqs = tuple(float(f) for f in text.split(",") if f.strip())
    except ValueError:
        raise ValueError(f"--freqs = {text!r} is invalid: give comma-separated frequencies "
                         "in Hz, e.g. 0.2,1,5") from None
    if not freqs:
        raise ValueError("--freqs is empty: give at least one frequency in Hz")
    for f in freqs:
        if not 0.0 < f < 250.0:
            raise ValueError(f"--freqs: {f!r} Hz is outside the valid range (0, 250) Hz "
                             "(below the 250 Hz Nyquist frequency of the 2 ms loop)")
    return freqs


def cmd_analyze(args) -> int:
    """Linearisation, sampled-data loop, margins and validation (drake_lvdt.analysis)."""
    from dataclasses import replace

    from drake_lvdt.actuator.servo_actuator import ActuatorParams
    from drake_lvdt.analysis.validation import DEFAULT_FREQUENCIES_HZ
    from drake_lvdt.loop import LoopConfig
    from drake_lvdt.validation import check_int_at_least, check_range

    freqs = _parse_freqs(args.freqs) if args.freqs else DEFAULT_FREQUENCIES_HZ
    if not 0.0 < args.amplitude <= 5.0:
        raise ValueError(f"--amplitude = {args.amplitude!r} deg is outside the valid range "
                         "(0, 5] deg (small-signal sine amplitude)")
    check_int_at_least("--jobs", args.jobs, 1)
    actuator = ActuatorParams()
    if args.rod_damping is not None:
        check_range("--rod-damping", args.rod_damping, 0.0, 1e4, "lbf s/in")
        actuator = replace(actuator, rod_damping_lbf_s_per_in=args.rod_damping)
    base = LoopConfig(actuator=actuator)

    from drake_lvdt.analysis.report import run_analysis

    out = Path(args.out)
    summary = run_analysis(base, out, freqs, args.amplitude, args.jobs,
                           validate=not args.no_validation, progress=True)
    for key in ("gain_margin_db", "phase_margin_deg", "crossover_hz", "bandwidth_hz",
                "sensitivity_peak_db", "hydraulic_natural_hz", "hydraulic_damping"):
        v = summary[key]
        print(f"{key:>22s}: {'-' if v is None else f'{v:.4g}'}")
    print(f"wrote {out / 'analysis.json'}, {out / 'analysis_details.json'}, "
          f"{out / 'analysis.md'} and the figures in {out}")
    return 0


def cmd_faults(args) -> int:
    """Wiring faults and DO-160 lightning: the catalogue with and without monitors."""
    from drake_lvdt.experiments.faults import DEFAULT_TIMES, run_faults

    try:
        times = (tuple(float(v) for v in args.times.split(",")) if args.times
                 else DEFAULT_TIMES)
    except ValueError:
        raise ValueError(f"--times = {args.times!r} is invalid: give comma-separated "
                         "seconds, e.g. 0.1003,1.2015") from None
    print(f"fault catalogue: times {', '.join(f'{t:g}' for t in times)} s, {args.duration} s "
          f"runs, {args.noise_vrms} Vrms, {args.false_trip_s} s false-trip runs "
          f"({args.jobs} parallel jobs)")
    res = run_faults(Path(args.out), jobs=args.jobs, times=times, duration_s=args.duration,
                     noise_vrms=args.noise_vrms, false_trip_s=args.false_trip_s,
                     algorithm=args.algorithm, seed=args.seed, quick=args.quick)
    from drake_lvdt.experiments.faults import format_bench, format_false_trips, \
        format_summary
    print(res["table"])
    print()
    print(format_false_trips(res["false_trips"], 1.12))
    print()
    print(format_bench(res["bench"]))
    print()
    print(format_summary(res["summary"]))
    out = Path(args.out)
    print(f"table: {out / 'faults_table.md'}, data: {out / 'faults.json'}, figures: "
          f"{', '.join(res['figures'])} in {out / 'figures'}")
    s = res["summary"]
    ok = (s["excursion_ok"] and s["shorts_opens_detected_within_6ms"]
          and s["appendix_a_hardover_without_monitors"] and s["false_trip_runs_ok"]
          and s["lightning_within_ratings"])
    return 0 if ok else 1


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="drake-lvdt", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("run", help="the 30 deg step: ideal sensor and each demodulator")
    p.add_argument("--out", default="results")
    p.add_argument("--jobs", type=int, default=2)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("step", help="one closed-loop step run")
    p.add_argument("--sensor", default="acquisition", help="ideal | acquisition")
    p.add_argument("--algorithm", default="oversampling_averaging",
                   help="peak_detector | oversampling_averaging | synchronous")
    p.add_argument("--noise-vrms", type=float, default=0.0)
    p.add_argument("--decimation", type=int, default=1)
    p.add_argument("--duration", type=float, default=2.0, help="simulated seconds")
    p.add_argument("--amplitude", type=float, default=30.0, help="step size [deg]")
    p.add_argument("--step-time", type=float, default=0.202, help="[s]")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--front-end", default="frame", help="frame | continuous (reference)")
    p.add_argument("--first-stage", default="exact",
                   help="exact | continuous (reference) | tustin (the EHSV first stage)")
    p.add_argument("--plot", default=None, help="write a PNG of the response")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.set_defaults(func=cmd_step)

    p = sub.add_parser("reproduce", help="the dissertation's tables and figures")
    p.add_argument("--out", default="results")
    p.add_argument("--only", default=None, help="comma-separated table ids, e.g. 2.4,3.8,4.5")
    p.add_argument("--jobs", type=int, default=1)
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("bench", help="wall seconds per simulated second, as ratios to Drake's "
                                     "floor measured in the same run")
    p.add_argument("--json", action="store_true")
    p.add_argument("--repeats", type=int, default=5, help="median of this many (>= 3)")
    p.add_argument("--quick", action="store_true", help="skip the reproduce timing")
    p.add_argument("--scaling", action="store_true",
                   help="also time duration, ADC-rate and --jobs scaling")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("diagram", help="block diagrams (.dot, .svg, .png) of the model")
    p.add_argument("--out", default="diagrams")
    p.add_argument("--no-render", action="store_true",
                   help="write the .dot files only (no graphviz needed)")
    p.set_defaults(func=cmd_diagram)

    p = sub.add_parser("analyze", help="linearisation, margins and frequency-response "
                                       "validation of the loop")
    p.add_argument("--out", default="results/analysis")
    p.add_argument("--freqs", default=None,
                   help="validation frequencies [Hz], comma-separated "
                        "(default 0.2,0.5,1,2,4,7,10,15,25)")
    p.add_argument("--amplitude", type=float, default=0.5,
                   help="sine command amplitude [deg] (halved above 10 Hz)")
    p.add_argument("--rod-damping", type=float, default=None,
                   help="override the actuator's viscous rod damping [lbf s/in] (model: 1)")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--no-validation", action="store_true",
                   help="linear analysis only (no hybrid simulations)")
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser("faults", help="wiring faults and DO-160 lightning, with and without "
                                      "monitors")
    p.add_argument("--out", default="results/faults")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--times", default=None,
                   help="comma-separated fault times [s] (default 0.1003,0.3507,1.2015)")
    p.add_argument("--duration", type=float, default=2.0, help="simulated seconds per run")
    p.add_argument("--noise-vrms", type=float, default=0.12,
                   help="series noise in the catalogue runs")
    p.add_argument("--false-trip-s", type=float, default=10.0,
                   help="simulated seconds of each 1.12 Vrms false-trip run (0: skip)")
    p.add_argument("--algorithm", default="oversampling_averaging")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quick", action="store_true",
                   help="smoke run: one fault time, two waveforms, 1 s false-trip runs")
    p.set_defaults(func=cmd_faults)

    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as err:  # bad parameters: say which, exit before simulating
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
