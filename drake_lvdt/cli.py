"""Command line: ``drake-lvdt COMMAND [options]``, each command with its own ``--help``; the
README lists them in tables (``tests/test_docs.py`` checks those against this parser).

Every parameter is checked, and every output path tried, before any simulation starts; a bad
one stops the command with exit status 2 and a message naming it. ``step``, ``run``,
``analyze`` and ``montecarlo`` build a :class:`~drake_lvdt.config.LoopConfig` from, in order:
the defaults, ``--config FILE`` (TOML), the command's own options, and ``--set PATH=VALUE``
(repeatable); ``--dump-config`` prints the result as TOML and stops. ``envelope`` and
``robustness`` take ``--config`` and ``--set`` for the base loop their grids vary.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
from pathlib import Path

from drake_lvdt.validation import ParameterError

#: Options of ``step`` that only mean something with the acquisition chain.
ACQUISITION_OPTIONS = ("algorithm", "decimation", "noise_vrms", "front_end", "channels")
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
                             f"{' or '.join(suffixes)}", None)
    if p.is_dir():
        raise ParameterError(option, path, "is a folder: give a file name", None)
    folder = p.parent if str(p.parent) else Path(".")
    try:
        writable_dir(option, folder)
    except ParameterError as err:
        reason = err.rule.removeprefix("is not writable: ")
        raise ParameterError(option, path, f"cannot be written: the folder {folder} cannot "
                             f"hold it ({reason})", None) from None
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
        raise ParameterError(option, str(path), message, None) from None
    return p


def _parse_set(items) -> list[tuple[str, str]]:
    out = []
    for item in items or ():
        path, sep, value = item.partition("=")
        if not sep or not path.strip():
            raise ParameterError("--set", item, "is invalid: write PATH=VALUE, e.g. "
                                 "acquisition.lvdt.excitation_hz=2500", None)
        if not value.strip():
            raise ParameterError("--set", item, "is invalid: the value after '=' is empty",
                                 None)
        out.append((path.strip(), value.strip()))
    return out


def _base_config(args, base=None):
    """``base`` (default ``LoopConfig()``) with ``--config FILE`` (TOML, UTF-8, a byte-order
    mark allowed) on top."""
    from drake_lvdt.config import LoopConfig
    from drake_lvdt.config_io import load_toml
    from drake_lvdt.validation import read_text

    cfg = LoopConfig() if base is None else base
    if getattr(args, "config", None) is not None:
        if not args.config.strip():
            raise ParameterError("--config", args.config, "is empty: give a TOML file", None)
        path = Path(args.config)
        if path.is_dir():
            raise ParameterError("--config", args.config, "is a folder: give a TOML file", None)
        cfg = load_toml(read_text(path, "--config"), cfg, source=str(path))
    return cfg


def _overrides(option_path: str, set_path: str) -> bool:
    """A ``--set`` of ``set_path`` replaces what an option set at ``option_path``: the same
    path, or a group that holds it."""
    return set_path == option_path or option_path.startswith(set_path + ".")


def _finish_config(cfg, args, assignments):
    """``cfg`` with the command's options (``assignments``: (path, value[, option])), then
    ``--set`` (last), then ``--temperature-c``. An option whose path a ``--set`` replaces
    has no effect: refused, naming both."""
    from drake_lvdt.config_io import update

    options = [(path, getattr(args, option), f"--{option}")
               for option, path in CONDITION_OPTIONS.items() if _given(args, option)]
    options += [(a[0], a[1], a[2] if len(a) > 2 else None) for a in assignments]
    sets = _parse_set(getattr(args, "set", None))
    for path, value, option in options:
        for set_path, set_value in sets:
            if option and _overrides(path, set_path):
                raise ParameterError(option, value, f"has no effect: --set {set_path}="
                                     f"{set_value} replaces it (give one of them)", None)
    cfg = update(cfg, [(p, v) for p, v, _ in options] + sets)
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
    """Whether option ``name`` (its dest) was given on the command line (``main`` records
    them; without that record, whether it holds a value)."""
    explicit = getattr(args, "explicit", None)
    if explicit is not None:
        return name in explicit
    return getattr(args, name, None) is not None


def explicit_options(parser, argv: list[str]) -> set[str]:
    """The dests of the options ``argv`` gives (``--opt V`` or ``--opt=V``)."""
    commands = getattr(parser, "commands", {})
    if not argv or argv[0] not in commands:
        return set()
    actions = commands[argv[0]]._option_string_actions
    return {actions[t.partition("=")[0]].dest for t in argv[1:]
            if t.startswith("--") and t.partition("=")[0] in actions}


def refuse_with_dump_config(args, names) -> None:
    """``--dump-config`` prints the configuration and stops: an option that only acts on a
    run (an output file, the jobs, the output folder) has no effect beside it."""
    if not getattr(args, "dump_config", False):
        return
    for name in names:
        if _given(args, name):
            raise ParameterError(_option(name), getattr(args, name), "has no effect with "
                                 "--dump-config, which prints the configuration and stops",
                                 None)


#: ``step``'s options that set one path of the tree.
STEP_PATHS = (("algorithm", "acquisition.demod"), ("front_end", "acquisition.front_end"),
              ("decimation", "acquisition.demod.decimation"),
              ("noise_vrms", "acquisition.noise.rms_v"), ("channels", "redundancy.channels"),
              ("first_stage", "first_stage"),
              ("controller", "controller"), ("duration", "simulation.duration_s"),
              ("seed", "simulation.seed"))


def _option(name: str) -> str:
    return "--" + name.replace("_", "-")


def step_config(args):
    """The LoopConfig of ``step`` (refusing options the configuration would ignore: an
    acquisition option with the ideal sensor, a profile's option with another profile, an
    option a ``--set`` replaces)."""
    from drake_lvdt.control import COMMANDS

    cfg = _base_config(args)
    selection = []
    if args.sensor == "ideal":
        selection.append(("acquisition", "none", "--sensor"))
    elif args.sensor == "acquisition" and cfg.acquisition is None:
        selection.append(("acquisition", _default_acquisition(), "--sensor"))
    if args.command is not None:
        selection.append(("command", args.command, "--command"))
    # what the run will be (its sensor and command profile), before the options that
    # belong to one of them are applied
    shape = _finish_config(cfg, argparse.Namespace(set=args.set), selection)
    if shape.acquisition is None:
        for name in ACQUISITION_OPTIONS:
            if _given(args, name):
                raise ParameterError(_option(name), getattr(args, name), "has no effect with "
                                     "the ideal sensor (--sensor ideal or acquisition=none: no "
                                     "acquisition chain): drop it or use --sensor acquisition",
                                     None)
    current = COMMANDS.name_of(shape.command)
    paths = list(selection)
    for option, path in STEP_PATHS:
        if _given(args, option):
            paths.append((path, getattr(args, option), _option(option)))
    for option, users in COMMAND_OPTIONS.items():
        if _given(args, option):
            if current not in users:
                raise ParameterError(_option(option), getattr(args, option),
                                     f"has no effect with --command {current}: it belongs to "
                                     f"{', '.join(users)}", None)
            paths.append((f"command.{COMMAND_FIELDS[option]}", getattr(args, option),
                          _option(option)))
    return _finish_config(cfg, args, paths)


def _default_acquisition():
    from drake_lvdt.config import AcquisitionConfig
    return AcquisitionConfig()


# --- commands ------------------------------------------------------------------------------

def cmd_step(args) -> int:
    from drake_lvdt.loop import simulate

    refuse_with_dump_config(args, ("plot", "traces", "json"))
    cfg = step_config(args)       # validates everything before any simulation starts
    plot = writable_file("--plot", args.plot, PLOT_SUFFIXES)
    traces = writable_file("--traces", args.traces, TRACE_SUFFIXES)
    if args.dump_config:
        from drake_lvdt.config_io import dump_toml
        print(dump_toml(cfg), end="")
        return 0
    from drake_lvdt.control.command import StepCommand, TrimStepCommand
    from drake_lvdt.metrics import FINAL_WINDOW_S, final_window_for, tail_peak_to_peak
    saturation_warning(cfg)
    result = simulate(cfg, progress=not args.json)
    out = {"configuration": cfg.describe()}
    if isinstance(cfg.command, (StepCommand, TrimStepCommand)):
        m = result.step_metrics()
        out.update(m.as_dict(), final_window_nominal_s=FINAL_WINDOW_S,
                   time_after_step_s=float(result.t[-1]) - _step_time(cfg.command))
        if not m.settled:
            out["overshoot_pct"] = None          # a peak over a value that is not steady
        window = final_window_for(float(result.t[-1]), _step_time(cfg.command), 0.5)
        out.update(tail_window_s=window,
                   tail_peak_to_peak_deg=tail_peak_to_peak(result.t, result.surface_deg,
                                                           window))
    else:
        out.update(final_surface_deg=float(result.surface_deg[-1]),
                   max_abs_surface_deg=float(abs(result.surface_deg).max()))
    if result.redundancy_status is not None:
        out["redundancy"] = _redundancy_outcome(result.redundancy_status[:, -1])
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


def _step_time(command) -> float:
    """When the step of a step-like profile happens [s]."""
    return getattr(command, "step_time_s", getattr(command, "start_s", 0.0))


def _redundancy_outcome(state) -> dict:
    """The redundant sensing's final state: mode, channels in use, isolations."""
    from drake_lvdt.redundancy.monitor import CAUSE_NAMES, MODE_NAMES, channel_field, field

    causes = channel_field(state, "isolation_cause")
    return {"mode": MODE_NAMES[int(field(state, "mode"))],
            "channels_in_use": int(field(state, "channels_in_use")),
            "isolated": {f"channel_{k + 1}": CAUSE_NAMES[int(c)]
                         for k, c in enumerate(causes) if c > 0},
            "passivation": CAUSE_NAMES[int(field(state, "cause"))]}


