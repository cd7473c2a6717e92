"""Command line: ``drake-lvdt COMMAND [options]``, each command with its own ``--help``; the
README lists them in tables (``tests/test_docs.py`` checks those against this parser).

Every parameter is checked, and every output path tried, before any simulation starts; a bad
one stops the command with exit status 2 and a message naming it. ``step``, ``run``,
``analyze`` and ``montecarlo`` build a :class:`~drake_lvdt.config.LoopConfig` from, in order:
the defaults, ``--config FILE`` (TOML), the command's own options, and ``--set PATH=VALUE``
(repeatable); ``--dump-config`` prints the result as TOML and stops. ``envelope`` takes
``--config`` and ``--set`` for the base loop its grid varies.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from drake_lvdt.validation import ParameterError

#: Options of ``step`` that only mean something with the acquisition chain.
ACQUISITION_OPTIONS = ("algorithm", "decimation", "noise_vrms", "front_end")
#: Command-profile options and the profiles that use them.
COMMAND_OPTIONS = {"amplitude": ("step", "ramp", "sine", "doublet", "trim_step"),
                   "start": ("step", "ramp", "sine", "doublet", "trim_step"),
                   "rate": ("ramp",), "frequency": ("sine",), "hold": ("doublet", "trim_step"),
                   "trim": ("trim_step",)}
COMMAND_FIELDS = {"amplitude": "amplitude_deg", "start": "start_s", "rate": "rate_deg_per_s",
                  "frequency": "frequency_hz", "hold": "hold_s", "trim": "trim_deg"}
PLOT_SUFFIXES = (".png", ".svg", ".pdf")
TRACE_SUFFIXES = (".csv", ".npz")


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Shows every option's default: its value, unless the help names it already (options
    whose default is "the configuration's value" say what that is)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if ("default" in text or action.default is None or action.default is False
                or action.default == argparse.SUPPRESS):
            return text
        return f"{text} (default: %(default)s)"


# --- checks before simulating -------------------------------------------------------------

def writable_file(option: str, path: str | None, suffixes=None) -> Path | None:
    """The path of an output file, after checking its suffix and that its folder can be
    created and written to (a file is created and removed there)."""
    if path is None:
        return None
    p = Path(path)
    if suffixes and p.suffix.lower() not in suffixes:
        raise ParameterError(option, path, f"is invalid: the file must end in "
                             f"{' or '.join(suffixes)}")
    writable_dir(option, p.parent if str(p.parent) else Path("."))
    if p.is_dir():
        raise ParameterError(option, path, "is a folder: give a file name")
    return p


def writable_dir(option: str, path) -> Path:
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        probe = p / ".drake_lvdt_write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        message = f"is not writable: {err.strerror or err}"
        raise ParameterError(option, str(path), message) from None
    return p


def _parse_set(items) -> list[tuple[str, str]]:
    out = []
    for item in items or ():
        path, sep, value = item.partition("=")
        if not sep or not path.strip():
            raise ParameterError("--set", item, "is invalid: write PATH=VALUE, e.g. "
                                 "acquisition.lvdt.excitation_hz=2500")
        out.append((path.strip(), value.strip()))
    return out


def _base_config(args):
    from drake_lvdt.config import LoopConfig, load_toml

    cfg = LoopConfig()
    if getattr(args, "config", None):
        path = Path(args.config)
        try:
            text = path.read_text()
        except OSError as err:
            message = f"cannot be read: {err.strerror}"
            raise ParameterError("--config", args.config, message) from None
        cfg = load_toml(text)
    return cfg


def _finish_config(cfg, args, assignments):
    from drake_lvdt.config import update

    condition = [(path, getattr(args, option)) for option, path in CONDITION_OPTIONS.items()
                 if _given(args, option)]
    cfg = update(cfg, condition + list(assignments) + _parse_set(getattr(args, "set", None)))
    temperature = getattr(args, "temperature", None)
    if temperature is not None:
        from drake_lvdt.tolerance.model import at_temperature
        from drake_lvdt.validation import check_range
        check_range("--temperature-c", temperature, -273.0, 300.0, "degC")
        cfg = at_temperature(cfg, temperature)
    return cfg


#: The flight-condition options of the commands that simulate or linearise, applied in this
#: order (a preset, then airspeed or altitude changed from it).
CONDITION_OPTIONS = {"condition": "actuator.condition",
                     "airspeed": "actuator.condition.airspeed_m_s",
                     "altitude": "actuator.condition.altitude_m"}


def _given(args, name) -> bool:
    return getattr(args, name, None) is not None


def step_config(args):
    """The LoopConfig of ``step`` (refusing options the configuration would ignore)."""
    cfg = _base_config(args)
    paths = []
    sensor = args.sensor or ("ideal" if cfg.acquisition is None else "acquisition")
    if sensor == "ideal":
        given = [f"--{n.replace('_', '-')}" for n in ACQUISITION_OPTIONS if _given(args, n)]
        if given:
            raise ParameterError(given[0], getattr(args, given[0][2:].replace("-", "_")),
                                 "has no effect with --sensor ideal (no acquisition chain): "
                                 "drop it or use --sensor acquisition")
        paths.append(("acquisition", "none"))
    elif cfg.acquisition is None:
        paths.append(("acquisition", _default_acquisition()))
    for option, path in (("algorithm", "acquisition.demod"), ("front_end", "acquisition.front_end"),
                         ("decimation", "acquisition.demod.decimation"),
                         ("noise_vrms", "acquisition.noise.rms_v"),
                         ("first_stage", "first_stage"), ("controller", "controller"),
                         ("duration", "simulation.duration_s"), ("seed", "simulation.seed")):
        if _given(args, option):
            paths.append((path, getattr(args, option)))
    kind = args.command
    if kind is not None:
        paths.append(("command", kind))
    from drake_lvdt.control import COMMANDS
    current = kind or COMMANDS.name_of(cfg.command)
    for option, users in COMMAND_OPTIONS.items():
        if _given(args, option):
            if current not in users:
                raise ParameterError(f"--{option}", getattr(args, option),
                                     f"has no effect with --command {current}: it belongs to "
                                     f"{', '.join(users)}")
            paths.append((f"command.{COMMAND_FIELDS[option]}", getattr(args, option)))
    return _finish_config(cfg, args, paths)


def _default_acquisition():
    from drake_lvdt.config import AcquisitionConfig
    return AcquisitionConfig()


# --- commands ------------------------------------------------------------------------------

def cmd_step(args) -> int:
    from drake_lvdt.loop import simulate

    cfg = step_config(args)       # validates everything before any simulation starts
    plot = writable_file("--plot", args.plot, PLOT_SUFFIXES)
    traces = writable_file("--traces", args.traces, TRACE_SUFFIXES)
    if args.dump_config:
        from drake_lvdt.config import dump_toml
        print(dump_toml(cfg), end="")
        return 0
    from drake_lvdt.control.command import StepCommand, TrimStepCommand
    from drake_lvdt.metrics import tail_peak_to_peak
    result = simulate(cfg, progress=not args.json)
    out = {"configuration": cfg.describe()}
    if isinstance(cfg.command, (StepCommand, TrimStepCommand)):
        out.update(result.step_metrics().as_dict())
        out["tail_peak_to_peak_deg"] = tail_peak_to_peak(result.t, result.surface_deg)
    else:
        out.update(final_surface_deg=float(result.surface_deg[-1]),
                   max_abs_surface_deg=float(abs(result.surface_deg).max()))
    out.update(integrator_steps=result.steps, events=result.events,
               timing={"wall_s": result.wall_s})
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(format_metrics(out))
    if plot is not None:
        from drake_lvdt.plots import plot_steps
        plot_steps([result], plot)
        if not args.json:
            print(f"plot written to {plot}")
    if traces is not None:
        write_traces(result, traces)
        if not args.json:
            print(f"traces written to {traces}")
    return 0


def format_metrics(m: dict) -> str:
    """Human-readable step metrics: a steady state only if the response settled."""
    lines = [f"{'configuration':>24s}: {m['configuration']}"]
    if "settled" in m:
        if m["settled"]:
            lines += [f"{'settled':>24s}: yes, in {m['settling_time_s']:.3f} s (1 % band)",
                      f"{'steady state':>24s}: {m['final_deg']:.4f} deg",
                      f"{'steady-state error':>24s}: {m['final_error_pct']:+.4f} %"]
        else:
            lines += [f"{'settled':>24s}: no (still outside the 1 % band in the final 0.3 s)",
                      f"{'final value':>24s}: {m['final_deg']:.4f} deg (mean of the last "
                      "0.3 s; not a steady state)"]
        lines += [f"{'overshoot':>24s}: {m['overshoot_pct']:.4f} %",
                  f"{'peak':>24s}: {m['peak_deg']:.4f} deg",
                  f"{'last 0.5 s peak to peak':>24s}: {m['tail_peak_to_peak_deg']:.5f} deg",
                  f"{'sensor error':>24s}: {m['sensor_error_mean_in']:+.5f} in, sd "
                  f"{m['sensor_error_std_in']:.5f} in (measured - true rod, final 0.3 s)"]
    else:
        lines += [f"{'final surface':>24s}: {m['final_surface_deg']:.4f} deg",
                  f"{'largest |surface|':>24s}: {m['max_abs_surface_deg']:.4f} deg"]
    lines += [f"{'integrator steps':>24s}: {m['integrator_steps']}",
              f"{'events':>24s}: {m['events']}",
              f"{'wall time':>24s}: {m['timing']['wall_s']:.2f} s"]
    return "\n".join(lines)


def write_traces(result, path: Path) -> None:
    """Time, command, surface, rod, measured position and servo current as CSV or NPZ."""
    import numpy as np

    traces = result.traces()
    if path.suffix.lower() == ".npz":
        np.savez(path, **traces)
        return
    names = list(traces)
    data = np.column_stack([traces[n] for n in names])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.9g")


def cmd_run(args) -> int:
    """The main job: the 30 deg step with the ideal sensor and each demodulator."""
    from dataclasses import replace

    from drake_lvdt.config import dump_toml
    from drake_lvdt.demod import DEMODULATORS
    from drake_lvdt.loop import simulate
    from drake_lvdt.plots import plot_steps, sensor_style
    from drake_lvdt.studies.runner import run_all

    base = _finish_config(_base_config(args), args, [])
    out = writable_dir("--out", args.out)
    if args.dump_config:
        print(dump_toml(base), end="")
        return 0
    acq = base.acquisition if base.acquisition is not None else _default_acquisition()
    configs = [replace(base, acquisition=None)] + [
        replace(base, acquisition=replace(acq, demod=DEMODULATORS.default(a)))
        for a in DEMODULATORS.names()]
    print(f"{base.command.amplitude_deg:g} deg step at {base.command.start_s:g} s, "
          f"{base.simulation.duration_s:g} s runs: ideal sensor and each demodulator "
          f"({args.jobs} parallel jobs)")
    results = run_all(simulate, configs, args.jobs, desc="runs")
    lines = ["| sensor | settled | steady state or final value [deg] | error [%] | "
             "settling (1 %) [s] | overshoot [%] |", "|---|---|---|---|---|---|"]
    for r in results:
        m = r.step_metrics()
        settle = "never" if m.settling_time_s is None else f"{m.settling_time_s:.3f}"
        lines.append(f"| {sensor_style(r.config)[0]} | {'yes' if m.settled else 'no'} | "
                     f"{m.final_deg:.3f} | {m.final_error_pct:+.3f} | {settle} | "
                     f"{m.overshoot_pct:.3f} |")
    table = "\n".join(lines)
    print(table)
    (out / "step_comparison.md").write_text(table + "\n")
    plot_steps(results, out / "step_comparison.png",
               title=f"{base.command.amplitude_deg:g} deg step: ideal sensor and each "
                     f"demodulator (seed {base.simulation.seed})")
    print(f"table: {out / 'step_comparison.md'}\nplot:  {out / 'step_comparison.png'}\n"
          "Dissertation tables and figures: drake-lvdt reproduce --out results --jobs 2")
    return 0


def cmd_reproduce(args) -> int:
    from drake_lvdt.studies.tables import check_only, reproduce

    from drake_lvdt.studies.chapter4 import READINGS
    from drake_lvdt.validation import check_choice, check_int_at_least

    only = check_only([s.strip() for s in args.only.split(",")] if args.only else None)
    check_int_at_least("--seeds", args.seeds, 1)
    check_choice("--reading", args.reading, tuple(READINGS))
    check_int_at_least("--jobs", args.jobs, 1)
    out = writable_dir("--out", args.out)
    path, n = reproduce(out, only, args.jobs, progress=lambda m: print(m, flush=True),
                        seeds=range(args.seeds), reading=args.reading,
                        algorithms=args.algorithm)
    print(f"wrote {out / 'tables.json'}, {path} and {n} figures in {out / 'figures'}")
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
        raise ParameterError("--no-render", False, "is needed: graphviz 'dot' was not found "
                             "(apt-get install graphviz), or pass --no-render for the .dot "
                             "files only")
    out = writable_dir("--out", args.out)
    for path in write_diagrams(out, render=render):
        print(path)
    return 0


def _parse_freqs(text: str, period_s: float) -> tuple:
    try:
        freqs = tuple(float(f) for f in text.split(",") if f.strip())
    except ValueError:
        raise ParameterError("--freqs", text, "is invalid: give comma-separated frequencies "
                             "in Hz, e.g. 0.2,1,5") from None
    if not freqs:
        raise ParameterError("--freqs", text, "is empty: give at least one frequency in Hz")
    nyquist = 0.5 / period_s
    for f in freqs:
        if not 0.0 < f < nyquist:
            raise ParameterError("--freqs", f, f"is outside the valid range (0, {nyquist:g}) Hz "
                                 "(below the Nyquist frequency of the control period)", "Hz")
    return freqs


def cmd_analyze(args) -> int:
    """Linearisation, sampled-data loop, margins and validation (drake_lvdt.analysis)."""
    from drake_lvdt.analysis.validation import DEFAULT_FREQUENCIES_HZ
    from drake_lvdt.config import dump_toml
    from drake_lvdt.validation import check_int_at_least, check_range

    paths = []
    if args.rod_damping is not None:
        check_range("--rod-damping", args.rod_damping, 0.0, 1e4, "lbf s/in")
        paths.append(("actuator.rod_damping_lbf_s_per_in", args.rod_damping))
    base = _finish_config(_base_config(args), args, paths)
    freqs = (_parse_freqs(args.freqs, base.control_period_s) if args.freqs
             else DEFAULT_FREQUENCIES_HZ)
    if not 0.0 < args.amplitude <= 5.0:
        raise ParameterError("--amplitude", args.amplitude, "is outside the valid range "
                             "(0, 5] deg (small-signal sine amplitude)", "deg")
    check_int_at_least("--jobs", args.jobs, 1)
    out = writable_dir("--out", args.out)
    if args.dump_config:
        print(dump_toml(base), end="")
        return 0
    from drake_lvdt.analysis.report import run_analysis

    summary = run_analysis(base, out, freqs, args.amplitude, args.jobs,
                           validate=not args.no_validation, progress=True)
    for key in ("gain_margin_db", "phase_margin_deg", "crossover_hz", "bandwidth_hz",
                "sensitivity_peak_db", "hydraulic_natural_hz", "hydraulic_damping"):
        v = summary[key]
        print(f"{key:>22s}: {'-' if v is None else f'{v:.4g}'}")
    print(f"wrote {out / 'analysis.json'}, {out / 'analysis_details.json'}, "
          f"{out / 'analysis.md'} and the figures in {out}")
    return 0


def cmd_envelope(args) -> int:
    """Margins over the flight envelope and the hybrid corners (studies.envelope)."""
    from drake_lvdt.studies.envelope import EnvelopeGrid, run_envelope
    from drake_lvdt.studies.envelope_report import summary
    from drake_lvdt.validation import check_int_at_least

    base = _finish_config(_base_config(args), args, [])
    check_int_at_least("--jobs", args.jobs, 1)
    out = writable_dir("--out", args.out)
    grid = EnvelopeGrid.quick() if args.quick else EnvelopeGrid()
    res = run_envelope(out, base, grid, args.jobs, progress=True)
    for s in summary(res["rows"], grid):
        gm = "-" if s["min_gain_margin_db"] is None else f"{s['min_gain_margin_db']:+.2f}"
        pm = "-" if s["min_phase_margin_deg"] is None else f"{s['min_phase_margin_deg']:+.1f}"
        print(f"{s['controller']:>10s} {s['sensor']:>36s}: stable {s['stable_points']:>2d}/"
              f"{s['points']}, min GM {gm} dB ({s['at_gain']}), min PM {pm} deg "
              f"({s['at_phase']}), meets 6 dB / 45 deg: {'yes' if s['meets'] else 'no'}")
    print(f"wrote {out / 'envelope.json'}, {out / 'envelope_hybrid.json'}, "
          f"{out / 'envelope.md'}, {len(res['figures'])} figures and traces/ in {out}")
    return 0


def cmd_readings(args) -> int:
    """Chapter 4 under each reading of the text, and the open-loop mechanisms."""
    from drake_lvdt.studies.chapter4_readings import SENSITIVITY_TABLES, run_readings
    from drake_lvdt.validation import check_int_at_least

    check_int_at_least("--seeds", args.seeds, 1)
    check_int_at_least("--frames", args.frames, 2)
    check_int_at_least("--jobs", args.jobs, 1)
    tables = (tuple(t.strip() for t in args.only.split(",")) if args.only
              else SENSITIVITY_TABLES)
    for t in tables:
        if t not in SENSITIVITY_TABLES:
            raise ParameterError("--only", t, "is not a table of the study: choose from "
                                 + ", ".join(SENSITIVITY_TABLES))
    out = writable_dir("--out", args.out)
    res = run_readings(out, tables, range(args.seeds), args.jobs, args.frames)
    print(res["markdown"])
    print(f"wrote {out / 'readings.json'} and {out / 'readings.md'}")
    return 0


def cmd_post_filter(args) -> int:
    """The post-demodulation filter's delay, margins and residual noise."""
    from drake_lvdt.studies.post_filter_study import run_post_filter_study
    from drake_lvdt.validation import check_int_at_least

    check_int_at_least("--jobs", args.jobs, 1)
    out = writable_dir("--out", args.out)
    res = run_post_filter_study(out, args.jobs)
    print(res["markdown"])
    print(f"wrote {out / 'post_filter.json'} and {out / 'post_filter.md'}")
    return 0


