"""``drake-lvdt robustness``: worst-case margins over the flight envelope x the uncertainty set
of ``uncertainty.csv``, per controller and sensor model, and the hybrid loop at the worst
points.

Linear part, one work item per (flight condition, trim) (``point_rows``): for each controller
and sensor model (ideal, and the acquisition chain with each demodulator's model), the
sampled-data loop broken at the controller's current (``analysis.sampled_data.ModalLoop``,
the modal form of ``build_sampled_loop``) at every corner of the box over the linear
dimensions (computation delay, bulk modulus, flow gain, null pressure gain, pressure gain,
supply pressure with the same valve: 2^6 points), then ``scipy.optimize.minimize`` (Powell,
bounded) over the box from the worst corner of the sensor model that is worst there, on the
normalised margin min(GM / GM_req, PM / PM_req, DM / DM_req) (negative for an unstable
loop); the other sensor models are evaluated at its result too. Each row holds the smallest
gain, phase and disk margin met and where (``worst_by_margin``), and ``worst``, the point
of the binding (smallest normalised) margin.

Requirements: MIL-F-9490D / SAE AS94900's 6 dB and 45 deg, and a disk margin of 0.5, for the
normal laws; for the fallback law (``pid_lowpass``, the degraded mode) the failure-state
requirement ``FAILURE_STATE``: the search tool did not find MIL-F-9490D's failure-state
figure, so 3 dB / 30 deg (the study's assumed fallback), no disk-margin requirement.

Hybrid part (``hybrid_runs``): the Drake loop at each controller's worst points (those that
model their delay and transducers in the loop), a 0.5 deg step about the trim (trims beyond
the 30 deg command limit are taken at +-30.5 deg), with the point's friction and with none;
a residual peak to peak over the last 0.5 s below 0.005 deg is no limit cycle. The degraded
mode: a transducer failure injected at the fallback law's worst point. The pump ripple on the
supply at the nominal point. The sizing-point performance (30 deg step, the current saturated for most of the slew) and the dynamic
stiffness |H / theta| per controller and condition (``analysis.sampled_data``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from drake_lvdt.actuator.aero import CONDITIONS, condition_named
from drake_lvdt.actuator.first_stage.continuous import ContinuousFirstStage
from drake_lvdt.analysis import stiffness
from drake_lvdt.analysis.linearize import linearize_actuator
from drake_lvdt.analysis.sampled_data import (ModalLoop, controller_law, frequency_grid,
                                              law_responses, loop_io, margin_summary)
from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import update
from drake_lvdt.control import CONTROLLERS
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.runner import run_all
from drake_lvdt.studies import uncertainty
from drake_lvdt.studies.envelope import ENVELOPE_GRID_PATHS, sensor_model
from drake_lvdt.studies.options import (add_grid_study_options, base_config, finish_config,
                                        refuse_grid_paths, writable_dir)
from drake_lvdt.studies.study import Study
from drake_lvdt.validation import ParameterError, check_int_at_least

#: The keys every row of ``robustness.json`` has (first the headline ones).
ROW_KEYS = ("controller", "condition", "trim_deg", "sensor", "worst", "gain_margin_db",
            "phase_margin_deg", "disk_margin", "stable", "worst_by_margin", "requirement",
            "meets", "evaluations")
#: (GM dB, PM deg, disk margin) required of a normal law (MIL-F-9490D / SAE AS94900).
NORMAL = (6.0, 45.0, 0.5)
#: The failure-state requirement: MIL-F-9490D's figure not found, 3 dB / 30 deg assumed.
FAILURE_STATE = (3.0, 30.0, None)
#: Laws judged by the failure-state requirement (the degraded mode).
FALLBACK_LAWS = ("pid_lowpass",)
#: To the stops (+-33.29 deg), 0.09 deg inside so the stop contact is not linearised.
TRIMS_DEG = (-33.2, -30.0, -15.0, 0.0, 15.0, 30.0, 33.2)
CONTROLLERS_STUDIED = ("pid_tuned", "pid_dpf", "pid_dpf_digital", "pid_dpf_analog",
                       "pid_dpf_scheduled", "pid_lowpass")
SMALL_STEP_DEG = 0.5
TAIL_S = 0.5
LIMIT_CYCLE_DEG = 0.005
COMMAND_TRIM_LIMIT_DEG = 30.5          # |trim| the 0.5 deg step back towards 0 can reach


@dataclass(frozen=True)
class RobustnessGrid:
    """What ``run_robustness`` covers (``quick``: a small subset, for tests and trials)."""

    conditions: tuple = tuple(CONDITIONS)
    trims_deg: tuple = TRIMS_DEG
    sensors: tuple = ("ideal",) + tuple(f"acquisition:{d}" for d in DEMODULATORS.names())
    controllers: tuple = CONTROLLERS_STUDIED
    optimiser_evaluations: int = 40
    frequency_points: int = 800
    hybrid_points: int = 2          # worst (condition, trim) points per controller

    @classmethod
    def quick(cls) -> "RobustnessGrid":
        return cls(conditions=("ground", "sizing"), trims_deg=(0.0, 33.2),
                   sensors=("ideal", "acquisition:oversampling_averaging"),
                   controllers=("pid_dpf", "pid_dpf_analog", "pid_lowpass"),
                   optimiser_evaluations=12, frequency_points=400, hybrid_points=1)

    def __post_init__(self):
        for c in self.conditions:
            condition_named(c)
        for c in self.controllers:
            CONTROLLERS[c]
        for s in self.sensors:
            sensor_model(s, LoopConfig())
        for t in self.trims_deg:
            if not -33.25 <= t <= 33.25:
                raise ParameterError("trims_deg", t, "is outside the valid range -33.25 to "
                                     "33.25 deg (the stops are at +-33.29 deg)", "deg")
        check_int_at_least("optimiser_evaluations", self.optimiser_evaluations, 0)
        check_int_at_least("frequency_points", self.frequency_points, 100)
        check_int_at_least("hybrid_points", self.hybrid_points, 0)


def requirement_of(controller_name: str) -> tuple:
    return FAILURE_STATE if controller_name in FALLBACK_LAWS else NORMAL


def normalised_margin(m: dict, req: tuple) -> float:
    """min(GM / GM_req, PM / PM_req, DM / DM_req): >= 1 meets the requirement, < 0 is an
    unstable loop (its margins carry the minus sign)."""
    gm = m["gain_margin_db"] if math.isfinite(m["gain_margin_db"]) else 1e3
    pm = m["phase_margin_deg"] if math.isfinite(m["phase_margin_deg"]) else 1e3
    parts = [gm / req[0], pm / req[1]]
    if req[2] is not None:
        parts.append(m["disk_margin"] / req[2] if m["stable"] else -1e-3)
    if not m["stable"]:
        parts.append(-1e-3)
    return float(min(parts))


class PointEvaluator:
    """The linear loop at one (condition, trim) for any point of the box: plants cached by
    their parameters, laws' responses by controller."""

    def __init__(self, base: LoopConfig, condition, trim_deg: float, freqs):
        """``condition``: a name of ``CONDITIONS`` or a ``FlightCondition``."""
        if isinstance(condition, str):
            condition = CONDITIONS[condition]
        self.actuator = replace(base.actuator, condition=condition)
        self.trim_deg, self.freqs, self.base = trim_deg, freqs, base
        self._plants, self._laws, self._sensors = {}, {}, {}

    def plant(self, point: dict):
        key = tuple(round(float(point[n]), 9) for n in uncertainty.PLANT if n in point)
        if key not in self._plants:
            self._plants[key] = linearize_actuator(
                uncertainty.actuator_at(self.actuator, point), self.trim_deg)
        return self._plants[key]

    def sensor(self, name: str):
        if name not in self._sensors:
            self._sensors[name] = sensor_model(name, self.base)
        return self._sensors[name]

    def margins(self, controller, sensor: str, point: dict) -> dict:
        controller = controller.at_condition(self.actuator.condition)
        if controller not in self._laws:
            law = controller_law(controller)
            self._laws[controller] = (law, law_responses(law, self.freqs, controller.period_s))
        law, response = self._laws[controller]
        plant = self.plant(point)
        io = uncertainty.io_at(loop_io(controller, plant.trim.rod_in), point)
        loop = ModalLoop(plant, self.sensor(sensor), io, controller.period_s)
        return margin_summary(self.freqs, loop.open_loop(law, self.freqs, response),
                              loop.stable(law))


