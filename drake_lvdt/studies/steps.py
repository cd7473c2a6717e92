"""``drake-lvdt run`` and ``drake-lvdt step``: the closed loop's step responses.

``run`` compares the dissertation's 30 deg step with the ideal sensor and through each
registered demodulator; ``step`` runs one closed loop (any command profile, sensor,
controller or formulation) and prints its metrics, with a figure and the traces on request.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from drake_lvdt.actuator.first_stage import FIRST_STAGES
from drake_lvdt.control import COMMANDS, CONTROLLERS
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.frontends import FRONT_ENDS
from drake_lvdt.open_loop import saturation_warning
from drake_lvdt.studies.options import (add_config_options, base_config, finish_config, given,
                                        option_flag, refuse_with_dump_config, writable_dir,
                                        writable_file)
from drake_lvdt.studies.study import Study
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
#: ``step``'s options that set one path of the tree.
STEP_PATHS = (("algorithm", "acquisition.demod"), ("front_end", "acquisition.front_end"),
              ("decimation", "acquisition.demod.decimation"),
              ("noise_vrms", "acquisition.noise.rms_v"), ("channels", "redundancy.channels"),
              ("first_stage", "first_stage"),
              ("controller", "controller"), ("duration", "simulation.duration_s"),
              ("seed", "simulation.seed"))


def step_config(args):
    """The LoopConfig of ``step`` (refusing options the configuration would ignore: an
    acquisition option with the ideal sensor, a profile's option with another profile, an
    option a ``--set`` replaces)."""
    cfg = base_config(args)
    selection = []
    if args.sensor == "ideal":
        selection.append(("acquisition", "none", "--sensor"))
    elif args.sensor == "acquisition" and cfg.acquisition is None:
        selection.append(("acquisition", _default_acquisition(), "--sensor"))
    if args.command is not None:
        selection.append(("command", args.command, "--command"))
    # what the run will be (its sensor and command profile), before the options that
    # belong to one of them are applied
    shape = finish_config(cfg, argparse.Namespace(set=args.set), selection)
    if shape.acquisition is None:
        for name in ACQUISITION_OPTIONS:
            if given(args, name):
                raise ParameterError(option_flag(name), getattr(args, name), "has no effect with "
                                     "the ideal sensor (--sensor ideal or acquisition=none: no "
                                     "acquisition chain): drop it or use --sensor acquisition",
                                     None)
    current = COMMANDS.name_of(shape.command)
    paths = list(selection)
    for option, path in STEP_PATHS:
        if given(args, option):
            paths.append((path, getattr(args, option), option_flag(option)))
    for option, users in COMMAND_OPTIONS.items():
        if given(args, option):
            if current not in users:
                raise ParameterError(option_flag(option), getattr(args, option),
                                     f"has no effect with --command {current}: it belongs to "
                                     f"{', '.join(users)}", None)
            paths.append((f"command.{COMMAND_FIELDS[option]}", getattr(args, option),
                          option_flag(option)))
    return finish_config(cfg, args, paths)


def _default_acquisition():
    from drake_lvdt.config import AcquisitionConfig
    return AcquisitionConfig()


def _step_time(command) -> float:
    """When the step of a step-like profile happens [s]."""
    return getattr(command, "step_time_s", getattr(command, "start_s", 0.0))


def _redundancy_outcome(state) -> dict:
    """The redundant sensing's final state: mode, channels in use, isolations."""
    from drake_lvdt.redundancy.cross_channel_monitor import (CAUSE_NAMES, MODE_NAMES,
                                                             channel_field, field)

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


def _run_demodulators(base, acq) -> tuple:
    """(the demodulators ``run`` compares, those left out): with redundant channels, those
    whose pair has a derived threshold (unless ``redundancy.monitor.threshold_in`` is
    given)."""
    from dataclasses import replace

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


class Run(Study, name="run",
          help="the 30 deg step: ideal sensor and each demodulator"):
    """The main job: the 30 deg step with the ideal sensor and each demodulator."""

    def add_arguments(self, p) -> None:
        p.add_argument("--out", default="results", help="output folder")
        p.add_argument("--jobs", type=int, default=2, help="parallel processes")
        p.add_argument("--channels", type=int, default=None,
                       help="redundant acquisition channels of each demodulator's run, 1 to 3 "
                            "(default: the configuration's, 1)")
        add_config_options(p)

    def run(self, args) -> int:
        from drake_lvdt.config import changed_fields
        from drake_lvdt.config_io import dump_toml
        from drake_lvdt.loop import simulate
        from drake_lvdt.plots import plot_steps, run_parts
        from drake_lvdt.runner import run_all
        from drake_lvdt.validation import check_int_at_least

        refuse_with_dump_config(args, ("out", "jobs"))
        check_int_at_least("--jobs", args.jobs, 1)
        channels = [("redundancy.channels", args.channels)] if given(args, "channels") else []
        base = finish_config(base_config(args), args, channels)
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


class Step(Study, name="step",
           help="one closed-loop run (a step by default)",
           description="One closed-loop run. Options left out keep the configuration's values "
                       "(defaults: the dissertation's 30 deg step at 0.202 s, 2 s, through the "
                       "acquisition chain with Oversampling/Averaging, no injected noise)."):
    """One closed-loop run: the configuration with the options given, its metrics printed."""

    def add_arguments(self, p) -> None:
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
        add_config_options(p)
        p.add_argument("--plot", default=None, metavar="FILE",
                       help="write a figure of the response (.png, .svg or .pdf)")
        p.add_argument("--traces", default=None, metavar="FILE",
                       help="write t, command, surface, rod, measured rod and servo current, and "
                            "with redundant channels each channel's rod position (.csv or .npz)")
        p.add_argument("--json", action="store_true", help="print the metrics as JSON")

    def run(self, args) -> int:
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