def cmd_demod_study(args) -> int:
    """Every demodulator in open loop through the real chain."""
    from drake_lvdt.studies.demod_study import run_demod_study
    from drake_lvdt.validation import check_int_at_least

    check_int_at_least("--jobs", args.jobs, 1)
    out = writable_dir("--out", args.out)
    _, md = run_demod_study(out, args.jobs, quick=args.quick)
    print(md)
    print(f"wrote {out / 'demod_study.json'}, {out / 'demod_study.md'} and "
          f"{out / 'demod_study.png'}")
    return 0


def _temperature_range(text):
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise ParameterError("--temperature-range", text, "is invalid: give LO,HI in degC, "
                             "e.g. -55,125") from None
    return lo, hi


def cmd_montecarlo(args) -> int:
    """Tolerance and temperature stack-up (Monte Carlo, RSS or worst case) on Dask."""
    from drake_lvdt.studies.montecarlo import make_study, run_study
    from drake_lvdt.studies.montecarlo_report import report_markdown

    if args.temperature_c is not None and args.temperature_range is not None:
        raise ParameterError("--temperature-c", args.temperature_c, "is invalid together "
                             "with --temperature-range: give one")
    base = _finish_config(_base_config(args), args, [])
    if args.dump_config:
        from drake_lvdt.config import dump_toml
        print(dump_toml(base), end="")
        return 0
    study = make_study(method=args.method, samples=args.samples, seed=args.seed,
                       loop=args.loop, algorithms=args.algorithm,
                       temperature_c=args.temperature_c,
                       temperature_range_c=_temperature_range(args.temperature_range)
                       if args.temperature_range else None,
                       tolerances=args.tolerances, base=base, noise_rms_v=args.noise_vrms)
    if args.workers is not None:
        from drake_lvdt.validation import check_int_at_least
        check_int_at_least("--workers", args.workers, 1)
    out = writable_dir("--out", args.out)
    summary = run_study(study, out, scheduler=args.scheduler, workers=args.workers)
    print(report_markdown(study, summary))
    print(f"wrote {out / 'samples.parquet'}, {out / 'summary.json'}, {out / 'report.md'} and "
          "the figures")
    return 0


