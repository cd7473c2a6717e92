"""``drake-lvdt envelope``: the loop's linear margins over the flight envelope, and the hybrid
simulation at its corners.

Grid. Every flight condition of ``actuator.aero.CONDITIONS`` (ground to sizing, in order of
dynamic pressure), trims -30, -15, 0, 15, 30 deg, the ideal sensor and the acquisition chain
with each demodulator's small-signal model (``analysis.sampled_data.SensorModel``), every
controller of ``CONTROLLERS``: the sampled-data loop (``build_sampled_loop``) broken at the
plant input, and its metrics (``loop_metrics``). The requirement is the flight-control
practice of MIL-F-9490D / SAE AS94900: 6 dB of gain margin and 45 deg of phase margin.

Corners. The hybrid Drake loop (``loop.simulate``) at the ground and sizing conditions, with
the ideal sensor and the acquisition chain (Oversampling/Averaging): a 0.5 deg step about
trims -30, 0 and +30 deg (towards the centre; overshoot, settling, peak to peak over the last
0.5 s, and the linear model's step beside it) and sines at three frequencies at 0 deg (gain
and phase beside the linear closed loop). Where the linear loop is unstable, the step's tail
shows what the nonlinear loop does instead (a limit cycle's amplitude and frequency, or
Coulomb friction holding the rod). The 30 deg step at the sizing condition is run too.

Seeds. A run through the acquisition chain draws noise (the ADCs' internal noise, and the
series noise if the base loop sets one), so each of its figures is the mean over ``seeds``
independent noise realisations with its 95 % Student t interval (``numerics.sampling``), and
whether it settled is a count with its Clopper-Pearson interval. Run g's seed j comes from
``SeedSequence(simulation.seed, spawn_key=(SEED_STREAM, g, j))`` (``runner.spawn_seed_sets``):
every condition, controller, command and seed has its own. A run with the ideal sensor draws
nothing and is run once.

Outputs in ``--out``: ``envelope.json`` (``{"rows": [...]}``, one row per grid point with
the keys of ``ROW_KEYS``), ``envelope_hybrid.json`` (one row per hybrid run: each figure the mean over the seeds,
``<figure>_ci95`` its interval, ``seeds`` their number, ``seed_values`` and ``per_seed``),
``envelope.md``, heat maps of the gain
and phase margins, step traces (CSV) and their figure, and the dynamic stiffness |H / theta|
from DC to 100 Hz per controller and condition (``analysis.stiffness``: 0 deg, ideal sensor;
``envelope_stiffness.json``, ``envelope_stiffness.png``, a table in ``envelope.md``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from drake_lvdt.actuator.aero import CONDITIONS, condition_named
from drake_lvdt.analysis import stiffness
from drake_lvdt.analysis.linearize import linearize_actuator
from drake_lvdt.analysis.sampled_data import (SensorModel, acquisition_sensor,
                                              build_sampled_loop, frequency_grid, loop_metrics)
from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import update
from drake_lvdt.control import CONTROLLERS
from drake_lvdt.control.command import SineCommand, StepCommand, TrimStepCommand
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.metrics import step_metrics, tail_peak_to_peak
from drake_lvdt.numerics.sampling import mean_interval, proportion_interval
from drake_lvdt.runner import run_all, spawn_seed_sets
from drake_lvdt.studies.hybrid_frequency_response import fit_sine, run_length_s
from drake_lvdt.studies.options import (add_grid_study_options, base_config, finish_config,
                                        refuse_grid_paths, writable_dir)
from drake_lvdt.studies.study import Study
from drake_lvdt.validation import check_int_at_least

#: The keys of each row of ``envelope.json``.
ROW_KEYS = ("condition", "dynamic_pressure_pa", "trim_deg", "sensor", "controller",
            "gain_margin_db", "phase_margin_deg", "disk_margin", "crossover_hz", "bandwidth_hz",
            "sensitivity_peak_db", "stable")
TRIMS_DEG = (-30.0, -15.0, 0.0, 15.0, 30.0)
CORNER_CONDITIONS = ("ground", "sizing")
CORNER_TRIMS_DEG = (-30.0, 0.0, 30.0)
CORNER_SENSORS = ("ideal", "acquisition:oversampling_averaging")
SINE_FREQUENCIES_HZ = (0.5, 2.0, 5.0)
SMALL_STEP_DEG = 0.5
TAIL_S = 0.5                        # the residual oscillation is measured over this
SEEDS = 8                           # noise realisations per noisy hybrid run
QUICK_SEEDS = 2
SEED_STREAM = 0                     # the hybrid runs' spawn keys (module docstring)
#: The figures of a hybrid run that noise moves, by kind of run.
STEP_FIGURES = ("settling_time_s", "overshoot_pct", "final_error_pct", "tail_peak_to_peak_deg",
                "tail_frequency_hz")
SINE_FIGURES = ("gain_db", "phase_deg", "residual_rms_deg")


@dataclass(frozen=True)
class EnvelopeGrid:
    """What ``run_envelope`` covers (``quick``: a corner subset for tests)."""

    conditions: tuple = tuple(CONDITIONS)
    trims_deg: tuple = TRIMS_DEG
    sensors: tuple = ("ideal",) + tuple(f"acquisition:{d}" for d in DEMODULATORS.names())
    controllers: tuple = CONTROLLERS.names()
    corner_conditions: tuple = CORNER_CONDITIONS
    corner_trims_deg: tuple = CORNER_TRIMS_DEG
    corner_sensors: tuple = CORNER_SENSORS
    sine_frequencies_hz: tuple = SINE_FREQUENCIES_HZ
    seeds: int = SEEDS

    @classmethod
    def quick(cls, seeds: int = QUICK_SEEDS) -> "EnvelopeGrid":
        return cls(conditions=("ground", "sizing"), trims_deg=(0.0, 30.0),
                   sensors=("ideal", "acquisition:oversampling_averaging"),
                   controllers=("pid", "pid_tuned", "pid_notch", "pid_dpf"),
                   corner_trims_deg=(0.0,), sine_frequencies_hz=(2.0,), seeds=seeds)

    def __post_init__(self):
        check_int_at_least("seeds", self.seeds, 2)
        for c in self.conditions + self.corner_conditions:
            condition_named(c)
        for c in self.controllers:
            CONTROLLERS[c]
        for s in self.sensors + self.corner_sensors:
            _split_sensor(s)


def _split_sensor(name: str):
    kind, _, demod = name.partition(":")
    SensorModel(kind, demodulator=DEMODULATORS.default(demod) if demod else None)
    return kind, demod or None


def sensor_model(name: str, base: LoopConfig) -> SensorModel:
    """The small-signal model of sensor ``name`` (``ideal`` or ``acquisition:<demodulator>``)
    with the window, carrier and latency of the base configuration's acquisition chain."""
    kind, demod = _split_sensor(name)
    if kind == "ideal":
        return SensorModel("ideal")
    return acquisition_sensor(base.resolved("acquisition"), demod)