def format_metrics(m: dict) -> str:
    """Human-readable step metrics: a steady state and an overshoot only if the response
    settled; a final window shorter than the nominal one is said."""
    lines = [f"{'configuration':>24s}: {m['configuration']}"]
    if "settled" in m:
        w = m["final_window_s"]
        window = f"the last {w:.3g} s"
        if w < m["final_window_nominal_s"]:
            window += (f", shortened from {m['final_window_nominal_s']:g} s: the run has "
                       f"{m['time_after_step_s']:.3g} s after the step")
        if m["settled"]:
            lines += [f"{'settled':>24s}: yes, in {m['settling_time_s']:.3f} s (1 % band)",
                      f"{'steady state':>24s}: {m['final_deg']:.4f} deg (mean of {window})",
                      f"{'steady-state error':>24s}: {m['final_error_pct']:+.4f} %",
                      f"{'overshoot':>24s}: {m['overshoot_pct']:.4f} %"]
        else:
            lines += [f"{'settled':>24s}: no (still outside the 1 % band in {window})",
                      f"{'final value':>24s}: {m['final_deg']:.4f} deg (mean of {window}; "
                      "not a steady state)",
                      f"{'overshoot':>24s}: - (not settled: no steady state to pass)"]
        tail = f"last {m['tail_window_s']:.3g} s peak to peak"
        lines += [f"{'peak':>24s}: {m['peak_deg']:.4f} deg",
                  f"{tail:>24s}: {m['tail_peak_to_peak_deg']:.5f} deg",
                  f"{'sensor error':>24s}: {m['sensor_error_mean_in']:+.5f} in, sd "
                  f"{m['sensor_error_std_in']:.5f} in (measured - true rod, {window})"]
    else:
        lines += [f"{'final surface':>24s}: {m['final_surface_deg']:.4f} deg",
                  f"{'largest |surface|':>24s}: {m['max_abs_surface_deg']:.4f} deg"]
    if "redundancy" in m:
        r = m["redundancy"]
        isolated = ", ".join(f"{k} ({v})" for k, v in r["isolated"].items()) or "none"
        lines.append(f"{'redundant sensing':>24s}: {r['mode']}, {r['channels_in_use']} "
                     f"channels in use, isolated: {isolated}")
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


def run_configs(base) -> list:
    """``run``'s loops: the ideal sensor and each registered demodulator, all from ``base``
    (each demodulator with the parameters the configuration changed, where it has them:
    ``config.each_demodulator``). Refuses what ``run`` cannot honour: a command other than a
    step (``run`` compares step responses) and ``acquisition = none`` (it always runs the
    ideal sensor and the chain)."""
    from dataclasses import replace

    from drake_lvdt.config import each_demodulator
    from drake_lvdt.control.command import StepCommand

    if not isinstance(base.command, StepCommand):
        from drake_lvdt.control import COMMANDS
        raise ParameterError("command", COMMANDS.name_of(base.command), "has no effect on "
                             "run, which compares step responses: set the step's amplitude or "
                             "start, or use step --command for one run of another profile",
                             None)
    if base.acquisition is None:
        raise ParameterError("acquisition", "none", "has no effect on run, which runs the "
                             "ideal sensor beside every demodulator: drop it (step --sensor "
                             "ideal runs the ideal sensor alone)", None)
    acq = base.acquisition
    names, left_out = _run_demodulators(base, acq)
    configs = [replace(base, acquisition=None, redundancy=type(base.redundancy)())] + [
        replace(base, acquisition=replace(acq, demod=d)) for d in each_demodulator(acq, names)]
    return configs, left_out