def cmd_faults(args) -> int:
    """Wiring faults and DO-160 lightning: the catalogue with and without monitors."""
    from drake_lvdt.studies.faults import (DEFAULT_TIMES, format_bench, format_false_trips,
                                           format_summary, run_faults)
    from drake_lvdt.validation import check_int_at_least, check_nonnegative, check_positive

    try:
        times = (tuple(float(v) for v in args.times.split(",")) if args.times
                 else DEFAULT_TIMES)
    except ValueError:
        raise ParameterError("--times", args.times, "is invalid: give comma-separated "
                             "seconds, e.g. 0.1003,1.2015") from None
    check_positive("--duration", args.duration, "s")
    check_nonnegative("--noise-vrms", args.noise_vrms, "Vrms")
    check_nonnegative("--false-trip-s", args.false_trip_s, "s")
    check_int_at_least("--seed", args.seed, 0)
    check_int_at_least("--jobs", args.jobs, 1)
    out = writable_dir("--out", args.out)
    print(f"fault catalogue: times {', '.join(f'{t:g}' for t in times)} s, {args.duration} s "
          f"runs, {args.noise_vrms} Vrms, {args.false_trip_s} s false-trip runs "
          f"({args.jobs} parallel jobs)")
    res = run_faults(out, jobs=args.jobs, times=times, duration_s=args.duration,
                     noise_vrms=args.noise_vrms, false_trip_s=args.false_trip_s,
                     algorithm=args.algorithm, seed=args.seed, quick=args.quick)
    print(res["table"])
    print()
    print(format_false_trips(res["false_trips"], 1.12))
    print()
    print(format_bench(res["bench"]))
    print()
    print(format_summary(res["summary"]))
    print(f"table: {out / 'faults_table.md'}, data: {out / 'faults.json'}, figures: "
          f"{', '.join(res['figures'])} in {out / 'figures'}")
    s = res["summary"]
    ok = (s["excursion_ok"] and s["shorts_opens_detected_within_6ms"]
          and s["appendix_a_hardover_without_monitors"] and s["false_trip_runs_ok"]
          and s["lightning_within_ratings"])
    return 0 if ok else 1


