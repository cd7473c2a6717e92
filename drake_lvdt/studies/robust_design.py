"""Structured tuning of the robust laws on the sampled-data model over the uncertainty set
(the design method of ``docs/controllers.md``).

The structure is fixed (``control.servo_law``: PID with a low-pass on the error and
conditional integration; pressure feedback -K s(y) HP2 LP1 on the readings, analog or
digital); the tuning chooses its seven numbers x = (Kp, Kd, Ki, K, f_hp, f_lp, f_e) to

    maximise  min( min_{p in P} m(x, p),  min_{1..10 Hz} |H/theta|_x / |H/theta|_pid_tuned / floor )

m the normalised margin of ``robustness.normalised_margin`` (>= 1: GM >= 6 dB, PM >= 45 deg,
disk margin >= 0.5), P the design points: the box's 64 corners (``uncertainty.csv``) at the
conditions ground, approach and sizing, the trims -33.2, 0 and +33.2 deg, the ideal sensor
and the full-wave analog demodulator (the longest sensor delay); the stiffness at the sizing
point, nominal parameters, 0 deg. A max-min over many points is solved by outer
approximation: evaluate every point, run Nelder-Mead (scipy) on the worst ones (the active
set, in log coordinates), evaluate every point again, add the new worst to the active set,
until the active set's optimum holds over all of P. ``robustness`` then checks the result
over the whole grid (every condition, trim, sensor, and a search inside the box).

    python -m drake_lvdt.studies.robust_design [analog|digital] [FLOOR] [OUT.json]
    python -m drake_lvdt.studies.robust_design evaluate [analog|digital]   (the shipped law)
    python -m drake_lvdt.studies.robust_design schedule CONDITION [FLOOR] [OUT.json]
        (a point of ``pid_dpf_scheduled``'s schedule: ``tune_point``)
    python -m drake_lvdt.studies.robust_design between   (the schedule between its points)
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import replace

import numpy as np
from scipy.optimize import minimize

from drake_lvdt.actuator.aero import CONDITIONS
from drake_lvdt.analysis.linearize import linearize_actuator
from drake_lvdt.analysis.sampled_data import (SensorModel, build_sampled_loop,
                                              dynamic_stiffness, frequency_grid)
from drake_lvdt.config import LoopConfig
from drake_lvdt.control import CONTROLLERS
from drake_lvdt.control.servo_law import with_numbers
from drake_lvdt.studies import uncertainty
from drake_lvdt.studies.robustness import (NORMAL, PointEvaluator, normalised_margin)
from drake_lvdt.validation import ParameterError

DESIGN_CONDITIONS = ("ground", "approach", "sizing")
DESIGN_TRIMS_DEG = (-33.2, 0.0, 33.2)
DESIGN_SENSORS = ("ideal", "acquisition:full_wave")
STIFFNESS_HZ = (1.0, 2.0, 3.5, 5.0, 7.0, 10.0)
#: x's names and bounds (log coordinates are searched; a point outside is refused).
VARIABLES = (("kp_ma_per_in", 20.0, 200.0), ("kd", 1e-4, 0.6), ("ki", 1.0, 600.0),
             ("gain_ma_per_kpsi", 0.1, 20.0), ("highpass_hz", 0.5, 60.0),
             ("lowpass_hz", 15.0, 2000.0), ("error_lowpass_hz", 5.0, 240.0))


#: The schedule points' least Ki [mA/(in s)], just under ``TUNED``'s 112 (which holds the 30 deg
#: step's steady error at sizing to 0.001 %; a point tuned without it, Ki 25, left 0.065 %).
KI_MIN = 100.0


def law_of(kind: str, x, variables=VARIABLES) -> object:
    """The controller of ``kind`` (``analog``: ``pid_dpf_analog``, ``digital``:
    ``pid_dpf_digital``) with the seven numbers x (within ``variables``' bounds)."""
    for (name, lo, hi), v in zip(variables, x):
        if not lo <= v <= hi:
            raise ParameterError(name, v, f"is outside the design range {lo:g} to {hi:g}")
    base = CONTROLLERS.default({"analog": "pid_dpf_analog", "digital": "pid_dpf_digital"}[kind])
    return with_numbers(base, {v[0]: float(value) for v, value in zip(VARIABLES, x)})


def x_of(controller) -> list[float]:
    """The seven numbers of a structured DPF law (the inverse of ``law_of``)."""
    pid, pr = controller.position.pid, controller.pressure
    return [pid.kp_ma_per_in, pid.kd, pid.ki, pr.gain_ma_per_psi * 1e3, pr.highpass_hz,
            pr.lowpass_hz, controller.position.error_lowpass_hz]


class Design:
    """The design points and the stiffness reference, evaluated for any x."""

    def __init__(self, base: LoopConfig | None = None, uset=None, points: int = 700,
                 conditions: tuple = DESIGN_CONDITIONS, stiffness_condition: str = "sizing"):
        base = LoopConfig() if base is None else base
        self.uset = uncertainty.load() if uset is None else uset
        freqs = frequency_grid(base.control_period_s, points=points)
        self.evaluators = {(c, t): PointEvaluator(base, c, t, freqs)
                           for c in conditions for t in DESIGN_TRIMS_DEG}
        corners = self.uset.corners(self.uset.linear_names())
        self.points = [(c, t, s, p) for (c, t) in self.evaluators for s in DESIGN_SENSORS
                       for p in corners]
        if isinstance(stiffness_condition, str):
            stiffness_condition = CONDITIONS[stiffness_condition]
        self.nominal = linearize_actuator(replace(base.actuator, condition=stiffness_condition),
                                          0.0)
        self.reference = self.stiffness(CONTROLLERS.default("pid_tuned"))

    def stiffness(self, controller) -> np.ndarray:
        loop = build_sampled_loop(self.nominal, controller, SensorModel("ideal"))
        return dynamic_stiffness(loop, STIFFNESS_HZ)

    def margin(self, controller, k: int) -> float:
        c, t, s, p = self.points[k]
        return normalised_margin(self.evaluators[(c, t)].margins(controller, s, p), NORMAL)

    def stiffness_ratio(self, controller) -> float:
        return float(np.min(self.stiffness(controller) / self.reference))


def tune(kind: str = "analog", floor: float = 0.8, start=None, rounds: int = 6,
         active: int = 30, iterations: int = 300, design: Design | None = None,
         progress: bool = True, variables=VARIABLES) -> dict:
    """The outer-approximation max-min of the module docstring. Returns the tuned x, the
    controller, its worst design point, margin and stiffness ratio, and the history."""
    d = Design() if design is None else design
    x = np.log(x_of(CONTROLLERS.default(f"pid_dpf_{kind}")) if start is None else start)

    def evaluate_all(x):
        c = law_of(kind, np.exp(x), variables)
        return c, np.array([d.margin(c, k) for k in range(len(d.points))])

    def objective(x, idx):
        try:
            c = law_of(kind, np.exp(x), variables)
        except ParameterError:
            return 10.0
        worst = min(d.margin(c, k) for k in idx)
        return -min(worst, d.stiffness_ratio(c) / floor)

    c, m = evaluate_all(x)
    idx = list(np.argsort(m)[:active])
    history = []
    for round_ in range(rounds):
        res = minimize(objective, x, args=(idx,), method="Nelder-Mead",
                       options={"maxiter": iterations, "xatol": 1e-3, "fatol": 1e-4,
                                "adaptive": True})
        x = res.x
        c, m = evaluate_all(x)
        ratio = d.stiffness_ratio(c)
        worst = int(np.argmin(m))
        history.append({"round": round_, "x": np.exp(x).tolist(), "active_objective":
                        float(-res.fun), "min_margin": float(m[worst]),
                        "stiffness_ratio": ratio})
        if progress:
            print(f"round {round_}: min normalised margin {m[worst]:.3f} at "
                  f"{d.points[worst][:3]}, stiffness ratio {ratio:.3f}", flush=True)
        if min(m[worst], ratio / floor) >= -res.fun - 2e-3:
            break
        idx = sorted(set(idx) | set(np.argsort(m)[:10].tolist()))
    c, m = evaluate_all(x)
    worst = int(np.argmin(m))
    return {"kind": kind, "floor": floor, "x": dict(zip((v[0] for v in VARIABLES),
                                                        np.exp(x).tolist())),
            "min_margin": float(m[worst]), "worst_point": {
                "condition": d.points[worst][0], "trim_deg": d.points[worst][1],
                "sensor": d.points[worst][2], "point": d.points[worst][3]},
            "stiffness_ratio": d.stiffness_ratio(c), "design_points": len(d.points),
            "history": history}


def tune_point(condition: str, floor: float = 0.8, active: int = 15, iterations: int = 200,
               **kw) -> dict:
    """One point of ``pid_dpf_scheduled``'s schedule: the analog law tuned by ``tune`` from
    ``TUNED`` on ``condition``'s design points alone (its 64 corners x 3 trims x 2 sensors:
    384), the stiffness ratio to ``pid_tuned`` at that condition; a smaller active set and
    fewer iterations per round than the 1152-point design (a third of the points). Ki is kept
    at or above ``KI_MIN``: neither the margins nor the 1-10 Hz stiffness see it, the steady
    error under the hinge load within the 30 deg step's 2 s does (``robustness``)."""
    variables = tuple((n, KI_MIN, hi) if n == "ki" else (n, lo, hi)
                      for n, lo, hi in VARIABLES)
    d = Design(conditions=(condition,), stiffness_condition=condition)
    return dict(tune("analog", floor, active=active, iterations=iterations, design=d,
                     variables=variables, **kw),
                condition=condition,
                dynamic_pressure_pa=CONDITIONS[condition].q_pa)


def between(airspeed_m_s: float = 250.0) -> list[dict]:
    """``pid_dpf_scheduled`` at q midway between each two adjacent points of its schedule, at
    ``airspeed_m_s`` (the envelope's highest, sizing's: for a given q the least aerodynamic
    damping, rho V = 2 q / V), on the design points there: the interpolation where the
    robustness grid has no condition."""
    from drake_lvdt.actuator.aero import FlightCondition
    c = CONTROLLERS.default("pid_dpf_scheduled")
    q = [p.dynamic_pressure_pa for p in c.schedule]
    out = []
    for lo, hi in zip(q, q[1:]):
        condition = FlightCondition(airspeed_m_s=airspeed_m_s,
                                    dynamic_pressure_pa=0.5 * (lo + hi))
        d = Design(conditions=(condition,), stiffness_condition=condition)
        m = np.array([d.margin(c, k) for k in range(len(d.points))])
        worst = int(np.argmin(m))
        out.append({"dynamic_pressure_pa": condition.q_pa, "airspeed_m_s": airspeed_m_s,
                    "between_pa": [lo, hi], "min_margin": float(m[worst]),
                    "worst_point": {"trim_deg": d.points[worst][1],
                                    "sensor": d.points[worst][2],
                                    "point": d.points[worst][3]},
                    "design_points": len(d.points)})
    return out


def evaluate(kind: str = "analog", design: Design | None = None) -> dict:
    """The shipped law of ``kind`` on the design points: its smallest normalised margin,
    where, and its stiffness ratio."""
    d = Design() if design is None else design
    c = CONTROLLERS.default(f"pid_dpf_{kind}")
    m = np.array([d.margin(c, k) for k in range(len(d.points))])
    worst = int(np.argmin(m))
    return {"kind": kind, "x": dict(zip((v[0] for v in VARIABLES), x_of(c))),
            "min_margin": float(m[worst]), "worst_point": {
                "condition": d.points[worst][0], "trim_deg": d.points[worst][1],
                "sensor": d.points[worst][2], "point": d.points[worst][3]},
            "stiffness_ratio": d.stiffness_ratio(c), "design_points": len(d.points)}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "schedule":
        floor = float(argv[2]) if len(argv) > 2 else 0.8
        return _emit(tune_point(argv[1], floor), argv[3] if len(argv) > 3 else None)
    if argv and argv[0] == "between":
        print(json.dumps(between(), indent=1))
        return 0
    if argv and argv[0] == "evaluate":
        print(json.dumps(evaluate(argv[1] if len(argv) > 1 else "analog"), indent=1))
        return 0
    kind = argv[0] if argv else "analog"
    floor = float(argv[1]) if len(argv) > 1 else 0.8
    return _emit(tune(kind, floor), argv[2] if len(argv) > 2 else None)


def _emit(result: dict, path) -> int:
    text = json.dumps(result, indent=1)
    if path is not None:
        with open(path, "w") as f:
            f.write(text + "\n")
    print(text)
    return 0 if math.isfinite(result["min_margin"]) else 1


if __name__ == "__main__":
    sys.exit(main())