class Worst:
    """The smallest margins met over the evaluated points, and where."""

    def __init__(self, req: tuple):
        self.req, self.count, self.stable = req, 0, True
        self.by_margin = {}
        self.binding = (math.inf, None)

    def add(self, m: dict, point: dict) -> float:
        self.count += 1
        self.stable &= bool(m["stable"])
        for key in ("gain_margin_db", "phase_margin_deg", "disk_margin"):
            value = m[key]
            if key not in self.by_margin or value < self.by_margin[key][0]:
                self.by_margin[key] = (value, dict(point))
        n = normalised_margin(m, self.req)
        if n < self.binding[0]:
            self.binding = (n, dict(point))
        return n


def _finite(v):
    return None if v is None or not math.isfinite(v) else float(v)


def _row(name, condition, trim, sensor, worst: Worst) -> dict:
    req = worst.req
    gm, pm, dm = (worst.by_margin[k][0] for k in ("gain_margin_db", "phase_margin_deg",
                                                   "disk_margin"))
    meets = worst.stable and gm >= req[0] and pm >= req[1] and (req[2] is None or dm >= req[2])
    return {"controller": name, "condition": condition, "trim_deg": trim, "sensor": sensor,
            "worst": worst.binding[1], "gain_margin_db": _finite(gm),
            "phase_margin_deg": _finite(pm), "disk_margin": _finite(dm),
            "stable": bool(worst.stable),
            "worst_by_margin": {k: {"value": _finite(v), "at": p}
                                for k, (v, p) in worst.by_margin.items()},
            "requirement": "failure_state" if req is FAILURE_STATE else "normal",
            "meets": bool(meets), "normalised_margin": _finite(worst.binding[0]),
            "evaluations": worst.count}