def _with_condition(base: LoopConfig, condition: str) -> LoopConfig:
    return replace(base, actuator=replace(base.actuator, condition=CONDITIONS[condition]))


def _finite(v):
    return None if v is None or not math.isfinite(v) else float(v)


# --- the linear grid ----------------------------------------------------------------------------

def linear_point(item) -> list[dict]:
    """Rows of one (condition, trim): the plant linearised once, every sensor and controller."""
    base, grid, condition, trim = item
    cfg = _with_condition(base, condition)
    plant = linearize_actuator(cfg.actuator, trim)
    freqs = frequency_grid(cfg.control_period_s, points=3000)
    rows = []
    for controller in grid.controllers:
        params = CONTROLLERS.default(controller)
        for sensor in grid.sensors:
            m = loop_metrics(build_sampled_loop(plant, params, sensor_model(sensor, base)), freqs)
            rows.append({
                "condition": condition, "dynamic_pressure_pa": cfg.actuator.condition.q_pa,
                "trim_deg": trim, "sensor": sensor, "controller": controller,
                "gain_margin_db": _finite(m["gain_margin_db"]),
                "phase_margin_deg": _finite(m["phase_margin_deg"]),
                "disk_margin": _finite(m["disk_margin"]),
                "crossover_hz": _finite(m["crossover_hz"]),
                "bandwidth_hz": _finite(m["bandwidth_hz"]),
                "sensitivity_peak_db": _finite(m["sensitivity_peak_db"]),
                "stable": bool(m["closed_loop_stable"])})
    return rows