def cmd_fdi(args) -> int:
    """The model-based monitor's campaigns (healthy, detection) on Dask."""
    from drake_lvdt.studies.fdi import Campaign, run_campaign
    from drake_lvdt.validation import check_int_at_least

    if args.workers is not None:
        check_int_at_least("--workers", args.workers, 1)
    options = {"seed": args.seed, "sensor": args.sensor}
    if args.runs is not None:
        options["runs"] = args.runs
    campaign = Campaign.quick(**options) if args.quick else Campaign(**options)
    out = writable_dir("--out", args.out)
    import logging

    import distributed  # noqa: F401  (its import sets its loggers' levels: quiet them after)
    for name in [n for n in logging.root.manager.loggerDict if n.startswith("distributed")]:
        logging.getLogger(name).setLevel(logging.ERROR)   # the cluster's shutdown chatter
    print(f"fdi campaign into {out}: {campaign.calibration_runs} calibration, "
          f"{campaign.runs} healthy ({campaign.sensor}), {campaign.validation_runs} paired "
          f"validation runs, the failure cases at {', '.join(campaign.detection_conditions)}")
    try:
        result = run_campaign(campaign, out, scheduler=args.scheduler, workers=args.workers)
    except (KeyboardInterrupt, SystemExit):
        print(f"interrupted: the finished runs are kept in {out} (one table per phase); the "
              "same command resumes", file=sys.stderr)
        return 130
    h = result["healthy"]
    print(f"healthy: {h['runs']} runs, {h['flight_hours']:.3f} flight hours, "
          f"{h['false_alarms']} false alarms, 95 % upper bound "
          f"{h['false_alarm_rate_upper95_per_fh']:.3g} per flight hour")
    print(f"wrote {out / 'fdi.json'}, {out / 'fdi.md'}, {out / 'thresholds.json'} and "
          f"{out / 'figures'}")
    return 0