def cmd_run(args) -> int:
    """The main job: the 30 deg step with the ideal sensor and each demodulator."""
    from drake_lvdt.config import changed_fields
    from drake_lvdt.config_io import dump_toml
    from drake_lvdt.loop import simulate
    from drake_lvdt.plots import plot_steps, run_parts
    from drake_lvdt.studies.runner import run_all
    from drake_lvdt.validation import check_int_at_least

    refuse_with_dump_config(args, ("out", "jobs"))
    check_int_at_least("--jobs", args.jobs, 1)
    channels = [("redundancy.channels", args.channels)] if _given(args, "channels") else []
    base = _finish_config(_base_config(args), args, channels)
    configs, left_out = run_configs(base)
    if args.dump_config:
        print(dump_toml(base), end="")
        return 0
    out = writable_dir("--out", args.out)
    saturation_warning(base)
    print(f"{base.command.amplitude_deg:g} deg step at {base.command.start_s:g} s, "
          f"{base.simulation.duration_s:g} s runs: ideal sensor and each demodulator "
          f"({args.jobs} parallel jobs)")
    if left_out:
        print(f"{base.redundancy.channels} channels each: left out, no derived cross-channel "
              f"threshold (drake-lvdt thresholds): {', '.join(left_out)}")
    changed = changed_fields(base.acquisition.demod)
    if changed:
        print("demodulator parameters from the configuration: " + ", ".join(
            f"{k} = {v!r}" for k, v in changed.items()) + " (each demodulator that has them)")
    results = run_all(simulate, configs, args.jobs, desc="runs")
    lines = ["| sensor | settled | steady state or final value [deg] | error [%] | "
             "settling (1 %) [s] | overshoot [%] |", "|---|---|---|---|---|---|"]
    for r in results:
        m = r.step_metrics()
        settle = "never" if m.settling_time_s is None else f"{m.settling_time_s:.3f}"
        over = f"{m.overshoot_pct:.3f}" if m.settled else "- (not settled)"
        lines.append(f"| {run_parts(r.config)['sensor']} | {'yes' if m.settled else 'no'} | "
                     f"{m.final_deg:.3f} | {m.final_error_pct:+.3f} | {settle} | {over} |")
    table = "\n".join(lines)
    print(table)
    (out / "step_comparison.md").write_text(table + "\n")
    plot_steps(results, out / "step_comparison.png",
               title=f"{base.command.amplitude_deg:g} deg step: ideal sensor and each "
                     f"demodulator")
    print(f"table: {out / 'step_comparison.md'}\nplot:  {out / 'step_comparison.png'}\n"
          "Dissertation tables and figures: drake-lvdt reproduce --out results --jobs 2")
    return 0


def saturation_warning(cfg, frames: int = 3) -> float:
    """Warn (stderr) when the configured noise makes the converters clip: the fraction of
    samples at code 0 or full scale over ``frames`` open-loop frames at full stroke (the
    frame front end's chain; 0 below the dissertation's largest noise, 1.12 Vrms, which
    clips none). Returns the fraction."""
    acq = cfg.acquisition
    if acq is None or acq.noise.rms_v <= 1.12 or acq.front_end.name != "frame":
        return 0.0
    import numpy as np

    from drake_lvdt.studies.open_loop import static_codes

    codes = static_codes(acq, [cfg.actuator.kinematics.stroke_in], frames, [cfg.simulation.seed])
    clipped = float(np.mean((codes <= 0) | (codes >= acq.adc[0].max_code)))
    if clipped > 0.0:
        print(f"warning: acquisition.noise.rms_v = {acq.noise.rms_v:g} Vrms clips "
              f"{100 * clipped:.3g} % of the converters' samples (open loop, rod at its "
              f"stroke end, {frames} frames): the demodulators see a saturated signal",
              file=sys.stderr)
    return clipped


def _run_demodulators(base, acq) -> tuple:
    """(the demodulators ``run`` compares, those left out): with redundant channels, those
    whose pair has a derived threshold (unless ``redundancy.monitor.threshold_in`` is
    given)."""
    from dataclasses import replace

    from drake_lvdt.demod import DEMODULATORS

    if base.redundancy.channels == 1 or base.redundancy.monitor.threshold_in is not None:
        return DEMODULATORS.names(), []
    from drake_lvdt.redundancy.thresholds import threshold_in

    names, left = [], []
    for a in DEMODULATORS.names():
        chain = replace(acq, demod=DEMODULATORS.default(a))
        try:
            threshold_in([chain, chain])
            names.append(a)
        except ParameterError:
            left.append(a)
    return names, left


def cmd_reproduce(args) -> int:
    from drake_lvdt.studies.tables import check_only, reproduce

    from drake_lvdt.studies.chapter4 import READINGS
    from drake_lvdt.validation import check_choice, check_int_at_least

    from drake_lvdt.studies.tables import tables

    only = check_only(split_list("--only", args.only)) if args.only is not None else None
    chapter4 = only is None or any(tables()[t].study == "chapter4" for t in only)
    for name in ("seeds", "reading", "algorithm"):
        if getattr(args, name) is not None and not chapter4:
            raise ParameterError(_option(name), getattr(args, name), "has no effect: --only "
                                 f"{args.only} selects no chapter-4 table (4.5 to 4.11, A.1, "
                                 "the demodulators' own)", None)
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


def cmd_bench(args) -> int:
    from drake_lvdt.bench import format_table, run_bench
    from drake_lvdt.validation import check_int_at_least

    check_int_at_least("--repeats", args.repeats, 3)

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


def split_list(option: str, text: str) -> list[str]:
    """The comma-separated items of ``text``; an empty list or an empty item (``1,,2``) is
    refused (an empty list never means "everything")."""
    items = [t.strip() for t in text.split(",")]
    if not text.strip():
        raise ParameterError(option, text, "is empty: give at least one item (leave the "
                             "option out for the default)", None)
    if not all(items):
        raise ParameterError(option, text, "has an empty item: separate the items with one "
                             "comma each", None)
    return items


def number_list(option: str, text: str, unit: str, example: str) -> tuple:
    """``split_list`` of numbers."""
    items = split_list(option, text)
    try:
        return tuple(float(f) for f in items)
    except ValueError:
        raise ParameterError(option, text, f"is invalid: give comma-separated numbers in "
                             f"{unit}, e.g. {example}", None) from None


def _parse_freqs(text: str, period_s: float) -> tuple:
    freqs = number_list("--freqs", text, "Hz", "0.2,1,5")
    nyquist = 0.5 / period_s
    for f in freqs:
        if not 0.0 < f < nyquist:
            raise ParameterError("--freqs", f, f"is outside the valid range (0, {nyquist:g}) Hz "
                                 "(below the Nyquist frequency of the control period)", "Hz")
    return freqs