def linear_grid(base: LoopConfig, grid: EnvelopeGrid, jobs: int = 1, progress: bool = True):
    items = [(base, grid, c, t) for c in grid.conditions for t in grid.trims_deg]
    return [r for rows in run_all(linear_point, items, jobs, progress, desc="linear grid")
            for r in rows]


# --- the hybrid corners -------------------------------------------------------------------------

def _with_controller(cfg: LoopConfig, controller: str) -> LoopConfig:
    """``cfg`` with the controller, and the continuous first stage if its current changes
    between samples."""
    if CONTROLLERS[controller].held_output:
        return update(cfg, {"controller": controller})
    return update(cfg, {"first_stage": "continuous", "controller": controller})


def _sensor_config(base: LoopConfig, sensor: str) -> LoopConfig:
    kind, demod = _split_sensor(sensor)
    if kind == "ideal":
        return replace(base, acquisition=None)
    return update(base, {"acquisition.demod": demod})


def corner_configs(base: LoopConfig, grid: EnvelopeGrid) -> list[tuple[dict, LoopConfig]]:
    """(label, configuration) of every hybrid run."""
    runs = []
    for condition in grid.corner_conditions:
        for sensor in grid.corner_sensors:
            for controller in grid.controllers:
                cfg = _with_controller(_sensor_config(_with_condition(base, condition),
                                                      sensor), controller)
                for trim in grid.corner_trims_deg:
                    if trim == 0.0:
                        cmd, duration = StepCommand(SMALL_STEP_DEG, 0.2), 2.0
                    else:
                        cmd = TrimStepCommand(-math.copysign(SMALL_STEP_DEG, trim), 0.2, trim, 1.3)
                        duration = 3.0
                    runs.append(({"kind": "step", "condition": condition, "sensor": sensor,
                                  "controller": controller, "trim_deg": trim,
                                  "amplitude_deg": cmd.amplitude_deg},
                                 _with(cfg, cmd, duration)))
                for f in grid.sine_frequencies_hz:
                    duration, _ = run_length_s(f)
                    runs.append(({"kind": "sine", "condition": condition, "sensor": sensor,
                                  "controller": controller, "trim_deg": 0.0, "freq_hz": f,
                                  "amplitude_deg": SMALL_STEP_DEG},
                                 _with(cfg, SineCommand(SMALL_STEP_DEG, 0.0, f), duration)))
                if condition == "sizing":
                    runs.append(({"kind": "step", "condition": condition, "sensor": sensor,
                                  "controller": controller, "trim_deg": 0.0,
                                  "amplitude_deg": 30.0},
                                 _with(cfg, StepCommand(30.0, 0.202), 2.0)))
    return runs


def _with(cfg: LoopConfig, command, duration_s: float) -> LoopConfig:
    return replace(cfg, command=command, simulation=replace(cfg.simulation,
                                                            duration_s=duration_s,
                                                            log_period_s=1e-3))


def draws_noise(cfg: LoopConfig) -> bool:
    """Whether a run of ``cfg`` draws random numbers (series noise or the ADCs' internal
    noise): only then do its figures need several seeds."""
    acq = cfg.acquisition
    return acq is not None and (acq.noise.rms_v > 0.0
                                or any(a.internal_noise_lsb_rms > 0.0 for a in acq.adc))


def seeded_runs(runs: list, seed: int, seeds: int) -> tuple[list, list]:
    """(items, groups): every run of ``runs`` ((label, configuration), ``corner_configs``)
    once per seed of its own (``seeds`` of them if it draws noise, else one, its
    configuration's), and for each run the indices of its items."""
    sets = spawn_seed_sets(seed, SEED_STREAM, len(runs), seeds)
    items, groups = [], []
    for (label, cfg), run_seeds in zip(runs, sets):
        start = len(items)
        for s in (run_seeds if draws_noise(cfg) else [cfg.simulation.seed]):
            items.append((label, replace(cfg, simulation=replace(cfg.simulation, seed=s))))
        groups.append(range(start, len(items)))
    return items, groups


