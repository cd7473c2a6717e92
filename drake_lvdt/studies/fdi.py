"""``drake-lvdt fdi``: the model-based monitor's campaigns, healthy and faulty, on Dask.

Every run is the closed loop of ``loop.build_loop`` with the splice of ``monitoring.splice``
(the servo driver, the monitor, a failure case), simulated by Drake's ``Simulator``, on the
runner of ``dask_runner`` (a LocalCluster or ``--scheduler``; resumable, one Parquet table
per phase). The loop is the one that holds over the whole envelope: the dynamic-pressure-
feedback controller ``pid_dpf`` (the dissertation's PID limit-cycles without airflow,
``docs/controllers.md``) with the synchronous demodulator (the chain's lowest-noise
estimator, near the Cramer-Rao bound, ``docs/demodulators.md``). Phases, each into its own
folder of ``--out``:

Phases, in this order (each resumable):

1. ``calibration``: healthy runs (their own seeds, the noise at 0.238 Vrms, the range's
   worst) with the monitor observing (no passivation); per run the critical value of each test (``decision``: the largest threshold
   that would have fired). ``derive_thresholds`` fits an exponential tail to the upper half of
   each flight condition's critical values (``tail_quantile``) and sets each threshold where
   a run exceeds it with probability ``budget / 3 x run hours`` (``BUDGET_PER_FH`` shared by
   the three threshold families), written to ``thresholds.json``.
2. ``validation``: paired healthy runs, through the acquisition chain and through the
   sensor surrogate (``monitoring.surrogate``: the chain's timing, static error and noise,
   measured on the same parts), same draws and seeds; the residuals' distributions side by
   side say whether the surrogate may stand in for the chain.
3. ``healthy``: the false-alarm campaign, with the thresholds, the monitor observing:
   ``runs`` runs of ``HEALTHY_DURATION_S`` over the six flight conditions, part tolerances
   (``tolerance/tolerances.csv`` for the chain, ``fdi_tolerances.csv`` for the actuator,
   ``DRIVER_*`` for the servo driver), temperatures (-55 to 125 degC), noise (0-0.238 Vrms)
   and commands (steps, doublets, sines, and the random command with a Dryden spectrum,
   ``control.turbulence``); false alarms counted with the 95 % upper bound per flight hour
   (the rule of three when there are none).
4. ``detection``: every failure case of ``actuator.failures`` x amplitude x frequency x
   flight condition through the chain at 0.238 Vrms, the monitor passivating: detection time
   (and periods of an OFC), the surface's excursion from the fault-free run (``reference``
   runs) up to the passivation plus ``SETTLE_S``, the tests that fired.

The sensor of phases 1 and 3 is the surrogate (``Campaign.sensor``) or the chain.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from drake_lvdt.actuator import failures as F
from drake_lvdt.actuator.aero import CONDITIONS
from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import configure, update
from drake_lvdt.control.command import DoubletCommand, SineCommand, StepCommand
from drake_lvdt.control.turbulence import TurbulenceCommand
from drake_lvdt.dask_runner import dask_client, run_samples
from drake_lvdt.monitoring.actuator_model import ModelParams
from drake_lvdt.monitoring.decision import (DecisionParams, Thresholds, excess, fired_tests,
                                            gain_error, ofc_critical, persistence_critical,
                                            position_statistic)
from drake_lvdt.monitoring.monitor import FdiParams
from drake_lvdt.monitoring.splice import FdiSetup
from drake_lvdt.monitoring.surrogate import chain_characteristics
from drake_lvdt.studies.montecarlo import _check_resume as check_resume
from drake_lvdt.studies.options import add_dask_options, check_dask_options, writable_dir
from drake_lvdt.studies.study import Study
from drake_lvdt.tolerance.model import (TEMPERATURE_RANGE_C, apply, draw_sample,
                                        load_tolerances, nominal_config)
from drake_lvdt.validation import ParameterError, check_choice, check_int_at_least

#: The monitor's false-alarm budget per flight hour, all its tests together (a nuisance
#: passivation of a simplex actuator loses the surface: AMC 25.1309's "major" class,
#: <= 1e-5 per flight hour), shared equally by the three threshold families.
BUDGET_PER_FH = 1e-5
THRESHOLD_FAMILIES = ("ofc", "position", "current")
#: A healthy run's armed time [s]; it runs the monitor's alignment first
#: (``ModelParams.alignment_s``), which counts neither for false alarms nor as flight time.
HEALTHY_DURATION_S = 10.0
ALIGNMENT_S = ModelParams().alignment_s
NOISE_RANGE_VRMS = (0.0, 0.238)
CONDITION_NAMES = tuple(CONDITIONS)
COMMAND_KINDS = ("step", "doublet", "sine", "turbulence")
ACTUATOR_TOLERANCES = Path(__file__).with_name("fdi_tolerances.csv")
#: The servo driver's errors (assumed: a current amplifier's gain within +-2 %, and an offset
#: within +-2 % of the rated 10 mA, the order of a servovalve's null bias).
DRIVER_GAIN_ERROR = 0.02
DRIVER_OFFSET_MA = 0.2
#: A sine command's peak rate stays within what a flight-control law commands and below the
#: actuator's no-load rate (about 55 deg/s at mid stroke): assumed.
COMMAND_RATE_LIMIT_DEG_PER_S = 40.0
#: The random command's rms times its corner frequency [deg Hz] (its rate's rms is about
#: 2 pi times that, its 3-sigma peaks within the actuator's rate): assumed.
TURBULENCE_RMS_CORNER_DEG_HZ = 1.5
#: Phases' seed streams (independent draws).
STREAMS = {"calibration": 0, "healthy": 1, "validation": 2, "detection": 3}
SENSORS = ("surrogate", "chain")
#: How long after the passivation the excursion is still counted (the valve closes within a
#: few ms; the rod stops within about 20 ms).
SETTLE_S = 0.05
#: How long a detection run goes on after the passivation, to see that the surface is held.
HOLD_CHECK_S = 0.3
DETECTION_NOISE_VRMS = 0.238
DETECTION_ONSET_S = ALIGNMENT_S + 1.0
#: The motion ratios kappa at which each healthy run's critical values are computed; the
#: thresholds take the smallest at or above the calibration's gain errors
#: (``derive_thresholds``).
MOTION_RATIOS = (0.0, 0.05, 0.1, 0.13, 0.16, 0.2, 0.25)
#: Runs whose model moved less than this [in rms, band-passed] say nothing of the gain error.
MOTION_FOR_GAIN_IN = 0.05
#: Histogram bins of the residual [in] (per run, for the pooled distributions).
HIST_EDGES_IN = np.linspace(-0.06, 0.06, 61)


def base_config() -> LoopConfig:
    """The campaigns' loop (module docstring)."""
    return configure(controller="pid_dpf", acquisition__demod="synchronous",
                     simulation__duration_s=HEALTHY_DURATION_S)