def _search(evaluator: PointEvaluator, controller, sensor: str, start: dict, names,
            bounds, worst: Worst, evaluations: int) -> dict:
    """Powell over the box in unit coordinates from ``start``; returns the best (lowest
    normalised margin) point found."""
    if evaluations <= 0 or not names:
        return start
    lo = np.array([b[0] for b in bounds])
    span = np.array([b[1] - b[0] for b in bounds])
    span[span == 0.0] = 1.0

    def point_of(u):
        return dict(start, **{n: float(v) for n, v in zip(names, lo + np.clip(u, 0, 1) * span)})

    def objective(u):
        p = point_of(u)
        return worst.add(evaluator.margins(controller, sensor, p), p)

    u0 = (np.array([start[n] for n in names]) - lo) / span
    res = minimize(objective, u0, method="Powell", bounds=[(0.0, 1.0)] * len(names),
                   options={"maxfev": evaluations, "xtol": 1e-3, "ftol": 1e-4})
    return point_of(res.x)


def point_rows(item) -> list[dict]:
    """Rows of one (condition, trim): corners for every controller and sensor, the optimiser
    for each controller's worst sensor, its result for the others."""
    from threadpoolctl import threadpool_limits

    base, grid, uset, condition, trim = item
    with threadpool_limits(1):          # small matrices: BLAS threads only contend
        freqs = frequency_grid(base.control_period_s, points=grid.frequency_points)
        evaluator = PointEvaluator(base, condition, trim, freqs)
        names = uset.linear_names()
        corners = uset.corners(names)
        rows = []
        for name in grid.controllers:
            controller = CONTROLLERS.default(name)
            worst = {s: Worst(requirement_of(name)) for s in grid.sensors}
            for sensor in grid.sensors:
                for point in corners:
                    worst[sensor].add(evaluator.margins(controller, sensor, point), point)
            first = min(grid.sensors, key=lambda s: worst[s].binding[0])
            found = _search(evaluator, controller, first, worst[first].binding[1], names,
                            uset.bounds(names), worst[first], grid.optimiser_evaluations)
            for sensor in grid.sensors:
                if sensor != first:
                    worst[sensor].add(evaluator.margins(controller, sensor, found), found)
                rows.append(_row(name, condition, trim, sensor, worst[sensor]))
        return rows