def cmd_analyze(args) -> int:
    """Linearisation, sampled-data loop, margins and validation (drake_lvdt.analysis)."""
    from drake_lvdt.analysis.validation import DEFAULT_FREQUENCIES_HZ
    from drake_lvdt.config_io import dump_toml
    from drake_lvdt.validation import check_int_at_least, check_range

    refuse_with_dump_config(args, ("out", "jobs", "freqs", "amplitude", "no_validation"))
    paths = []
    if args.rod_damping is not None:
        check_range("--rod-damping", args.rod_damping, 0.0, 1e4, "lbf s/in")
        paths.append(("actuator.rod_damping_lbf_s_per_in", args.rod_damping, "--rod-damping"))
    base = _finish_config(_base_config(args), args, paths)
    if args.no_validation:
        for name in ("freqs", "amplitude"):
            if getattr(args, name) is not None:
                raise ParameterError(_option(name), getattr(args, name), "has no effect with "
                                     "--no-validation (it sets the hybrid validation's sines)",
                                     None)
    freqs = (_parse_freqs(args.freqs, base.control_period_s) if args.freqs is not None
             else DEFAULT_FREQUENCIES_HZ)
    amplitude = 0.5 if args.amplitude is None else args.amplitude
    if not 0.0 < amplitude <= 5.0:
        raise ParameterError("--amplitude", amplitude, "is outside the valid range "
                             "(0, 5] deg (small-signal sine amplitude)", "deg")
    check_int_at_least("--jobs", args.jobs, 1)
    if args.dump_config:
        print(dump_toml(base), end="")
        return 0
    out = writable_dir("--out", args.out)
    from drake_lvdt.analysis.report import run_analysis

    summary = run_analysis(base, out, freqs, amplitude, args.jobs,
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

    _refuse_grid_paths(args, "envelope", ENVELOPE_GRID_PATHS)
    base = _finish_config(_base_config(args), args, [])
    check_int_at_least("--jobs", args.jobs, 1)
    seeds = _envelope_seeds(args)
    out = writable_dir("--out", args.out)
    grid = EnvelopeGrid.quick(seeds) if args.quick else EnvelopeGrid(seeds=seeds)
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


def _envelope_seeds(args) -> int:
    """``envelope --seeds``: the noise realisations per noisy hybrid run (2 or more)."""
    from drake_lvdt.studies.envelope import QUICK_SEEDS, SEEDS
    from drake_lvdt.validation import check_int_at_least

    if args.seeds is None:
        return QUICK_SEEDS if args.quick else SEEDS
    return check_int_at_least("--seeds", args.seeds, 2)


#: What the envelope's grid sets at each of its points (a ``--set`` there has no effect).
ENVELOPE_GRID_PATHS = ("actuator.condition", "controller", "command", "acquisition.demod",
                       "simulation.duration_s", "simulation.log_period_s")
#: What the robustness study's grid and uncertainty set set at each of its points.
ROBUSTNESS_GRID_PATHS = ENVELOPE_GRID_PATHS + (
    "first_stage", "actuator.bulk_modulus_psi", "actuator.rated_flow_gpm",
    "actuator.null_pressure_gain_ratio", "actuator.supply_pressure_psi",
    "actuator.coulomb_friction_lbf")


def _refuse_grid_paths(args, study: str, grid_paths) -> None:
    """Refuse a ``--set`` that the study's grid overrides at every point."""
    for path, value in _parse_set(args.set):
        for grid_path in grid_paths:
            if _overrides(path, grid_path) or _overrides(grid_path, path):
                raise ParameterError("--set", f"{path}={value}", f"has no effect: the "
                                     f"{study}'s grid sets {grid_path} at every point "
                                     "(conditions, controllers, sensors, commands, the "
                                     "uncertainty set)", None)


def _study_base(args, default, check):
    """The base configuration of a study: ``default`` with ``--config``, the options and
    ``--set`` (``_finish_config``), refused where the study would ignore it (``check``);
    beside ``--dump-config``, the study's own options are refused."""
    refuse_with_dump_config(args, ("out", "jobs", "seeds", "frames", "only", "quick"))
    base = _finish_config(_base_config(args, default), args, [])
    check(base)
    return base


def _dump(base) -> int:
    from drake_lvdt.config_io import dump_toml
    print(dump_toml(base), end="")
    return 0


def cmd_robustness(args) -> int:
    """Worst-case margins over envelope x uncertainty set, the hybrid loop at the worst
    points, dynamic stiffness (studies.robustness)."""
    from dataclasses import replace

    from drake_lvdt.studies import uncertainty
    from drake_lvdt.studies.robustness import RobustnessGrid, run_robustness
    from drake_lvdt.studies.robustness_report import per_controller
    from drake_lvdt.validation import check_int_at_least

    _refuse_grid_paths(args, "robustness study", ROBUSTNESS_GRID_PATHS)
    base = _finish_config(_base_config(args), args, [])
    check_int_at_least("--jobs", args.jobs, 1)
    uncertainty.load(args.uncertainty)                 # refused before any work
    grid = RobustnessGrid.quick() if args.quick else RobustnessGrid()
    if args.controllers is not None:
        grid = replace(grid, controllers=_controller_list(args.controllers))
    out = writable_dir("--out", args.out)
    res = run_robustness(out, base, grid, args.jobs, progress=True,
                         uncertainty_file=args.uncertainty)
    for e in per_controller(res["rows"]):
        print(f"{e['controller']:>16s}: rows meeting the {e['requirement']} requirement "
              f"{e['rows_meeting']}/{e['rows']}, min GM {_signed(e['gain_margin_db'], '.2f')} "
              f"dB, min PM {_signed(e['phase_margin_deg'], '.1f')} deg, min disk margin "
              f"{_signed(e['disk_margin'], '.3f')}")
    cycles = sum(r["limit_cycle"] for r in res["hybrid"] if r["kind"] != "step_30deg")
    print(f"hybrid runs {len(res['hybrid'])}, limit cycles {cycles}")
    print(f"wrote {out / 'robustness.json'}, {out / 'robustness.md'}, "
          f"{out / 'robustness_summary.json'}, {len(res['figures'])} figures and traces/ in "
          f"{out}")
    return 0


def _controller_list(text: str) -> tuple:
    """``--controllers``' comma-separated names, each a registered controller, once."""
    from drake_lvdt.control import CONTROLLERS

    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise ParameterError("--controllers", text, "is invalid: name one or more controllers")
    for n in names:
        if n not in CONTROLLERS:
            raise ParameterError("--controllers", text, f"is invalid: {n!r} is not a "
                                 "controller: choose from " + ", ".join(CONTROLLERS.names()))
    if len(set(names)) < len(names):
        raise ParameterError("--controllers", text, "is invalid: names a controller twice")
    return names


def _signed(v, spec: str) -> str:
    return "-" if v is None else format(v, "+" + spec)


def cmd_readings(args) -> int:
    """Chapter 4 under each reading of the text, and the open-loop mechanisms."""
    from drake_lvdt.config import LoopConfig
    from drake_lvdt.studies.chapter4_readings import (SENSITIVITY_TABLES, check_study_base,
                                                      run_readings)
    from drake_lvdt.validation import check_int_at_least

    base = _study_base(args, LoopConfig(), check_study_base)
    if args.dump_config:
        return _dump(base)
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


def cmd_identify(args) -> int:
    """Chapter 4's open choices identified from its own tables (proxies, then closed loop)."""
    from dataclasses import replace

    from drake_lvdt.studies.chapter4_identification import QUICK_PLAN, SearchPlan
    from drake_lvdt.studies.chapter4_identification import run_identification
    from drake_lvdt.validation import check_int_at_least

    check_int_at_least("--jobs", args.jobs, 1)
    if args.seeds is not None:
        check_int_at_least("--seeds", args.seeds, 1)
    plan = QUICK_PLAN if args.quick else SearchPlan()
    if args.seeds is not None:
        plan = replace(plan, seeds=tuple(range(args.seeds)))
    out = writable_dir("--out", args.out)
    res = run_identification(out, plan, args.jobs, progress=True)
    print(res["markdown"])
    print(f"wrote {out / 'identification.json'} and {out / 'identification.md'}")
    return 0


def cmd_real_lvdt(args) -> int:
    """A real LVDT (its model card) against its datasheet's figures, through the chain."""
    from drake_lvdt.studies.real_lvdt import load_card, run_real_lvdt

    card = load_card(args.card)
    out = writable_dir("--out", args.out)
    res = run_real_lvdt(out, card)
    print(res["markdown"])
    print(f"wrote {out / 'real_lvdt.json'} and {out / 'real_lvdt.md'}")
    return 0


def cmd_post_filter(args) -> int:
    """The post-demodulation filter's delay, margins and residual noise."""
    from drake_lvdt.studies.post_filter_study import (check_study_base, default_base,
                                                      run_post_filter_study)
    from drake_lvdt.validation import check_int_at_least

    base = _study_base(args, default_base(), check_study_base)
    if args.dump_config:
        return _dump(base)
    check_int_at_least("--seeds", args.seeds, 2)
    check_int_at_least("--jobs", args.jobs, 1)
    out = writable_dir("--out", args.out)
    res = run_post_filter_study(out, args.jobs, base=base, seeds=args.seeds)
    print(res["markdown"])
    print(f"wrote {out / 'post_filter.json'} and {out / 'post_filter.md'}")
    return 0


def cmd_demod_study(args) -> int:
    """Every demodulator in open loop through the real chain."""
    from drake_lvdt.studies.demod_study import check_study_base, default_base, run_demod_study
    from drake_lvdt.validation import check_int_at_least

    base = _study_base(args, default_base(), check_study_base)
    if args.dump_config:
        return _dump(base)
    check_int_at_least("--seeds", args.seeds, 2)
    check_int_at_least("--jobs", args.jobs, 1)
    out = writable_dir("--out", args.out)
    _, md = run_demod_study(out, args.jobs, quick=args.quick, base=base, seeds=args.seeds)
    print(md)
    print(f"wrote {out / 'demod_study.json'}, {out / 'demod_study.md'} and "
          f"{out / 'demod_study.png'}")
    return 0


def _temperature_range(text):
    values = number_list("--temperature-range", text, "degC", "-55,125")
    if len(values) != 2 or values[0] > values[1]:
        raise ParameterError("--temperature-range", text, "is invalid: give LO,HI in degC "
                             "with LO <= HI, e.g. -55,125", None)
    return values


#: The largest Monte Carlo: its table (some 100 columns a sample) stays within a few GB.
MAX_SAMPLES = 1_000_000


def cmd_montecarlo(args) -> int:
    """Tolerance and temperature stack-up (Monte Carlo, RSS or worst case) on Dask."""
    from drake_lvdt.studies.montecarlo import default_base, evaluations, make_study, run_study
    from drake_lvdt.studies.montecarlo_report import report_markdown
    from drake_lvdt.validation import check_int_at_least

    if args.temperature_c is not None and args.temperature_range is not None:
        raise ParameterError("--temperature-c", args.temperature_c, "is invalid together "
                             "with --temperature-range: give one", None)
    refuse_with_dump_config(args, ("out", "scheduler", "workers", "samples", "method", "seed",
                                   "temperature_c", "temperature_range", "loop", "algorithm",
                                   "tolerances", "age_hours", "ageing"))
    if args.ageing is not None and not args.age_hours:
        raise ParameterError("--ageing", args.ageing, "has no effect without --age-hours "
                             "(new parts)", None)
    if args.samples is not None and args.method != "mc":
        raise ParameterError("--samples", args.samples, f"has no effect with --method "
                             f"{args.method}: its evaluations follow from the tolerance rows "
                             "and temperatures", None)
    samples = 100 if args.samples is None else args.samples
    check_int_at_least("--samples", samples, 1)
    if samples > MAX_SAMPLES:
        raise ParameterError("--samples", samples, f"is invalid: at most {MAX_SAMPLES:,} "
                             "(split a larger study into runs with other --seed)", None)
    _check_dask_options(args)
    noise = ([("acquisition.noise.rms_v", args.noise_vrms, "--noise-vrms")]
             if args.noise_vrms is not None else [])
    base = _finish_config(_base_config(args, default_base()), args, noise)
    if args.dump_config:
        from drake_lvdt.config_io import dump_toml
        print(dump_toml(base), end="")
        return 0
    study = make_study(method=args.method, samples=samples, seed=args.seed,
                       loop=args.loop, algorithms=args.algorithm,
                       temperature_c=args.temperature_c,
                       temperature_range_c=_temperature_range(args.temperature_range)
                       if args.temperature_range is not None else None,
                       tolerances=args.tolerances, base=base, age_hours=args.age_hours,
                       ageing=args.ageing)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ParameterError("--out", args.out, "is a file: give a folder", None)
    saturation_warning(base)
    where = (f"the scheduler {args.scheduler}" if args.scheduler else
             f"a LocalCluster of {args.workers or os.cpu_count() or 1} workers")
    print(f"montecarlo: {study.method}, {evaluations(study):,} evaluations of "
          f"{len(study.algorithms)} demodulator(s), {study.loop} loop, "
          f"{base.acquisition.noise.rms_v:g} Vrms noise"
          + (f", parts aged {args.age_hours:g} h" if args.age_hours else "")
          + f", on {where} (Ctrl-C stops; the same command resumes)", flush=True)
    summary = run_study(study, out, scheduler=args.scheduler, workers=args.workers)
    print(report_markdown(study, summary))
    print(f"wrote {out / 'samples.parquet'}, {out / 'summary.json'}, {out / 'report.md'} and "
          "the figures")
    return 0


def cmd_faults(args) -> int:
    """Wiring faults and DO-160 lightning: the catalogue with and without monitors."""
    from drake_lvdt.studies.faults import (DEFAULT_TIMES, format_bench, format_false_trips,
                                           format_summary, run_faults)
    from drake_lvdt.validation import (check_int_at_least, check_nonnegative, check_open_range,
                                       check_positive, check_range)

    if args.healthy_only:
        for name in ("times", "duration", "false_trip_s", "algorithm", "quick", "seeds"):
            if _given(args, name):
                raise ParameterError(_option(name), getattr(args, name), "has no effect with "
                                     "--healthy-only (the healthy runs alone: --healthy-runs, "
                                     "--healthy-s, --healthy-start, --architecture, "
                                     "--noise-vrms, --seed)", None)
    if args.quick:
        for name in ("times", "duration", "false_trip_s", "healthy_runs", "healthy_s"):
            if _given(args, name):
                raise ParameterError(_option(name), getattr(args, name), "has no effect with "
                                     "--quick (it sets the first fault time, 1 s runs, 1 s "
                                     "false-trip runs and one 1 s healthy run): give one",
                                     None)
    times = (number_list("--times", args.times, "s", "0.1003,1.2015")
             if args.times is not None else DEFAULT_TIMES)
    duration = 2.0 if args.duration is None else args.duration
    false_trip_s = 10.0 if args.false_trip_s is None else args.false_trip_s
    check_range("--duration", duration, 0.01, 3600.0, "s")
    for t in times:
        check_open_range("--times", t, 0.0, duration, "s")
    check_nonnegative("--noise-vrms", args.noise_vrms, "Vrms")
    check_range("--false-trip-s", false_trip_s, 0.0, 3600.0, "s")
    check_int_at_least("--seed", args.seed, 0)
    trip_seeds = _false_trip_seeds(args, false_trip_s)
    check_int_at_least("--jobs", args.jobs, 1)
    check_int_at_least("--healthy-runs", args.healthy_runs, 0)
    check_positive("--healthy-s", args.healthy_s, "s")
    check_int_at_least("--healthy-start", args.healthy_start, 0)
    if args.healthy_start and not args.healthy_only:
        raise ParameterError("--healthy-start", args.healthy_start,
                             "has no effect without --healthy-only")
    if args.healthy_only and not args.healthy_runs:
        raise ParameterError("--healthy-runs", args.healthy_runs,
                             "is invalid with --healthy-only: give at least one run")
    out = writable_dir("--out", args.out)
    architectures = tuple(args.architecture) if args.architecture else None
    if args.healthy_only:
        return _faults_healthy(args, out, architectures)
    if args.quick:
        times, duration = times[:1], min(duration, max(1.0, times[0] + 0.5))
        false_trip_s = min(false_trip_s, 1.0)
    print(f"fault catalogue{' (--quick)' if args.quick else ''}: times "
          f"{', '.join(f'{t:g}' for t in times)} s, {duration:g} s runs, {args.noise_vrms:g} "
          f"Vrms, {false_trip_s:g} s false-trip runs x {trip_seeds} seeds ({args.jobs} "
          "parallel jobs)")
    res = run_faults(out, jobs=args.jobs, times=times, duration_s=duration,
                     noise_vrms=args.noise_vrms, false_trip_s=false_trip_s,
                     algorithm=args.algorithm, seed=args.seed, quick=args.quick,
                     architectures=architectures, healthy=args.healthy_runs,
                     healthy_s=args.healthy_s, false_trip_seeds=trip_seeds)
    print(res["table"])
    print()
    print(format_false_trips(res["false_trips"], 1.12))
    print()
    print(format_bench(res["bench"]))
    print()
    print(format_summary(res["summary"]))
    if res["redundancy_table"]:
        print()
        print(res["redundancy_table"])
    print(f"table: {out / 'faults_table.md'}, data: {out / 'faults.json'}, figures: "
          f"{', '.join(res['figures'])} in {out / 'figures'}"
          + (f", redundant architectures: {out / 'redundancy_table.md'}"
             if res["redundancy_table"] else ""))
    s = res["summary"]
    ok = (s["excursion_ok"] and s["shorts_opens_detected_within_6ms"]
          and s["appendix_a_hardover_without_monitors"] and s["false_trip_runs_ok"]
          and s["lightning_within_ratings"])
    red = res["redundancy_summary"]
    if red is not None:
        ok = ok and red["false_isolations"] == 0 and (
            red["architectures"]["duplex"]["single_faults"] == 0
            or red["duplex_single_faults_ok"])
    return 0 if ok else 1


def _false_trip_seeds(args, false_trip_s: float) -> int:
    """``faults --seeds``: independent seeds per false-trip configuration (2 or more;
    refused without false-trip runs)."""
    from drake_lvdt.studies.faults import FALSE_TRIP_SEEDS, QUICK_FALSE_TRIP_SEEDS
    from drake_lvdt.validation import check_int_at_least

    if args.seeds is None:
        return QUICK_FALSE_TRIP_SEEDS if args.quick else FALSE_TRIP_SEEDS
    check_int_at_least("--seeds", args.seeds, 2)
    if false_trip_s == 0:
        raise ParameterError("--seeds", args.seeds, "has no effect with --false-trip-s 0 (no "
                             "false-trip runs)", None)
    return args.seeds


def _faults_healthy(args, out, architectures) -> int:
    """``faults --healthy-only``: the false-isolation campaign."""
    from drake_lvdt.studies.faults import run_faults

    names = architectures or ("duplex",)
    print(f"healthy runs: {args.healthy_runs} of {args.healthy_s:g} s per architecture "
          f"({', '.join(names)}), {args.jobs} parallel jobs")
    res = run_faults(out, jobs=args.jobs, seed=args.seed, architectures=names,
                     healthy=args.healthy_runs, healthy_s=args.healthy_s, healthy_only=True,
                     noise_vrms=args.noise_vrms, healthy_start=args.healthy_start)
    print(res["redundancy_table"])
    print(f"data: {out / 'faults.json'}, table: {out / 'redundancy_table.md'}")
    return 0 if res["redundancy_summary"]["false_isolations"] == 0 else 1


def cmd_thresholds(args) -> int:
    """The cross-channel thresholds of the redundant sensing, from the healthy spread."""
    from drake_lvdt.studies.redundancy_thresholds import (Derivation, derive, format_table,
                                                          write_table)
    from drake_lvdt.validation import check_int_at_least

    study = Derivation(samples=args.samples, seed=args.seed, noise_frames=args.noise_frames)
    check_int_at_least("--jobs", args.jobs, 1)
    out = writable_dir("--out", args.out)
    table = derive(study, jobs=args.jobs, progress=True)
    path, md = write_table(table, out)
    print(format_table(table))
    print(f"wrote {path} and {md} (the loop reads drake_lvdt/redundancy/thresholds.json)")


def cmd_fdi(args) -> int:
    """The model-based monitor's campaigns (healthy, detection) on Dask."""
    from drake_lvdt.studies.fdi import Campaign, run_campaign

    _check_dask_options(args)
    options = {"seed": args.seed, "sensor": args.sensor}
    if args.runs is not None:
        options["runs"] = args.runs
    campaign = Campaign.quick(**options) if args.quick else Campaign(**options)
    out = writable_dir("--out", args.out)
    print(f"fdi campaign into {out}: {campaign.calibration_runs} calibration, "
          f"{campaign.runs} healthy ({campaign.sensor}), {campaign.validation_runs} paired "
          f"validation runs, the failure cases at {', '.join(campaign.detection_conditions)}")
    result = run_campaign(campaign, out, scheduler=args.scheduler, workers=args.workers)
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

def _config_options(p, temperature: bool = True, condition: bool = True) -> None:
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
    if condition:
        _condition_options(p)


def _check_dask_options(args) -> None:
    """``--scheduler`` reads as an address; ``--workers`` at least 1, and only for the
    LocalCluster (an existing cluster has its own workers)."""
    from drake_lvdt.studies.dask_runner import check_scheduler
    from drake_lvdt.validation import check_int_at_least

    check_scheduler(args.scheduler)
    if args.workers is not None:
        if args.scheduler:
            raise ParameterError("--workers", args.workers, "has no effect with --scheduler: "
                                 "the existing cluster has its own workers", None)
        check_int_at_least("--workers", args.workers, 1)


def _grid_study_options(p, out: str, quick: str, grid_sets: str) -> None:
    """The options of a study over a grid about a base loop (envelope, robustness)."""
    p.add_argument("--out", default=out, help="output folder")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    p.add_argument("--quick", action="store_true", help=quick)
    p.add_argument("--config", metavar="FILE", default=None,
                   help=f"TOML configuration of the base loop ({grid_sets})")
    p.add_argument("--set", metavar="PATH=VALUE", action="append", default=None,
                   help="set a parameter of the base loop (repeatable)")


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
    p.add_argument("--channels", type=int, default=None,
                   help="redundant acquisition channels of each demodulator's run, 1 to 3 "
                        "(default: the configuration's, 1)")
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
    p.add_argument("--channels", type=int, default=None,
                   help="redundant acquisition channels on the rod, 1 (simplex) to 3, "
                        "consolidated (default: 1)")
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
                   help="write t, command, surface, rod, measured rod and servo current, and "
                        "with redundant channels each channel's rod position (.csv or .npz)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.set_defaults(func=cmd_step)

    p = sub.add_parser("reproduce", help="the dissertation's tables and figures",
                       formatter_class=HelpFormatter)
    p.add_argument("--out", default="results", help="output folder")
    p.add_argument("--only", default=None,
                   help="comma-separated table ids, e.g. 2.4,3.8,4.5 (default: all)")
    p.add_argument("--jobs", type=int, default=1, help="parallel processes")
    p.add_argument("--seeds", type=int, default=None,
                   help="chapter 4: each figure the mean over seeds 0 .. N-1 (with its spread; "
                        "default 5)")
    p.add_argument("--reading", default=None,
                   help="chapter 4: how the text is read, 'text' (closest to it) or 'model' "
                        "(this repository's earlier readings); docs/chapter4_readings.md "
                        "(default: text)")
    p.add_argument("--algorithm", action="append", choices=DEMODULATORS.names(), default=None,
                   help="chapter 4: the demodulators of the tables (repeatable; default all)")
    p.set_defaults(func=cmd_reproduce)

    p = sub.add_parser("bench", help="wall seconds per simulated second, as ratios to Drake's "
                                     "floor measured in the same run",
                       formatter_class=HelpFormatter)
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--repeats", type=int, default=5,
                   help="median of this many, an integer >= 3")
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
    p.add_argument("--amplitude", type=float, default=None,
                   help="validation sine amplitude [deg], (0, 5] (halved above 10 Hz; "
                        "default 0.5)")
    p.add_argument("--rod-damping", type=float, default=None,
                   help="override the actuator's viscous rod damping [lbf s/in] (model: 1)")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    p.add_argument("--no-validation", action="store_true",
                   help="linear analysis only (no hybrid simulations)")
    _config_options(p)
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser("envelope", help="margins over flight condition, trim, sensor and "
                       "controller; hybrid checks at the corners", formatter_class=HelpFormatter)
    _grid_study_options(p, "results/envelope",
                        "ground and sizing, trims 0 and 30 deg, two sensors, one sine",
                        "the grid sets condition, controller, sensor and command")
    p.add_argument("--seeds", type=int, default=None,
                   help="independent noise seeds per hybrid run through the acquisition chain "
                        "(at least 2; default 8, 2 with --quick), spawned from "
                        "simulation.seed")
    p.set_defaults(func=cmd_envelope)

    p = sub.add_parser("robustness", help="worst-case margins over flight condition x trim "
                       "x sensor x uncertainty set per controller; hybrid loop at the worst "
                       "points; dynamic stiffness", formatter_class=HelpFormatter)
    _grid_study_options(p, "results/robustness",
                        "ground and sizing, trims 0 and 33.2 deg, two sensors, three "
                        "controllers, a short search, one hybrid point each",
                        "the study sets condition, controller, sensor, command and the set's "
                        "parameters")
    p.add_argument("--uncertainty", metavar="FILE", default=None,
                   help="uncertainty set (CSV; default drake_lvdt/studies/uncertainty.csv)")
    p.add_argument("--controllers", metavar="NAMES", default=None,
                   help="comma-separated controllers to study (default: the study's "
                        "list, or the quick grid's with --quick)")
    p.set_defaults(func=cmd_robustness)

    p = sub.add_parser("readings", help="chapter 4 under each reading of the text "
                       "(sensitivity table) and the detectors' open-loop bias",
                       formatter_class=HelpFormatter)
    p.add_argument("--out", default="results/readings", help="output folder")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    p.add_argument("--seeds", type=int, default=8, help="seeds 0 .. N-1 per figure (>= 2)")
    p.add_argument("--frames", type=int, default=50, help="open-loop frames per point")
    p.add_argument("--only", default=None, help="comma-separated tables (default: 4.5 to "
                   "4.11)")
    _config_options(p)
    p.set_defaults(func=cmd_readings)

    p = sub.add_parser("identify", help="chapter 4's open choices identified from its own "
                       "tables: open-loop proxies, then closed loop", formatter_class=HelpFormatter)
    p.add_argument("--out", default="results/identify", help="output folder")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    p.add_argument("--seeds", type=int, default=None,
                   help="closed-loop seeds 0 .. N-1 per entry (default: 5; --quick: 1)")
    p.add_argument("--quick", action="store_true",
                   help="smoke run: 4-frame proxies, one chain refined, one candidate, one seed")
    p.set_defaults(func=cmd_identify)

    p = sub.add_parser("real-lvdt", help="a real LVDT's model card against its datasheet's "
                       "figures, and every demodulator on it", formatter_class=HelpFormatter)
    p.add_argument("--out", default="results/real_lvdt", help="output folder")
    p.add_argument("--card", default=None, metavar="FILE",
                   help="model card (TOML; default drake_lvdt/sensor/cards/schaevitz_e100.toml)")
    p.set_defaults(func=cmd_real_lvdt)

    p = sub.add_parser("post-filter", help="the post-demodulation filter: delay, margins and "
                       "residual noise per filter and cutoff", formatter_class=HelpFormatter)
    p.add_argument("--out", default="results/post_filter", help="output folder")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    p.add_argument("--seeds", type=int, default=8,
                   help="independent hybrid runs per filter (>= 2)")
    _config_options(p)
    p.set_defaults(func=cmd_post_filter)

    p = sub.add_parser("demod-study", help="every demodulator in open loop through the real "
                       "chain: bias, linearity, noise beside the Cramer-Rao bound, dynamics, "
                       "sensitivities, cost", formatter_class=HelpFormatter)
    p.add_argument("--out", default="results/demod_study", help="output folder")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    p.add_argument("--quick", action="store_true", help="5 positions, 3 noise levels, 10 and 70 Hz")
    p.add_argument("--seeds", type=int, default=8,
                   help="independent seeds per noise level (>= 2)")
    _config_options(p, condition=False)
    p.set_defaults(func=cmd_demod_study)

    p = sub.add_parser("montecarlo", help="tolerance and temperature stack-up: Monte Carlo, "
                       "RSS or worst case, on Dask", formatter_class=HelpFormatter)
    p.add_argument("--samples", type=int, default=None,
                   help=f"Monte Carlo samples, 1 to {MAX_SAMPLES:,} (--method mc only; "
                        "default 100)")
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
    p.add_argument("--noise-vrms", type=float, default=None,
                   help="noise of the chain [Vrms] (default: 0.238, Tables 4.10-4.11's second "
                        "level, unless --config or --set gives it)")
    p.add_argument("--age-hours", type=float, default=0.0, metavar="H",
                   help="end of life: the parts aged H operating hours (0: new parts)")
    p.add_argument("--ageing", default=None, metavar="FILE",
                   help="ageing table (CSV; default drake_lvdt/tolerance/ageing.csv; needs "
                        "--age-hours)")
    _config_options(p, temperature=False)
    p.set_defaults(func=cmd_montecarlo)

    p = sub.add_parser("faults", help="wiring faults and DO-160 lightning, with and without "
                                      "monitors", formatter_class=HelpFormatter)
    p.add_argument("--out", default="results/faults", help="output folder")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    p.add_argument("--times", default=None,
                   help="comma-separated fault times [s] (default 0.1003,0.3507,1.2015)")
    p.add_argument("--duration", type=float, default=None,
                   help="simulated seconds per run, after the last fault time (default 2)")
    p.add_argument("--noise-vrms", type=float, default=0.12,
                   help="series noise in the catalogue runs [Vrms]")
    p.add_argument("--false-trip-s", type=float, default=None,
                   help="simulated seconds of each 1.12 Vrms false-trip run (0: skip; "
                        "default 10)")
    p.add_argument("--algorithm", choices=DEMODULATORS.names(),
                   default="oversampling_averaging", help="demodulator of the catalogue")
    p.add_argument("--seed", type=int, default=0, help="seed of every random stream")
    p.add_argument("--seeds", type=int, default=None,
                   help="independent seeds per false-trip configuration, spawned from --seed "
                        "(at least 2; default 8, 2 with --quick)")
    p.add_argument("--quick", action="store_true",
                   help="smoke run: the first fault time, 1 s runs, two waveforms, 1 s "
                        "false-trip runs over 2 seeds, the duplex with one 1 s healthy run")
    p.add_argument("--architecture", action="append", default=None,
                   choices=("simplex", "duplex", "duplex_dissimilar", "duplex_arbiter",
                            "triplex"),
                   help="redundant architecture of the catalogue (repeatable; default all; "
                        "with --quick or --healthy-only: duplex)")
    p.add_argument("--healthy-runs", type=int, default=4,
                   help="healthy runs per redundant architecture (installations, "
                        "temperatures, noise up to 0.238 Vrms, flight conditions, commands)")
    p.add_argument("--healthy-s", type=float, default=10.0,
                   help="simulated seconds of each healthy run")
    p.add_argument("--healthy-only", action="store_true",
                   help="the healthy runs alone: the false-isolation campaign")
    p.add_argument("--healthy-start", type=int, default=0,
                   help="with --healthy-only: the index of the first healthy run (a campaign "
                        "in parts: each run is defined by --seed and its index)")
    p.set_defaults(func=cmd_faults)

    p = sub.add_parser("thresholds", help="cross-channel thresholds of the redundant sensing "
                       "from the healthy spread (tolerances, noise, rate)",
                       formatter_class=HelpFormatter)
    p.add_argument("--out", default="results/thresholds",
                   help="output folder (drake_lvdt/redundancy: the table the loop reads)")
    p.add_argument("--samples", type=int, default=200, help="tolerance pairs per filter")
    p.add_argument("--noise-frames", type=int, default=200,
                   help="frames per position and noise level")
    p.add_argument("--seed", type=int, default=0, help="seed of the tolerance draws")
    p.add_argument("--jobs", type=int, default=2, help="parallel processes")
    p.set_defaults(func=cmd_thresholds)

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
    parser.commands = dict(sub.choices)        # for join_dashed_values
    return parser