@dataclass(frozen=True)
class Campaign:
    """What ``drake-lvdt fdi`` runs (checked before any simulation)."""

    runs: int = 2000
    calibration_runs: int = 300
    validation_runs: int = 20
    detection_conditions: tuple = ("ground", "sizing")
    ofc_frequencies_hz: tuple = (0.5, 1.0, 2.0, 5.0, 10.0, 20.0)
    position_amplitudes_in: tuple = (0.006, 0.012, 0.018, 0.024, 0.036, 0.072)
    current_amplitudes_ma: tuple = (0.15, 0.3, 0.45, 0.6, 0.9, 1.8)
    sensor: str = "surrogate"
    seed: int = 0
    budget_per_fh: float = BUDGET_PER_FH

    def __post_init__(self):
        check_int_at_least("--runs", self.runs, 1)
        check_int_at_least("calibration_runs", self.calibration_runs, len(CONDITION_NAMES) * 2)
        check_int_at_least("validation_runs", self.validation_runs, 0)
        check_choice("sensor", self.sensor, SENSORS)
        check_int_at_least("seed", self.seed, 0)
        for name in self.detection_conditions:
            check_choice("detection condition", name, CONDITION_NAMES)

    @classmethod
    def quick(cls, **kw) -> "Campaign":
        """A smoke run: a few runs of each phase, two frequencies, three amplitudes."""
        return cls(**{**dict(runs=6, calibration_runs=12, validation_runs=1,
                             detection_conditions=("sizing",), ofc_frequencies_hz=(5.0,),
                             position_amplitudes_in=(0.008, 0.08),
                             current_amplitudes_ma=(0.3, 3.0)), **kw})

    def settings(self) -> dict:
        """What a resumed campaign must share with the first (``runs`` may grow: the
        healthy runs are the same draws)."""
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in self.__dict__.items() if k != "runs"}


# ------------------------------------------------------------------------------ draws

def _rows():
    return load_tolerances() + load_tolerances(ACTUATOR_TOLERANCES)