def over_seeds(results: list[dict], seed_values: list[int]) -> dict:
    """One hybrid run's row from its seeds' results: each figure the mean over the seeds
    where it is defined, ``<figure>_ci95`` its t interval (None from one seed), ``settled``
    whether every seed settled with the count and its Clopper-Pearson interval (None from one
    seed), the first seed's traces."""
    first = results[0]
    figures = STEP_FIGURES if first["kind"] == "step" else SINE_FIGURES
    out = {k: v for k, v in first.items() if k not in figures}
    out["wall_s"] = sum(r["wall_s"] for r in results)
    out["seeds"], out["seed_values"] = len(results), list(seed_values)
    out["per_seed"] = {k: [r[k] for r in results] for k in figures}
    for key in figures:
        values = [r[key] for r in results if r[key] is not None]
        m = mean_interval(values) if values else {"mean": None, "ci": None}
        out[key], out[f"{key}_ci95"] = m["mean"], m["ci"]
    if first["kind"] == "step":
        count = sum(bool(r["settled"]) for r in results)
        out["per_seed"]["settled"] = [bool(r["settled"]) for r in results]
        out["settled"], out["settled_seeds"] = count == len(results), count
        out["settled_ci95"] = (proportion_interval(count, len(results))["ci"]
                               if len(results) > 1 else None)
    return out


def hybrid_run(item) -> dict:
    """One hybrid run and what it shows; the traces for the step runs."""
    from drake_lvdt.loop import simulate

    label, cfg = item
    r = simulate(cfg)
    out = dict(label, wall_s=r.wall_s)
    if label["kind"] == "step":
        m = r.step_metrics()
        out.update(settled=m.settled, settling_time_s=m.settling_time_s,
                   overshoot_pct=m.overshoot_pct, final_error_pct=m.final_error_pct,
                   tail_peak_to_peak_deg=tail_peak_to_peak(r.t, r.surface_deg, TAIL_S),
                   tail_frequency_hz=_dominant_frequency(r.t, r.surface_deg, TAIL_S))
        out["traces"] = {"t_s": r.t.tolist(), "surface_deg": r.surface_deg.tolist(),
                         "command_deg": r.command_deg.tolist(),
                         "servo_current_ma": r.servo_current_ma.tolist()}
    else:
        period = cfg.control_period_s
        f = label["freq_hz"]
        _, periods = run_length_s(f)
        at_pid = np.abs(r.t - np.round(r.t / period) * period) < 1e-9
        sel = at_pid & (r.t >= cfg.simulation.duration_s - periods / f - 1e-9)
        phasor, resid = fit_sine(r.t[sel], r.surface_deg[sel], f)
        g = phasor / label["amplitude_deg"]
        out.update(gain_db=float(20 * math.log10(abs(g))),
                   phase_deg=float(math.degrees(math.atan2(g.imag, g.real))),
                   residual_rms_deg=float(np.sqrt(np.mean(resid ** 2))))
    return out


def _dominant_frequency(t, y, window_s: float) -> float | None:
    """The strongest frequency of y's last ``window_s`` (its mean removed), None if it moves
    less than 1e-3 deg."""
    sel = t >= t[-1] - window_s
    y = y[sel] - np.mean(y[sel])
    if np.ptp(y) < 1e-3:             # below a thousandth of a degree: no oscillation to name
        return None
    spectrum = np.abs(np.fft.rfft(y * np.hanning(y.size)))
    freqs = np.fft.rfftfreq(y.size, t[1] - t[0])
    return float(freqs[1 + np.argmax(spectrum[1:])])


def linear_predictions(base: LoopConfig, runs: list[dict]) -> None:
    """The linear model's prediction beside each hybrid run (in place): closed-loop gain and
    phase for sines, overshoot and settling of the linear step for steps."""
    cache = {}
    for run in runs:
        key = (run["condition"], run["trim_deg"], run["sensor"], run["controller"])
        if key not in cache:
            cfg = _with_condition(base, run["condition"])
            plant = linearize_actuator(cfg.actuator, run["trim_deg"])
            cache[key] = build_sampled_loop(plant, CONTROLLERS.default(run["controller"]),
                                            sensor_model(run["sensor"], base))
        loop = cache[key]
        run["linear_stable"] = loop.is_stable()
        if run["kind"] == "sine":
            t = loop.T([run["freq_hz"]])[0]
            run["linear_gain_db"] = float(20 * math.log10(abs(t)))
            run["linear_phase_deg"] = float(math.degrees(np.angle(t)))
        elif abs(run["amplitude_deg"]) < 5.0:
            run["linear_overshoot_pct"] = run["linear_settling_time_s"] = None
            if run["linear_stable"]:
                m = step_metrics(*loop.step_response(run["amplitude_deg"], 1000),
                                 run["amplitude_deg"], 0.0)          # 2 s at 2 ms
                run["linear_overshoot_pct"] = m.overshoot_pct
                run["linear_settling_time_s"] = m.settling_time_s