def linear_rows(base, grid, uset, jobs, progress) -> list[dict]:
    items = [(base, grid, uset, c, t) for c in grid.conditions for t in grid.trims_deg]
    return [r for rows in run_all(point_rows, items, jobs, progress, desc="robustness grid")
            for r in rows]


# --- the hybrid loop --------------------------------------------------------------------------

def _loop_config(base: LoopConfig, controller, condition: str, point: dict, sensor: str,
                 friction_lbf: float) -> LoopConfig:
    kind, _, demod = sensor.partition(":")
    actuator = uncertainty.actuator_at(replace(base.actuator, condition=CONDITIONS[condition]),
                                       dict(point, coulomb_friction_lbf=friction_lbf))
    first_stage = base.first_stage
    if not controller.held_output:
        first_stage = ContinuousFirstStage()      # its current changes between samples
    cfg = replace(base, actuator=actuator, first_stage=first_stage,
                  controller=uncertainty.controller_at(controller, point))
    if kind == "ideal":
        return replace(cfg, acquisition=None)
    return update(cfg, {"acquisition.demod": demod})


def small_step(cfg: LoopConfig, trim_deg: float, hold_s: float = 1.3) -> LoopConfig:
    """A 0.5 deg step towards the centre about the trim (clipped to the command's reach),
    logged at 1 ms."""
    from drake_lvdt.control.command import StepCommand, TrimStepCommand

    trim = float(np.clip(trim_deg, -COMMAND_TRIM_LIMIT_DEG, COMMAND_TRIM_LIMIT_DEG))
    if trim == 0.0:
        cmd, duration = StepCommand(SMALL_STEP_DEG, 0.2), 2.0
    else:
        cmd = TrimStepCommand(-math.copysign(SMALL_STEP_DEG, trim), 0.2, trim, hold_s)
        duration = 0.2 + hold_s + 1.5
    return replace(cfg, command=cmd, simulation=replace(cfg.simulation, duration_s=duration,
                                                        log_period_s=1e-3))


def hybrid_configs(base: LoopConfig, rows: list[dict], grid: RobustnessGrid,
                   uset) -> list[tuple[dict, LoopConfig]]:
    """(label, configuration) of the hybrid confirmations."""
    runs = []
    nominal_friction = uset.range("coulomb_friction_lbf").nominal \
        if "coulomb_friction_lbf" in uset.names else base.actuator.coulomb_friction_lbf
    worst_friction = uset.range("coulomb_friction_lbf").high \
        if "coulomb_friction_lbf" in uset.names else nominal_friction
    for name in grid.controllers:
        controller = CONTROLLERS.default(name)
        if not uncertainty.models_io(controller):
            continue
        picked, seen = [], set()
        for r in sorted((r for r in rows if r["controller"] == name),
                        key=lambda r: r["normalised_margin"] if r["normalised_margin"]
                        is not None else math.inf):
            if (r["condition"], r["trim_deg"]) not in seen:
                seen.add((r["condition"], r["trim_deg"]))
                picked.append(r)
            if len(picked) == grid.hybrid_points:
                break
        for r in picked:
            for friction in (worst_friction, 0.0):
                cfg = small_step(_loop_config(base, controller, r["condition"], r["worst"],
                                              r["sensor"], friction), r["trim_deg"])
                runs.append(({"kind": "worst_point", "controller": name,
                              "condition": r["condition"], "trim_deg": r["trim_deg"],
                              "sensor": r["sensor"], "worst": r["worst"],
                              "friction_lbf": friction}, cfg))
    runs += degraded_configs(base, rows, grid, uset, worst_friction)
    runs += ripple_configs(base, grid, nominal_friction)
    runs += performance_configs(base, grid)
    return runs


def ripple_configs(base: LoopConfig, grid: RobustnessGrid, friction: float) -> list:
    """Each pressure-feedback law at the nominal point, sizing, 0 deg, with the pump ripple on
    the supply (``actuator.SupplyRipple``: 562.5 Hz, 50 psi), friction as nominal and none:
    what the ripple (aliased to ~62 Hz by a sampled feedback) leaves on the surface."""
    from drake_lvdt.actuator.params import SupplyRipple

    runs = []
    for name in grid.controllers:
        controller = CONTROLLERS.default(name)
        if getattr(controller, "transducer", None) is None:
            continue
        for fr in (friction, 0.0):
            cfg = _loop_config(base, controller, "sizing", {}, "ideal", fr)
            cfg = replace(cfg, actuator=replace(cfg.actuator, supply_ripple=SupplyRipple()))
            runs.append(({"kind": "ripple", "controller": name, "condition": "sizing",
                          "trim_deg": 0.0, "sensor": "ideal", "worst": {}, "friction_lbf": fr},
                         small_step(cfg, 0.0)))
    return runs