def _nominal():
    return nominal_config(base_config(), _rows())


def _command(kind: str, rng: np.random.Generator, seed: int):
    """One command of ``kind`` with its random parameters (module docstring)."""
    start = ALIGNMENT_S + float(rng.uniform(0.0, 5.0))
    if kind == "step":
        return StepCommand(amplitude_deg=float(rng.uniform(-30.0, 30.0)), start_s=start)
    if kind == "doublet":
        return DoubletCommand(amplitude_deg=float(rng.uniform(-20.0, 20.0)), start_s=start,
                              hold_s=float(rng.uniform(0.2, 1.5)))
    if kind == "sine":
        f = float(np.exp(rng.uniform(np.log(0.1), np.log(3.0))))
        top = min(15.0, COMMAND_RATE_LIMIT_DEG_PER_S / (2.0 * math.pi * f))
        return SineCommand(amplitude_deg=float(rng.uniform(1.0, top)), start_s=start,
                           frequency_hz=f)
    corner = float(rng.uniform(0.2, 2.0))
    top = min(3.0, TURBULENCE_RMS_CORNER_DEG_HZ / corner)
    return TurbulenceCommand(rms_deg=float(rng.uniform(0.5, top)),
                             corner_hz=corner, start_s=ALIGNMENT_S, seed=seed)