def join_dashed_values(parser, argv: list[str]) -> list[str]:
    """``--opt VALUE`` as ``--opt=VALUE`` where VALUE starts with '-' but is no option of the
    command (``--temperature-range -55,125``, ``--times -1``): argparse would read it as an
    unknown option."""
    commands = getattr(parser, "commands", {})
    if not argv or argv[0] not in commands:
        return argv
    actions = commands[argv[0]]._option_string_actions
    takes_value = {opt for opt, a in actions.items() if a.nargs is None}
    out, i = [argv[0]], 1
    while i < len(argv):
        token = argv[i]
        if (token in takes_value and i + 1 < len(argv) and argv[i + 1].startswith("-")
                and argv[i + 1] not in actions):
            out.append(f"{token}={argv[i + 1]}")
            i += 2
        else:
            out.append(token)
            i += 1
    return out


def _stop_on_sigterm(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def main(argv=None) -> int:
    """Run a command: exit 0 (done), 2 (a bad input, refused before any work, one line),
    130 (interrupted: Ctrl-C, SIGTERM or a lost scheduler; one line says what is kept)."""
    parser = build_parser()
    argv = join_dashed_values(parser, sys.argv[1:] if argv is None else list(argv))
    args = parser.parse_args(argv)
    args.explicit = explicit_options(parser, argv)
    from drake_lvdt.validation import Interrupted

    previous = signal.getsignal(signal.SIGTERM)
    on_main = threading.current_thread() is threading.main_thread()
    if on_main:
        signal.signal(signal.SIGTERM, _stop_on_sigterm)
    try:
        return args.func(args)
    except ParameterError as err:  # say which, exit before simulating
        print(f"error: {err}", file=sys.stderr)
        return 2
    except Interrupted as err:
        print(err, file=sys.stderr)
        return 130
    except KeyboardInterrupt as err:
        how = "SIGTERM" if str(err).startswith("signal") else "Ctrl-C"
        print(f"interrupted ({how}) before {args.subcommand} finished: it writes its results "
              "at its end, so none were written; run the same command again", file=sys.stderr)
        return 130
    finally:
        if on_main:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