def cmd_safety(args) -> int:
    """Probability per flight hour of losing the surface and of uncommanded motion."""
    import json

    from drake_lvdt.studies.safety import assess, load_coverage, load_rates
    from drake_lvdt.validation import check_positive

    check_positive("--flight-hours", args.flight_hours, "h")
    rates = load_rates(args.rates)
    coverage = load_coverage(args.fdi)
    out = writable_dir("--out", args.out)
    result = assess(rates, coverage, args.flight_hours)
    (out / "safety.json").write_text(json.dumps(result, indent=1))
    from drake_lvdt.studies.safety_report import write_report
    write_report(result, out)
    for r in result["rows"]:
        print(f"{r['architecture']:>8s}: loss {r['p_loss_per_fh']:.3g} /FH (dominant "
              f"{r['dominant']['loss'][0][0]}), uncommanded > {result['uncommanded_deg']:g} "
              f"deg {r['p_uncommanded_per_fh']:.3g} /FH (dominant "
              f"{r['dominant']['uncommanded'][0][0]})")
    print(f"wrote {out / 'safety.json'} and {out / 'safety.md'}")
    return 0


# --- the parser ----------------------------------------------------------------------------

def _config_options(p, temperature: bool = True) -> None:
    if temperature:
        p.add_argument("--temperature-c", dest="temperature", type=float, default=None,
                       help="temperature of the parts [degC]: the temperature coefficients "
                            "of drake_lvdt/tolerance/tolerances.csv applied to the "
                            "configuration's values, the demodulator's constants kept "
                            "(default: the parts' nominal values)")
    p.add_argument("--config", metavar="FILE", default=None,
                   help="TOML configuration (see --dump-config), applied before the options")
    p.add_argument("--set", metavar="PATH=VALUE", action="append", default=None,
                   help="set any parameter of the configuration tree, e.g. "
                        "acquisition.lvdt.excitation_hz=2500 (repeatable, applied last; "
                        "a variant's name selects it, 'none' switches a part off)")
    p.add_argument("--dump-config", action="store_true",
                   help="print the resulting configuration as TOML and stop")
    _condition_options(p)