def healthy_draw(seed: int, phase: str, i: int) -> dict:
    """Run ``i`` of a healthy phase: its condition and command kind (balanced over the
    runs), temperature, noise level (the calibration's at the top of the range, so that the
    thresholds hold over all of it), part deviations, driver errors, command and seed."""
    ss = np.random.SeedSequence(seed, spawn_key=(STREAMS[phase], i))
    parts, rest = ss.spawn(2)
    rng = np.random.default_rng(rest)
    u, w = draw_sample(_rows(), parts)
    kind = COMMAND_KINDS[(i // len(CONDITION_NAMES)) % len(COMMAND_KINDS)]
    run_seed = int(rng.integers(0, 2 ** 31 - 1))
    noise = float(rng.uniform(*NOISE_RANGE_VRMS))
    return dict(condition=CONDITION_NAMES[i % len(CONDITION_NAMES)], kind=kind,
                temperature_c=float(rng.uniform(*TEMPERATURE_RANGE_C)),
                noise_vrms=NOISE_RANGE_VRMS[1] if phase == "calibration" else noise,
                u=[float(v) for v in u], w=[float(v) for v in w],
                driver=F.DriverParams(float(rng.uniform(-DRIVER_GAIN_ERROR, DRIVER_GAIN_ERROR)),
                                      float(rng.uniform(-DRIVER_OFFSET_MA, DRIVER_OFFSET_MA))),
                command=_command(kind, rng, run_seed), seed=run_seed)


def healthy_config(draw: dict, nominal=None) -> LoopConfig:
    """The loop of a healthy draw, through the chain."""
    nominal = _nominal() if nominal is None else nominal
    cfg = apply(nominal, _rows(), draw["u"], draw["w"], draw["temperature_c"])
    return update(cfg, {"actuator.condition": draw["condition"], "command": draw["command"],
                        "acquisition.noise.rms_v": draw["noise_vrms"],
                        "simulation.seed": draw["seed"]})


def surrogate_setup(cfg: LoopConfig, setup: FdiSetup) -> tuple[LoopConfig, FdiSetup]:
    """The loop with the sensor surrogate of ``cfg``'s own chain instead of the chain."""
    sur = chain_characteristics(cfg.acquisition, cfg.simulation.seed)
    return replace(cfg, acquisition=None), replace(setup, surrogate=sur)


# -------------------------------------------------------------------------- one run

def simulate_case(cfg: LoopConfig, setup: FdiSetup, t_end: float,
                  stop_after_passivation_s: float | None = None) -> dict:
    """Run the loop with the splice to ``t_end`` (or ``stop_after_passivation_s`` after the
    monitor passivates); returns the splice's log, the surface [deg] on the loop's log grid
    and the final ``fdi_status``."""
    from drake_lvdt.loop import build_loop, make_simulator

    splice = setup.splice()
    loop = build_loop(replace(cfg, simulation=replace(cfg.simulation, duration_s=t_end)),
                      splice)
    simulator = make_simulator(loop)
    port = loop.diagram.GetOutputPort("fdi_status") if setup.monitor is not None else None
    chunk = 0.05
    t = 0.0
    while t < t_end - 1e-12:
        t = min(t + chunk, t_end)
        simulator.AdvanceTo(t)
        if stop_after_passivation_s is not None and port is not None:
            t_pass = port.Eval(simulator.get_context())[3]
            if t_pass >= 0.0 and t >= t_pass + stop_after_passivation_s:
                break
    ctx = simulator.get_context()
    series = loop.log.read(ctx)
    grid, surface = series["surface"]
    return {"log": splice.read(ctx), "t_s": grid, "surface_deg": surface[0],
            "status": np.array(port.Eval(ctx)) if port is not None else None,
            "end_s": ctx.get_time()}


def crit_column(test: str, kappa: float) -> str:
    return f"crit_{test}_in@{kappa:g}"


def residual_statistics(log: dict, decision: DecisionParams) -> dict:
    """The critical value of each test (the OFC and position tests at each motion ratio of
    ``MOTION_RATIOS``) over the armed part of the record, the run's gain error, the
    residuals' spread and histograms."""
    armed = log["t_s"] >= ALIGNMENT_S - 1e-9
    r, m = log["residual_in"], log["motion_in"]
    rf, mf = log["filtered_residual_in"][armed], log["filtered_motion_in"][armed]
    out = {"crit_current_ma": persistence_critical(log["current_statistic_ma"][armed],
                                                   decision.current_frames),
           "gain_error": gain_error(rf, mf), "motion_rms_in": float(np.sqrt(np.mean(mf ** 2))),
           "residual_sd_in": float(np.std(r[armed])), "filtered_sd_in": float(np.std(rf)),
           "residual_max_in": float(np.max(np.abs(r[armed]))),
           "filtered_max_in": float(np.max(np.abs(rf)))}
    for kappa in MOTION_RATIOS:
        out[crit_column("ofc", kappa)] = ofc_critical(excess(rf, mf, kappa), decision)
        # the mean over the whole record (as the monitor's history), judged when armed
        out[crit_column("position", kappa)] = persistence_critical(position_statistic(
            r, decision.position_average_frames, m, kappa)[armed], decision.position_frames)
    r = r[armed]
    for name, x in (("r", r), ("rf", rf)):
        counts, _ = np.histogram(np.clip(x, HIST_EDGES_IN[0], HIST_EDGES_IN[-1]),
                                 HIST_EDGES_IN)
        out.update({f"hist_{name}_{k:02d}": int(c) for k, c in enumerate(counts)})
    return out


def evaluate_healthy(task: dict) -> dict:
    """One healthy run (a row): the draw, the critical values, the online verdict."""
    start, cpu = time.perf_counter(), time.process_time()
    draw = healthy_draw(task["seed"], task["phase"], task["index"])
    row = {"sample": task["sample"], "phase": task["phase"], "index": task["index"],
           "sensor": task["sensor"], "condition": draw["condition"],
           "q_pa": CONDITIONS[draw["condition"]].q_pa, "command": draw["kind"],
           "temperature_c": draw["temperature_c"], "noise_vrms": draw["noise_vrms"],
           "seed": draw["seed"], "error": ""}
    try:
        cfg = healthy_config(draw)
        thresholds = Thresholds.from_dict(task["thresholds"]) if task.get("thresholds") \
            else Thresholds()
        setup = FdiSetup(monitor=FdiParams(thresholds=thresholds, passivate=False),
                         driver=draw["driver"])
        if task["sensor"] == "surrogate":
            cfg, setup = surrogate_setup(cfg, setup)
            row.update(surrogate_gain_error=setup.surrogate.gain_error,
                       surrogate_offset_in=setup.surrogate.offset_in,
                       surrogate_noise_sd_in=setup.surrogate.noise_sd_in)
        run = simulate_case(cfg, setup, ALIGNMENT_S + HEALTHY_DURATION_S)
        row.update(residual_statistics(run["log"], setup.monitor.decision))
        status = run["status"]
        row.update(duration_s=run["end_s"] - ALIGNMENT_S, fdi_bits=int(status[1]),
                   first_detection_s=float(status[2]),
                   false_alarm=bool(task.get("thresholds")) and status[2] >= 0.0)
    except ParameterError as err:
        row["error"] = str(err)
    row.update(wall_s=time.perf_counter() - start, cpu_s=time.process_time() - cpu)
    return row


# ---------------------------------------------------------------------- thresholds

def derive_thresholds(rows: list[dict], budget_per_fh: float = BUDGET_PER_FH,
                      duration_s: float = HEALTHY_DURATION_S) -> Thresholds:
    """Thresholds from healthy runs (module docstring): kappa, the smallest of
    ``MOTION_RATIOS`` at or above every run's gain error (runs that moved), then per flight
    condition the critical values' ``tail_quantile`` at kappa at a per-run exceedance of
    budget / 3 x duration; the current's over all conditions. Sorted by dynamic pressure."""
    p_run = budget_per_fh / len(THRESHOLD_FAMILIES) * duration_s / 3600.0
    good = [r for r in rows if not r["error"]]
    moved = [abs(r["gain_error"]) for r in good if r["motion_rms_in"] >= MOTION_FOR_GAIN_IN]
    worst = max(moved, default=0.0)
    kappa = next((k for k in MOTION_RATIOS if k >= worst), MOTION_RATIOS[-1])
    by_q = {}
    for name in CONDITION_NAMES:
        mine = [r for r in good if r["condition"] == name]
        if len(mine) < 2:
            continue
        by_q[CONDITIONS[name].q_pa] = [tail_quantile([r[crit_column(k, kappa)] for r in mine],
                                                     p_run) for k in ("ofc", "position")]
    if not by_q:
        raise ParameterError("calibration runs", len(good), "are too few: need two per "
                             "flight condition")
    q = sorted(by_q)
    current = tail_quantile([r["crit_current_ma"] for r in good], p_run)
    return Thresholds(tuple(q), tuple(by_q[k][0] for k in q), tuple(by_q[k][1] for k in q),
                      current, kappa, budget_per_fh,
                      f"{len(good)} healthy runs: kappa above the largest gain error "
                      f"{worst:.3f}; exponential tails of the critical values, per-run exceedance "
                      f"{p_run:.3g} per test family")


#: The share of the critical values whose exceedances the tail is fitted to.
TAIL_FRACTION = 0.5


def tail_quantile(values, p_exceed: float, tail_fraction: float = TAIL_FRACTION) -> float:
    """The value exceeded with probability ``p_exceed``, from an exponential tail fitted to
    the upper ``tail_fraction`` of ``values``: P(X > x) = f exp(-(x - u) / beta) beyond the
    (1 - f) quantile u, beta the exceedances' mean (its maximum-likelihood estimate). A
    maximum of many light-tailed (Gaussian, bounded) terms is in the Gumbel's domain, whose
    excesses over a high level are exponential (Pickands; Balkema and de Haan); the fit to
    the upper part alone is not pulled by the lower tail, which false alarms never see.
    Where the values do not vary, their largest."""
    v = np.sort(np.asarray(values, dtype=float))
    u = float(np.quantile(v, 1.0 - tail_fraction))
    excess = v[v > u] - u
    if excess.size == 0 or p_exceed >= tail_fraction:
        return float(v.max())
    return u + float(excess.mean()) * math.log(tail_fraction / p_exceed)


def false_alarm_summary(rows: list[dict]) -> dict:
    """``fdi.json``'s ``healthy``: runs, flight hours, false alarms and the 95 % upper bound
    on their rate per flight hour (exact Poisson; 3/hours, the rule of three, at zero)."""
    from scipy.stats import chi2

    good = [r for r in rows if not r["error"]]
    hours = sum(r["duration_s"] for r in good) / 3600.0
    alarms = sum(bool(r["false_alarm"]) for r in good)
    upper = (3.0 if alarms == 0 else 0.5 * chi2.ppf(0.95, 2 * (alarms + 1))) / hours \
        if hours > 0 else math.inf
    return {"runs": len(good), "flight_hours": hours, "false_alarms": alarms,
            "false_alarm_rate_upper95_per_fh": upper, "failed_runs": len(rows) - len(good)}


# ------------------------------------------------------------------------ detection

def detection_config(condition: str, seed: int) -> LoopConfig:
    """The detection runs' loop: nominal parts, 0.238 Vrms, steady flight at the condition
    (the surface held at 2 deg, a slow 1 deg sine about it: the monitor sees the model move)."""
    return update(base_config(), {"actuator.condition": condition,
                                  "acquisition.noise.rms_v": DETECTION_NOISE_VRMS,
                                  "command": SineCommand(amplitude_deg=1.0, start_s=0.0,
                                                         frequency_hz=0.2),
                                  "simulation.seed": seed})


def _onset(case) -> float:
    return case.onset_s


def detection_cases(c: Campaign) -> list[dict]:
    """Every failure case x amplitude x frequency (OFC) x condition, with its window:
    an OFC to 3 periods after the onset (plus ``SETTLE_S`` and a frame), the others 2 s."""
    onset = DETECTION_ONSET_S
    cases = []
    for cls, amplitudes, unit, field in (
            (F.LiquidPositionOscillation, c.position_amplitudes_in, "in", "amplitude_in"),
            (F.SolidPositionOscillation, c.position_amplitudes_in, "in", "amplitude_in"),
            (F.LiquidCurrentOscillation, c.current_amplitudes_ma, "mA", "amplitude_ma"),
            (F.SolidCurrentOscillation, c.current_amplitudes_ma, "mA", "amplitude_ma")):
        for f in c.ofc_frequencies_hz:
            for a in amplitudes:
                cases.append(dict(failure=cls(onset_s=onset, frequency_hz=f, **{field: a}),
                                  frequency_hz=f, amplitude=a, unit=unit,
                                  window_s=3.0 / f + SETTLE_S + 0.004))
    others = [(F.DriverHardover(onset, 1), None, ""), (F.DriverHardover(onset, -1), None, ""),
              (F.DriverStuck(onset, 3.0), 3.0, "mA"), (F.DriverStuck(onset, None), None, ""),
              (F.TorqueMotorOpen(onset), None, ""), (F.RodJam(onset), None, ""),
              (F.SpoolJam(onset, 0.2), 0.2, "of rated travel"),
              (F.SpoolJam(onset, -0.05), -0.05, "of rated travel"),
              (F.CoreDisconnect(onset), None, ""), (F.GainDrift(onset, 0.01), 0.01, "1/s"),
              (F.GainDrift(onset, 0.001), 0.001, "1/s")]
    for failure, amplitude, unit in others:
        cases.append(dict(failure=failure, frequency_hz=None, amplitude=amplitude, unit=unit,
                          window_s=2.0))
    out = []
    for name in c.detection_conditions:
        for case in cases:
            out.append(dict(case, condition=name))
    return out


def _kind(failure) -> str:
    name = F.FAILURES.name_of(failure)
    return "liquid" if "liquid" in name else "solid" if "solid" in name else name


def evaluate_detection(task: dict) -> dict:
    """One failure case (a row of ``fdi.json``'s ``detection``)."""
    start, cpu = time.perf_counter(), time.process_time()
    failure = task["failure"]
    onset = _onset(failure)
    row = {"sample": task["sample"], "case": F.FAILURES.name_of(failure),
           "location": F.location_of(failure), "kind": _kind(failure),
           "frequency_hz": task["frequency_hz"], "amplitude": task["amplitude"],
           "unit": task["unit"], "condition": task["condition"], "error": ""}
    try:
        cfg = detection_config(task["condition"], task["seed"])
        thresholds = Thresholds.from_dict(task["thresholds"])
        setup = FdiSetup(failure=failure, monitor=FdiParams(thresholds=thresholds))
        run = simulate_case(cfg, setup, onset + task["window_s"] + HOLD_CHECK_S, HOLD_CHECK_S)
        row.update(detection_metrics(run, task, onset))
    except ParameterError as err:
        row["error"] = str(err)
    row.update(wall_s=time.perf_counter() - start, cpu_s=time.process_time() - cpu)
    return row


def detection_metrics(run: dict, task: dict, onset: float) -> dict:
    """detected (at or after the onset), detection time [s] and periods, the first tests, the
    excursion [deg] from the fault-free run up to the passivation plus ``SETTLE_S``, and up to
    the passivation instant alone."""
    mode, bits, first, t_pass, _ = run["status"]
    log = run["log"]
    detected = bool(first >= onset - 1e-9)
    fired = []
    if first >= 0.0:
        k = int(np.argmin(np.abs(log["t_s"] - first)))
        fired = fired_tests(int(log["bits"][k]))
    t, y = run["t_s"], run["surface_deg"]
    ref_t, ref = np.asarray(task["reference_t_s"]), np.asarray(task["reference_surface_deg"])
    end = t_pass + SETTLE_S if t_pass >= 0.0 else onset + task["window_s"]
    sel = (t >= onset) & (t <= end + 1e-9)
    deviation = np.abs(y[sel] - np.interp(t[sel], ref_t, ref))
    # before the passivation acts: what the detection's latency alone let through
    until = t[sel] <= (t_pass if t_pass >= 0.0 else end) + 1e-9
    # after the passivation the surface should stay where it is (a held actuator)
    drift = float(abs(y[-1] - y[sel][-1])) if t_pass >= 0.0 and sel.any() else None
    f = task["frequency_hz"]
    dt = first - onset if detected else None
    return {"detected": detected, "detection_time_s": dt,
            "periods": dt * f if (dt is not None and f) else None,
            "excursion_deg": float(deviation.max()) if deviation.size else 0.0,
            "excursion_at_passivation_deg": float(deviation[until].max()) if until.any()
            else 0.0,
            "tests": ",".join(fired), "false_alarm_before_onset": bool(0.0 <= first < onset),
            "drift_after_passivation_deg": drift,
            "passivation_s": float(t_pass) if t_pass >= 0.0 else None,
            "end_s": run["end_s"]}


def evaluate_reference(task: dict) -> dict:
    """The fault-free run of a condition (the detection's excursion reference), monitor on:
    its surface trace and any detection (a false alarm)."""
    cfg = detection_config(task["condition"], task["seed"])
    run = simulate_case(cfg, FdiSetup(monitor=FdiParams(
        thresholds=Thresholds.from_dict(task["thresholds"]), passivate=False)),
        task["duration_s"])
    return {"sample": task["sample"], "condition": task["condition"],
            "t_s": run["t_s"].tolist(), "surface_deg": run["surface_deg"].tolist(),
            "first_detection_s": float(run["status"][2]), "error": ""}


# --------------------------------------------------------------------------- running

def healthy_tasks(c: Campaign, phase: str, n: int, sensor: str, thresholds=None,
                  first: int = 0) -> list[dict]:
    return [dict(sample=first + i, seed=c.seed, phase=phase, index=i, sensor=sensor,
                 thresholds=thresholds) for i in range(n)]


def run_campaign(c: Campaign, out_dir, scheduler=None, workers=None,
                 progress: bool = True) -> dict:
    """All phases into ``out_dir`` (resumable): ``thresholds.json``, ``fdi.json``,
    ``coverage.json`` (``drake-lvdt safety --fdi`` reads either), the phases' tables, the
    report and figures. Returns ``fdi.json``'s content."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    check_resume(out, c, write=False)      # the tolerance study's record, run.json
    start = time.perf_counter()
    with dask_client(scheduler, workers) as client:       # one cluster for every phase
        check_resume(out, c)              # recorded once the cluster is there
        return _run_phases(c, out, dict(client=client, progress=progress), start)


def _run_phases(c: Campaign, out: Path, run: dict, start: float) -> dict:
    calibration, _ = run_samples(evaluate_healthy, healthy_tasks(
        c, "calibration", c.calibration_runs, c.sensor), out / "calibration",
        desc="calibration runs", **run)
    thresholds = derive_thresholds(calibration, c.budget_per_fh)
    (out / "thresholds.json").write_text(json.dumps(thresholds.as_dict(), indent=1))
    th = thresholds.as_dict()
    cases = detection_cases(c)
    longest = max(case["window_s"] for case in cases) + DETECTION_ONSET_S + HOLD_CHECK_S
    references, _ = run_samples(evaluate_reference, [
        dict(sample=k, condition=name, seed=c.seed + k, thresholds=th, duration_s=longest)
        for k, name in enumerate(c.detection_conditions)], out / "references",
        desc="reference runs", **run)
    ref = {r["condition"]: r for r in references}
    seeds = {name: c.seed + k for k, name in enumerate(c.detection_conditions)}
    detection, _ = run_samples(evaluate_detection, [
        dict(case, sample=k, seed=seeds[case["condition"]], thresholds=th,
             reference_t_s=ref[case["condition"]]["t_s"],
             reference_surface_deg=ref[case["condition"]]["surface_deg"])
        for k, case in enumerate(cases)], out / "detection", desc="failure cases", **run)
    validation = []
    if c.validation_runs:
        validation, _ = run_samples(evaluate_healthy, [
            t for i in range(c.validation_runs) for t in (
                dict(sample=2 * i, seed=c.seed, phase="validation", index=i, sensor="chain",
                     thresholds=th),
                dict(sample=2 * i + 1, seed=c.seed, phase="validation", index=i,
                     sensor="surrogate", thresholds=th))],
            out / "validation", desc="validation runs (chain, surrogate)", **run)
    healthy, _ = run_samples(evaluate_healthy, healthy_tasks(c, "healthy", c.runs, c.sensor, th),
                             out / "healthy", desc="healthy runs", **run)
    result = {"healthy": false_alarm_summary(healthy),
              "detection": [{k: r.get(k) for k in DETECTION_KEYS} for r in detection],
              "thresholds": th,
              "validation": validation_summary(validation, thresholds.motion_ratio),
              "references": [{"condition": r["condition"],
                              "false_alarm": r["first_detection_s"] >= 0.0}
                             for r in references],
              "campaign": c.settings(), "wall_s": time.perf_counter() - start}
    (out / "fdi.json").write_text(json.dumps(result, indent=1))
    write_coverage(result, out / "coverage.json", str(out / "fdi.json"))
    from drake_lvdt.studies.fdi_report import write_report
    write_report(result, calibration, validation, healthy, detection, out)
    return result


def write_coverage(result: dict, path, source: str) -> None:
    """The summary ``drake-lvdt safety`` reads: each effect's coverage and late fraction."""
    from drake_lvdt.studies.safety import coverage_from_fdi

    Path(path).write_text(json.dumps({"coverage": coverage_from_fdi(result),
                                      "source": source}, indent=1))


DETECTION_KEYS = ("case", "location", "kind", "frequency_hz", "amplitude", "unit",
                  "condition", "detected", "detection_time_s", "periods", "excursion_deg",
                  "excursion_at_passivation_deg", "drift_after_passivation_deg", "tests", "false_alarm_before_onset", "error")


def validation_summary(rows: list[dict], kappa: float = 0.0) -> dict:
    """The paired runs, chain against surrogate: per statistic (the critical values at the
    thresholds' motion ratio ``kappa``) the two means, the paired differences' mean and its
    95 % interval, and a two-sample Kolmogorov-Smirnov test of the pooled per-frame residual
    (from the histograms)."""
    from scipy.stats import ks_2samp, t as student

    chain = {r["index"]: r for r in rows if r["sensor"] == "chain" and not r["error"]}
    sur = {r["index"]: r for r in rows if r["sensor"] == "surrogate" and not r["error"]}
    pairs = sorted(set(chain) & set(sur))
    out = {"pairs": len(pairs)}
    if len(pairs) < 2:
        return out
    for key in ("residual_sd_in", "filtered_sd_in", "residual_max_in", "filtered_max_in",
                crit_column("ofc", kappa), crit_column("position", kappa), "crit_current_ma",
                "gain_error"):
        a = np.array([chain[i][key] for i in pairs])
        b = np.array([sur[i][key] for i in pairs])
        d = a - b
        half = student.ppf(0.975, d.size - 1) * d.std(ddof=1) / math.sqrt(d.size)
        out[key] = {"chain_mean": float(a.mean()), "surrogate_mean": float(b.mean()),
                    "difference_mean": float(d.mean()), "difference_ci95": [
                        float(d.mean() - half), float(d.mean() + half)]}
    for name in ("r", "rf"):
        cols = [c for c in chain[pairs[0]] if c.startswith(f"hist_{name}_")]
        centres = 0.5 * (HIST_EDGES_IN[1:] + HIST_EDGES_IN[:-1])
        ca = np.sum([[chain[i][c] for c in cols] for i in pairs], axis=0)
        cb = np.sum([[sur[i][c] for c in cols] for i in pairs], axis=0)
        # a sample of bin centres per count: the KS test on the binned distributions
        res = ks_2samp(np.repeat(centres, ca), np.repeat(centres, cb))
        out[f"ks_{name}"] = {"statistic": float(res.statistic), "p_value": float(res.pvalue),
                             "frames": [int(ca.sum()), int(cb.sum())]}
    return out


# --- the command --------------------------------------------------------------------------

class Fdi(Study, name="fdi",
          help="model-based monitoring: healthy (false alarms) and failure (detection) "
               "campaigns on Dask"):
    """The model-based monitor's campaigns (healthy, detection) on Dask."""

    def add_arguments(self, p) -> None:
        p.add_argument("--out", default="results/fdi",
                       help="output folder (a run into the same folder resumes)")
        add_dask_options(p)
        p.add_argument("--runs", type=int, default=None,
                       help="healthy runs of 10 s (default 2000; --quick 6); may grow on resume")
        p.add_argument("--sensor", choices=("surrogate", "chain"), default="surrogate",
                       help="the healthy and calibration runs' sensor: the chain's surrogate "
                            "(its timing, static error and noise) or the chain itself")
        p.add_argument("--seed", type=int, default=0, help="seed of every draw")
        p.add_argument("--quick", action="store_true",
                       help="smoke run: 12 calibration, 6 healthy runs, one validation pair, one "
                            "condition, one OFC frequency, two amplitudes")

    def run(self, args) -> int:
        check_dask_options(args)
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