# --- the whole study ----------------------------------------------------------------------------

def run_envelope(out: Path, base: LoopConfig | None = None, grid: EnvelopeGrid = EnvelopeGrid(),
                 jobs: int = 1, progress: bool = True) -> dict:
    """The linear grid, the hybrid corners, and the files (module docstring)."""
    from drake_lvdt.studies import envelope_report

    base = LoopConfig() if base is None else base
    out = Path(out)
    rows = linear_grid(base, grid, jobs, progress)
    (out / "envelope.json").write_text(json.dumps({"rows": rows}, indent=1) + "\n")
    items, groups = seeded_runs(corner_configs(base, grid), base.simulation.seed, grid.seeds)
    results = run_all(hybrid_run, items, jobs, progress, desc="hybrid corners",
                      cost=lambda item: item[1].simulation.duration_s
                      * (1.0 if item[1].acquisition is None else 6.0))
    runs = [over_seeds([results[i] for i in g], [items[i][1].simulation.seed for i in g])
            for g in groups]
    linear_predictions(base, runs)
    envelope_report.write_traces(out / "traces", runs)
    (out / "envelope_hybrid.json").write_text(json.dumps(
        {"runs": [{k: v for k, v in r.items() if k != "traces"} for r in runs]}, indent=1) + "\n")
    figures = envelope_report.figures(out, rows, runs, grid, TAIL_S)
    curves = stiffness.curves(base.actuator, grid.controllers, grid.conditions)
    (out / "envelope_stiffness.json").write_text(json.dumps(
        {"curves": curves, "ratios": stiffness.ratios(curves)}, indent=1) + "\n")
    figures.append(str(stiffness.figure(curves, out / "envelope_stiffness.png")))
    md = envelope_report.markdown(rows, runs, grid, TAIL_S) + "\n" + stiffness.markdown(
        curves, "Dynamic stiffness, 0 deg, ideal sensor") + "\nFigure: envelope_stiffness.png.\n"
    (out / "envelope.md").write_text(md)
    return {"rows": rows, "runs": runs, "figures": figures, "markdown": md,
            "stiffness": curves}


# --- the command --------------------------------------------------------------------------

#: What the envelope's grid sets at each of its points (a ``--set`` there has no effect).
ENVELOPE_GRID_PATHS = ("actuator.condition", "controller", "command", "acquisition.demod",
                       "simulation.duration_s", "simulation.log_period_s")


def _envelope_seeds(args) -> int:
    """``envelope --seeds``: the noise realisations per noisy hybrid run (2 or more)."""
    from drake_lvdt.validation import check_int_at_least

    if args.seeds is None:
        return QUICK_SEEDS if args.quick else SEEDS
    return check_int_at_least("--seeds", args.seeds, 2)


class Envelope(Study, name="envelope",
               help="margins over flight condition, trim, sensor and controller; hybrid checks "
                    "at the corners"):
    """Margins over the flight envelope and the hybrid corners."""

    def add_arguments(self, p) -> None:
        add_grid_study_options(p, "results/envelope",
                               "ground and sizing, trims 0 and 30 deg, two sensors, one sine",
                               "the grid sets condition, controller, sensor and command")
        p.add_argument("--seeds", type=int, default=None,
                       help="independent noise seeds per hybrid run through the acquisition chain "
                            "(at least 2; default 8, 2 with --quick), spawned from "
                            "simulation.seed")

    def run(self, args) -> int:
        from drake_lvdt.studies.envelope_report import summary
        from drake_lvdt.validation import check_int_at_least

        refuse_grid_paths(args, "envelope", ENVELOPE_GRID_PATHS)
        base = finish_config(base_config(args), args, [])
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