def degraded_configs(base, rows, grid, uset, friction) -> list:
    """Each DPF law with a transducer failure (open, chamber 1) during the hold at the
    fallback law's worst point, then the small step: the degraded mode in the loop."""
    fallback = [r for r in rows if r["controller"] in FALLBACK_LAWS]
    if not fallback:
        return []
    r = min(fallback, key=lambda r: r["normalised_margin"] if r["normalised_margin"]
            is not None else math.inf)
    runs = []
    for name in grid.controllers:
        controller = CONTROLLERS.default(name)
        if getattr(controller, "transducer", None) is None:
            continue
        failed = replace(controller, transducer=replace(controller.transducer,
                                                        failure_time_s=0.9))
        for fr in (friction, 0.0):
            cfg = small_step(_loop_config(base, failed, r["condition"], r["worst"],
                                          r["sensor"], fr), r["trim_deg"])
            runs.append(({"kind": "degraded", "controller": name, "condition": r["condition"],
                          "trim_deg": r["trim_deg"], "sensor": r["sensor"], "worst": r["worst"],
                          "friction_lbf": fr, "failure_time_s": 0.9}, cfg))
    return runs


def performance_configs(base: LoopConfig, grid: RobustnessGrid) -> list:
    """The 30 deg step at the sizing point, nominal parameters, ideal sensor, per new law."""
    from drake_lvdt.control.command import StepCommand

    runs = []
    for name in grid.controllers:
        controller = CONTROLLERS.default(name)
        if not uncertainty.models_io(controller):
            continue
        cfg = _loop_config(base, controller, "sizing", {}, "ideal",
                           base.actuator.coulomb_friction_lbf)
        cfg = replace(cfg, command=StepCommand(30.0, 0.202),
                      simulation=replace(cfg.simulation, duration_s=2.0, log_period_s=1e-3))
        runs.append(({"kind": "step_30deg", "controller": name, "condition": "sizing",
                      "trim_deg": 0.0, "sensor": "ideal"}, cfg))
    return runs


def hybrid_run(item) -> dict:
    """One hybrid run and what it shows (tail peak to peak, step metrics, saturation)."""
    from drake_lvdt.loop import simulate
    from drake_lvdt.metrics import tail_peak_to_peak
    from drake_lvdt.studies.envelope import _dominant_frequency

    label, cfg = item
    r = simulate(cfg)
    m = r.step_metrics()
    lim = cfg.actuator.current_limit_ma
    out = dict(label, wall_s=r.wall_s, settled=m.settled, settling_time_s=m.settling_time_s,
               overshoot_pct=m.overshoot_pct, final_error_pct=m.final_error_pct,
               tail_peak_to_peak_deg=tail_peak_to_peak(r.t, r.surface_deg, TAIL_S),
               tail_frequency_hz=_dominant_frequency(r.t, r.surface_deg, TAIL_S),
               max_current_ma=float(np.max(np.abs(r.servo_current_ma))),
               saturated_s=float(np.sum(np.abs(r.servo_current_ma) >= 0.999 * lim)
                                 * cfg.simulation.log_period_s))
    out["limit_cycle"] = out["tail_peak_to_peak_deg"] >= LIMIT_CYCLE_DEG
    out["traces"] = {"t_s": r.t.tolist(), "surface_deg": r.surface_deg.tolist(),
                     "command_deg": r.command_deg.tolist(),
                     "servo_current_ma": r.servo_current_ma.tolist()}
    return out


def _cost(item) -> float:
    cfg = item[1]
    weight = 1.0 if cfg.acquisition is None else 6.0
    return cfg.simulation.duration_s * weight * (3.0 if not cfg.controller.held_output
                                                 else 1.0)


# --- the whole study --------------------------------------------------------------------------