def _dask_options(p) -> None:
    p.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="an existing Dask scheduler, e.g. tcp://HOST:8786 (default: a "
                        "LocalCluster on this machine)")
    p.add_argument("--workers", type=int, default=None,
                   help="LocalCluster worker processes (default: the CPUs)")


def _condition_options(p) -> None:
    from drake_lvdt.actuator.aero import CONDITIONS, MAX_ALTITUDE_M

    p.add_argument("--condition", choices=tuple(CONDITIONS), default=None,
                   help="flight condition: the hinge load's dynamic pressure and airspeed "
                        "(default: the configuration's, sizing)")
    p.add_argument("--airspeed", type=float, default=None, metavar="M_PER_S",
                   help="true airspeed [m/s], replacing the condition's")
    p.add_argument("--altitude", type=float, default=None, metavar="M",
                   help=f"ISA altitude [m], 0 to {MAX_ALTITUDE_M:g}, replacing the condition's")


def build_parser() -> argparse.ArgumentParser:
    from drake_lvdt.actuator.first_stage import FIRST_STAGES
    from drake_lvdt.control import COMMANDS, CONTROLLERS
    from drake_lvdt.demod import DEMODULATORS
    from drake_lvdt.frontends import FRONT_ENDS

    parser = argparse.ArgumentParser(prog="drake-lvdt", description=__doc__,
                                     formatter_class=HelpFormatter)
    sub = parser.add_subparsers(dest="subcommand", required=True)

    p = sub.add_parser("run", help="the 30 deg step: ideal sensor and each demodulator",
                       formatter_class=HelpFormatter)
    p.add_argument("--out", default="results", help="output folder")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    _config_options(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("step", help="one closed-loop run (a step by default)",
                       formatter_class=HelpFormatter,
                       description="One closed-loop run. Options left out keep the "
                                   "configuration's values (defaults: the dissertation's 30 "
                                   "deg step at 0.202 s, 2 s, through the acquisition chain "
                                   "with Oversampling/Averaging, no injected noise).")
    p.add_argument("--sensor", choices=("ideal", "acquisition"), default=None,
                   help="ideal: the true rod position; acquisition: LVDT ... demodulator "
                        "(default: acquisition)")
    p.add_argument("--algorithm", choices=DEMODULATORS.names(), default=None,
                   help="demodulator (default: oversampling_averaging)")
    p.add_argument("--decimation", type=int, default=None,
                   help="keep 1 sample in N (Table 4.6) (default: 1)")
    p.add_argument("--noise-vrms", type=float, default=None,
                   help="series noise at the LVDT [Vrms] (default: 0)")
    p.add_argument("--front-end", choices=FRONT_ENDS.names(), default=None,
                   help="analog front end formulation (default: frame)")
    p.add_argument("--first-stage", choices=FIRST_STAGES.names(), default=None,
                   help="EHSV first stage formulation (default: exact)")
    p.add_argument("--controller", choices=CONTROLLERS.names(), default=None,
                   help="position controller (default: pid)")
    p.add_argument("--command", choices=[n for n in COMMANDS.names() if n != "external"],
                   default=None, help="surface command profile (default: step)")
    p.add_argument("--amplitude", type=float, default=None,
                   help="command amplitude [deg], |A| <= 30 (default: 30)")
    p.add_argument("--start", "--step-time", dest="start", type=float, default=None,
                   help="command start [s] (default: 0.202)")
    p.add_argument("--rate", type=float, default=None,
                   help="ramp rate [deg/s] (--command ramp; default: 40)")
    p.add_argument("--frequency", type=float, default=None,
                   help="sine frequency [Hz], below the 250 Hz Nyquist frequency of the 2 ms "
                        "command (--command sine; default: 1)")
    p.add_argument("--hold", type=float, default=None,
                   help="doublet half-period, or the time at the trim before the step [s] "
                        "(--command doublet: default 0.5; trim_step: 1.3)")
    p.add_argument("--trim", type=float, default=None,
                   help="trim the small step starts from [deg] (--command trim_step; "
                        "default: 30)")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated seconds (default: 2)")
    p.add_argument("--seed", type=int, default=None,
                   help="seed of every random stream (default: 0)")
    _config_options(p)
    p.add_argument("--plot", default=None, metavar="FILE",
                   help="write a figure of the response (.png, .svg or .pdf)")
    p.add_argument("--traces", default=None, metavar="FILE",
                   help="write t, command, surface, rod, measured rod and servo current "
                        "(.csv or .npz)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.set_defaults(func=cmd_step)

    p = sub.add_parser("reproduce", help="the dissertation's tables and figures",
                       formatter_class=HelpFormatter)
    p.add_argument("--out", default="results", help="output folder")
    p.add_argument("--only", default=None,
                   help="comma-separated table ids, e.g. 2.4,3.8,4.5 (default: all)")
    p.add_argument("--jobs", type=int, default=1, help="parallel processes")
    p.add_argument("--seeds", type=int, default=5,
                   help="chapter 4: each figure the mean over seeds 0 .. N-1 (with its spread)")
    p.add_argument("--reading", default="text",
                   help="chapter 4: how the text is read, 'text' (closest to it) or 'model' "
                        "(this repository's earlier readings); docs/chapter4_readings.md")
    p.add_argument("--algorithm", action="append", choices=DEMODULATORS.names(), default=None,
                   help="chapter 4: the demodulators of the tables (repeatable; default all)")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("bench", help="wall seconds per simulated second, as ratios to Drake's "
                                     "floor measured in the same run",
                       formatter_class=HelpFormatter)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--repeats", type=int, default=5, help="median of this many (>= 3)")
    p.add_argument("--quick", action="store_true", help="skip the reproduce timing")
    p.add_argument("--scaling", action="store_true",
                   help="also time duration, ADC-rate and --jobs scaling")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("diagram", help="block diagrams (.dot, .svg, .png) of the model",
                       formatter_class=HelpFormatter)
    p.add_argument("--out", default="diagrams", help="output folder")
    p.add_argument("--no-render", action="store_true",
                   help="write the .dot files only (no graphviz needed)")
    p.set_defaults(func=cmd_diagram)

    p = sub.add_parser("analyze", help="linearisation, margins and frequency-response "
                                       "validation of the loop", formatter_class=HelpFormatter)
    p.add_argument("--out", default="results/analysis", help="output folder")
    p.add_argument("--freqs", default=None,
                   help="validation frequencies [Hz], comma-separated "
                        "(default 0.2,0.5,1,2,4,7,10,15,25)")
    p.add_argument("--amplitude", type=float, default=0.5,
                   help="sine command amplitude [deg] (halved above 10 Hz)")
    p.add_argument("--rod-damping", type=float, default=None,
                   help="override the actuator's viscous rod damping [lbf s/in] (model: 1)")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    p.add_argument("--no-validation", action="store_true",
                   help="linear analysis only (no hybrid simulations)")
    _config_options(p)
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser("envelope", help="margins over flight condition, trim, sensor and "
                       "controller; hybrid checks at the corners", formatter_class=HelpFormatter)
    p.add_argument("--out", default="results/envelope", help="output folder")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    p.add_argument("--quick", action="store_true",
                   help="ground and sizing, trims 0 and 30 deg, two sensors, one sine")
    p.add_argument("--config", metavar="FILE", default=None,
                   help="TOML configuration of the base loop (the grid sets condition, "
                        "controller, sensor and command)")
    p.add_argument("--set", metavar="PATH=VALUE", action="append", default=None,
                   help="set a parameter of the base loop (repeatable)")
    p.set_defaults(func=cmd_envelope)

    p = sub.add_parser("readings", help="chapter 4 under each reading of the text "
                       "(sensitivity table) and the detectors' open-loop bias",
                       formatter_class=HelpFormatter)
    p.add_argument("--out", default="results/readings", help="output folder")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    p.add_argument("--seeds", type=int, default=5, help="seeds 0 .. N-1 per figure")
    p.add_argument("--frames", type=int, default=50, help="open-loop frames per point")
    p.add_argument("--only", default=None, help="comma-separated tables (default: 4.5 to "
                   "4.11)")
    p.set_defaults(func=cmd_readings)

    p = sub.add_parser("post-filter", help="the post-demodulation filter: delay, margins and "
                       "residual noise per filter and cutoff", formatter_class=HelpFormatter)
    p.add_argument("--out", default="results/post_filter", help="output folder")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    p.set_defaults(func=cmd_post_filter)

    p = sub.add_parser("demod-study", help="every demodulator in open loop through the real "
                       "chain: bias, linearity, noise beside the Cramer-Rao bound, dynamics, "
                       "sensitivities, cost", formatter_class=HelpFormatter)
    p.add_argument("--out", default="results/demod_study", help="output folder")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    p.add_argument("--quick", action="store_true", help="5 positions, 3 noise levels, 10 and 70 Hz")
    p.set_defaults(func=cmd_demod_study)

    p = sub.add_parser("montecarlo", help="tolerance and temperature stack-up: Monte Carlo, "
                       "RSS or worst case, on Dask", formatter_class=HelpFormatter)
    p.add_argument("--samples", type=int, default=100, help="Monte Carlo samples")
    p.add_argument("--method", choices=("mc", "rss", "wc"), default="mc",
                   help="Monte Carlo, root-sum-square of sensitivities, or worst case")
    p.add_argument("--out", default="results/montecarlo",
                   help="output folder (a run into the same folder resumes)")
    _dask_options(p)
    p.add_argument("--seed", type=int, default=0, help="seed of the samples")
    p.add_argument("--temperature-c", type=float, default=None,
                   help="one temperature for every sample [degC]")
    p.add_argument("--temperature-range", default=None, metavar="LO,HI",
                   help="temperatures drawn uniformly (mc) or their ends and 25 degC (rss, "
                        "wc) [degC] (default -55,125)")
    p.add_argument("--loop", choices=("open", "closed"), default="open",
                   help="open: the chain with the rod held over the stroke; closed: the "
                        "2 s, 30 deg step")
    p.add_argument("--algorithm", action="append", choices=DEMODULATORS.names(),
                   default=None, help="demodulator (repeatable; default: all)")
    p.add_argument("--tolerances", default=None, metavar="FILE",
                   help="tolerance table (CSV; default drake_lvdt/tolerance/tolerances.csv)")
    p.add_argument("--noise-vrms", type=float, default=0.238,
                   help="noise of the chain [Vrms]")
    _config_options(p, temperature=False)
    p.set_defaults(func=cmd_montecarlo)

    p = sub.add_parser("faults", help="wiring faults and DO-160 lightning, with and without "
                                      "monitors", formatter_class=HelpFormatter)
    p.add_argument("--out", default="results/faults", help="output folder")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    p.add_argument("--times", default=None,
                   help="comma-separated fault times [s] (default 0.1003,0.3507,1.2015)")
    p.add_argument("--duration", type=float, default=2.0, help="simulated seconds per run")
    p.add_argument("--noise-vrms", type=float, default=0.12,
                   help="series noise in the catalogue runs [Vrms]")
    p.add_argument("--false-trip-s", type=float, default=10.0,
                   help="simulated seconds of each 1.12 Vrms false-trip run (0: skip)")
    p.add_argument("--algorithm", choices=DEMODULATORS.names(),
                   default="oversampling_averaging", help="demodulator of the catalogue")
    p.add_argument("--seed", type=int, default=0, help="seed of every random stream")
    p.add_argument("--quick", action="store_true",
                   help="smoke run: the first fault time, 1 s runs, two waveforms, 1 s "
                        "false-trip runs")
    p.set_defaults(func=cmd_faults)

    p = sub.add_parser("fdi", help="model-based monitoring: healthy (false alarms) and failure "
                       "(detection) campaigns on Dask", formatter_class=HelpFormatter)
    p.add_argument("--out", default="results/fdi",
                   help="output folder (a run into the same folder resumes)")
    _dask_options(p)
    p.add_argument("--runs", type=int, default=None,
                   help="healthy runs of 10 s (default 2000; --quick 6); may grow on resume")
    p.add_argument("--sensor", choices=("surrogate", "chain"), default="surrogate",
                   help="the healthy and calibration runs' sensor: the chain's surrogate "
                        "(its timing, static error and noise) or the chain itself")
    p.add_argument("--seed", type=int, default=0, help="seed of every draw")
    p.add_argument("--quick", action="store_true",
                   help="smoke run: 12 calibration, 6 healthy runs, one validation pair, one "
                        "condition, one OFC frequency, two amplitudes")
    p.set_defaults(func=cmd_fdi)

    p = sub.add_parser("safety", help="probability per flight hour of losing the surface and "
                       "of uncommanded motion, per architecture", formatter_class=HelpFormatter)
    p.add_argument("--out", default="results/safety", help="output folder")
    p.add_argument("--fdi", default=None, metavar="FILE",
                   help="the coverage: a drake-lvdt fdi fdi.json (default: the packaged "
                        "drake_lvdt/studies/fdi_coverage.json)")
    p.add_argument("--rates", default=None, metavar="FILE",
                   help="failure-rate table (CSV; default drake_lvdt/studies/failure_rates.csv)")
    p.add_argument("--flight-hours", type=float, default=3.0,
                   help="exposure time per flight [h]")
    p.set_defaults(func=cmd_safety)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as err:  # ParameterError: say which, exit before simulating
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