def schedules(names) -> list[dict]:
    """The gain schedule of each studied law that has one (``schedule`` of
    ``SchedulePoint``): per point its dynamic pressure and numbers."""
    out = []
    for name in names:
        c = CONTROLLERS.default(name)
        for p in getattr(c, "schedule", ()):
            out.append({"controller": name, "dynamic_pressure_pa": p.dynamic_pressure_pa,
                        **dict(zip(c.number_names, p.numbers))})
    return out


def run_robustness(out: Path, base: LoopConfig | None = None,
                   grid: RobustnessGrid = RobustnessGrid(), jobs: int = 1,
                   progress: bool = True, uncertainty_file=None) -> dict:
    """The linear grid, the hybrid runs, the stiffness, and the files (module docstring)."""
    from drake_lvdt.studies import robustness_report

    base = LoopConfig() if base is None else base
    uset = uncertainty.load(uncertainty_file)
    out = Path(out)
    rows = linear_rows(base, grid, uset, jobs, progress)
    names = tuple(dict.fromkeys((stiffness.REFERENCE,) + tuple(grid.controllers)))
    curves = stiffness.curves(base.actuator, names, grid.conditions)
    runs = run_all(hybrid_run, hybrid_configs(base, rows, grid, uset), jobs, progress,
                   desc="hybrid runs", cost=_cost)
    result = {"rows": rows, "hybrid": [{k: v for k, v in r.items() if k != "traces"}
                                       for r in runs],
              "stiffness": curves, "stiffness_ratios": stiffness.ratios(curves),
              "schedules": schedules(grid.controllers),
              "requirements": {"normal": list(NORMAL), "failure_state": list(FAILURE_STATE)},
              "uncertainty_set": [vars(r) for r in uset.ranges],
              "grid": {"conditions": list(grid.conditions), "trims_deg": list(grid.trims_deg),
                       "sensors": list(grid.sensors), "controllers": list(grid.controllers),
                       "optimiser_evaluations": grid.optimiser_evaluations}}
    (out / "robustness.json").write_text(json.dumps(result, indent=1) + "\n")
    robustness_report.write_traces(out / "traces", runs)
    result["figures"] = robustness_report.figures(out, result, runs)
    md = robustness_report.markdown(result)
    (out / "robustness.md").write_text(md)
    (out / "robustness_summary.json").write_text(
        json.dumps(robustness_report.summary(result), indent=1) + "\n")
    result["markdown"] = md
    return result


# --- the command --------------------------------------------------------------------------

#: What the robustness study's grid and uncertainty set set at each of its points.
ROBUSTNESS_GRID_PATHS = ENVELOPE_GRID_PATHS + (
    "first_stage", "actuator.bulk_modulus_psi", "actuator.rated_flow_gpm",
    "actuator.null_pressure_gain_ratio", "actuator.supply_pressure_psi",
    "actuator.coulomb_friction_lbf")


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


class Robustness(Study, name="robustness",
                 help="worst-case margins over flight condition x trim x sensor x uncertainty "
                      "set per controller; hybrid loop at the worst points; dynamic stiffness"):
    """Worst-case margins over envelope x uncertainty set, the hybrid loop at the worst
    points, dynamic stiffness."""

    def add_arguments(self, p) -> None:
        add_grid_study_options(p, "results/robustness",
                               "ground and sizing, trims 0 and 33.2 deg, two sensors, three "
                               "controllers, a short search, one hybrid point each",
                               "the study sets condition, controller, sensor, command and the "
                               "set's parameters")
        p.add_argument("--uncertainty", metavar="FILE", default=None,
                       help="uncertainty set (CSV; default drake_lvdt/studies/uncertainty.csv)")
        p.add_argument("--controllers", metavar="NAMES", default=None,
                       help="comma-separated controllers to study (default: the study's "
                            "list, or the quick grid's with --quick)")

    def run(self, args) -> int:
        from dataclasses import replace

        from drake_lvdt.studies import uncertainty
        from drake_lvdt.studies.robustness_report import per_controller
        from drake_lvdt.validation import check_int_at_least

        refuse_grid_paths(args, "robustness study", ROBUSTNESS_GRID_PATHS)
        base = finish_config(base_config(args), args, [])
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
