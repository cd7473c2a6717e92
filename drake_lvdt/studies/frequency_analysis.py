"""``drake-lvdt analyze``: the whole frequency analysis, in the order an engineer does it.

1. trim the actuator at 0, +-15, +-30 deg and linearise it (poles, DC gain, hydraulic mode);
2. build the sampled-data loop (ideal sensor, acquisition latency + window) and compute the
   margins, crossover, bandwidth and sensitivity peak;
3. show what the friction treatment does to the plant and the margins;
4. run the nonlinear hybrid loop with small sines and fit gain and phase (validation);
5. check the margins against a small step in both models;
6. the dynamic stiffness |H / theta| from DC to 100 Hz, both sensor models
   (``analysis.stiffness``);
7. write ``analysis.json`` (the summary: ideal sensor, 0 deg trim, Coulomb friction
   removed), ``analysis_details.json`` (everything else), ``analysis.md`` and the figures.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from drake_lvdt.actuator.aero import name_of
from drake_lvdt.actuator.kinematics import moment_arm_in
from drake_lvdt.analysis import stiffness
from drake_lvdt.analysis.linearize import (
    TRIM_POINTS_DEG, friction_comparison, linearize_actuator, trim_table)
from drake_lvdt.analysis.sampled_data import (
    SensorModel, acquisition_sensor, build_sampled_loop, frequency_grid, loop_metrics)
from drake_lvdt.config import LoopConfig
from drake_lvdt.control import CONTROLLERS
from drake_lvdt.control.command import StepCommand
from drake_lvdt.loop import simulate
from drake_lvdt.metrics import step_metrics
from drake_lvdt.studies import frequency_analysis_figures as figures
from drake_lvdt.studies.hybrid_frequency_response import (DEFAULT_AMPLITUDE_DEG,
                                                          DEFAULT_FREQUENCIES_HZ,
                                                          VALIDATION_SENSORS, run_validation,
                                                          validation_configs)
from drake_lvdt.studies.options import (add_config_options, base_config, finish_config,
                                        number_list, option_flag, refuse_with_dump_config,
                                        writable_dir)
from drake_lvdt.studies.study import Study
from drake_lvdt.validation import ParameterError

SUMMARY_KEYS = ("gain_margin_db", "phase_margin_deg", "crossover_hz", "bandwidth_hz",
                "sensitivity_peak_db", "hydraulic_natural_hz", "hydraulic_damping")
STEP_AMPLITUDE_DEG = 0.5
STEP_START_S = 0.1


def _finite(v):
    """JSON has no inf/NaN: None instead."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _finite(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_finite(x) for x in v]
    if isinstance(v, np.generic):
        return _finite(v.item())
    return v


def linear_models(base: LoopConfig):
    """Plant at 0 deg (no Coulomb friction) and the two sampled-data loops (the acquisition
    sensor: the configuration's chain, its demodulator's window weights and post filter)."""
    plant = linearize_actuator(base.actuator, 0.0, "none")
    sensors = {"ideal": SensorModel("ideal"),
               "acquisition": acquisition_sensor(base.resolved("acquisition"))}
    loops = {k: build_sampled_loop(plant, base.controller, s) for k, s in sensors.items()}
    return plant, loops


def validation_entries(fits, loops) -> list[dict]:
    """The validation records, linear values from the matching sensor model."""
    out = []
    for fit in fits:
        T = loops[fit.sensor].T(fit.freq_hz)[0]
        lin_phase = math.degrees(math.atan2(T.imag, T.real))
        sim_phase = fit.phase_deg + 360.0 * round((lin_phase - fit.phase_deg) / 360.0)
        out.append({"sensor": fit.sensor, "algorithm": fit.algorithm, "freq_hz": fit.freq_hz,
                    "linear_gain_db": 20 * math.log10(abs(T)), "sim_gain_db": fit.gain_db,
                    "linear_phase_deg": lin_phase, "sim_phase_deg": sim_phase})
    return out


def step_check(base: LoopConfig, loop, amplitude_deg: float = STEP_AMPLITUDE_DEG,
               simulate_too: bool = True):
    """Overshoot of a small step: linear model vs hybrid simulation (ideal sensor)."""
    n = int(round(0.5 / loop.period_s))
    t_lin, y_lin = loop.step_response(amplitude_deg, n)
    out = {"amplitude_deg": amplitude_deg, "linear_stable": loop.is_stable()}
    if loop.is_stable():
        m = step_metrics(t_lin, y_lin, amplitude_deg, 0.0)
        out.update(linear_overshoot_pct=m.overshoot_pct, linear_settling_s=m.settling_time_s)
    sim = None
    if simulate_too:
        cfg = replace(base, acquisition=None,
                      simulation=replace(base.simulation, duration_s=STEP_START_S + 0.6,
                                         log_period_s=1e-3),
                      command=StepCommand(amplitude_deg=amplitude_deg, start_s=STEP_START_S))
        sim = simulate(cfg)
        m = sim.step_metrics()
        late = sim.t > sim.t[-1] - 0.3
        out.update(sim_overshoot_pct=m.overshoot_pct, sim_settling_s=m.settling_time_s,
                   sim_peak_to_peak_late_deg=float(np.ptp(sim.surface_deg[late])),
                   sim_wall_s=sim.wall_s)
    return out, (t_lin, y_lin, sim)


def run_analysis(base: LoopConfig = LoopConfig(), out: Path = Path("results/analysis"),
                 freqs_hz=DEFAULT_FREQUENCIES_HZ, amplitude_deg: float = DEFAULT_AMPLITUDE_DEG,
                 jobs: int = 2, validate: bool = True, progress: bool = True) -> dict:
    """Everything in the module docstring; returns the analysis.json dictionary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    clock = {}
    t0 = time.perf_counter()
    p = base.actuator
    trims = {"none": [s.as_dict() for s in trim_table(p, TRIM_POINTS_DEG, "none")],
             "smoothed": [s.as_dict() for s in trim_table(p, TRIM_POINTS_DEG, "smoothed")]}
    plant, loops = linear_models(base)
    f = frequency_grid(base.control_period_s)
    metrics = {k: loop_metrics(loop, f) for k, loop in loops.items()}
    hyd = next(s for s in trims["none"] if s["surface_deg"] == 0.0)
    # Friction: describing function at the rod velocity of the command amplitude at 1 Hz.
    arm = moment_arm_in(0.0, p.kinematics)
    v_amp = math.radians(amplitude_deg) * arm * 2 * math.pi * 1.0
    plants = friction_comparison(p, 0.0, v_amp)
    friction = {k: _finite(loop_metrics(build_sampled_loop(pl, base.controller, SensorModel("ideal")), f))
                for k, pl in plants.items()}
    clock["linear_s"] = time.perf_counter() - t0

    fits, entries = [], []
    if validate:
        t1 = time.perf_counter()
        cfgs = validation_configs(base, freqs_hz, amplitude_deg, VALIDATION_SENSORS)
        fits = run_validation(cfgs, jobs, progress)
        entries = validation_entries(fits, loops)
        clock["validation_s"] = time.perf_counter() - t1
    curves = [stiffness.curve(loop, {"controller": CONTROLLERS.name_of(base.controller),
                                     "condition": name_of(p.condition) or "custom",
                                     "trim_deg": 0.0, "sensor": key})
              for key, loop in loops.items()]
    t2 = time.perf_counter()
    step, (t_lin, y_lin, step_sim) = step_check(base, loops["ideal"], simulate_too=validate)
    clock["step_check_s"] = time.perf_counter() - t2

    ideal = metrics["ideal"]
    summary = {k: ideal[k] for k in SUMMARY_KEYS[:5]}
    summary.update(hydraulic_natural_hz=hyd["hydraulic_natural_hz"],
                   hydraulic_damping=hyd["hydraulic_damping"], validation=entries)
    summary = _finite(summary)
    (out / "analysis.json").write_text(json.dumps(summary, indent=2) + "\n")

    details = _finite({
        "conditions": {"trim_deg": 0.0, "friction": "none (Coulomb friction removed)",
                       "rod_damping_lbf_s_per_in": p.rod_damping_lbf_s_per_in,
                       "pid": asdict(base.controller), "period_s": base.control_period_s,
                       "controller": CONTROLLERS.name_of(base.controller),
                       "sensor_models": {k: asdict(loops[k].sensor) for k in loops},
                       "validation_amplitude_deg": amplitude_deg,
                       "describing_function_velocity_in_per_s": v_amp},
        "trims": trims,
        "loop_metrics": metrics,
        "friction_treatments": friction,
        "validation_points": [fit.as_dict() for fit in fits],
        "step_check": step,
        "dynamic_stiffness": curves,
        "wall_s": clock,
    })
    (out / "analysis_details.json").write_text(json.dumps(details, indent=2) + "\n")

    fig_dir = out
    figures.plot_open_loop_bode(f, loops, metrics, fig_dir / "bode_open_loop.png")
    figures.plot_nyquist(f, loops, fig_dir / "nyquist.png")
    unstable = [k for k, v in metrics.items() if not v["closed_loop_stable"]]
    figures.plot_closed_loop(f, loops, entries, fig_dir / "bode_closed_loop.png", title=(
        "closed loop: surface command -> surface angle (0 deg trim)" + (
            f"\nlinear loop UNSTABLE ({', '.join(unstable)}): formal response"
            if unstable else "")))
    figures.plot_plant_friction(np.logspace(-1, np.log10(249), 800), {
        "no Coulomb friction (chosen)": plants["none"],
        "smoothed tanh at rest (7500 lbf s/in)": plants["smoothed"],
        f"describing function, V = {v_amp:.2f} in/s": plants["describing_function"]},
        fig_dir / "plant_friction.png")
    figures.plot_step_check(t_lin, y_lin, step_sim, fig_dir / "step_check.png",
                            STEP_AMPLITUDE_DEG)
    stiffness.figure(curves, fig_dir / "dynamic_stiffness.png")
    (out / "analysis.md").write_text(markdown_report(summary, details) + "\n"
                                     + stiffness.markdown(details["dynamic_stiffness"])
                                     + "\nFigure: dynamic_stiffness.png.\n")
    return summary


def _fmt(v, spec=".2f"):
    return "-" if v is None else format(v, spec)


def _pid_gains(params: dict) -> dict:
    """The eq. 3.45 gains inside a controller's parameters (the PID itself, or the one a
    composite controller holds)."""
    if "kp_ma_per_in" in params:
        return params
    for value in params.values():
        if isinstance(value, dict):
            found = _pid_gains(value)
            if found:
                return found
    return {}


def markdown_report(summary: dict, details: dict) -> str:
    """A short human-readable account of analysis.json and analysis_details.json."""
    m = details["loop_metrics"]
    c = details["conditions"]
    pid = _pid_gains(c["pid"])
    lines = ["# Frequency analysis of the position loop", "",
             f"Trim 0 deg, Coulomb friction removed for the linearisation, rod damping "
             f"{c['rod_damping_lbf_s_per_in']:g} lbf s/in, controller "
             f"`{c.get('controller', 'pid')}`, its PID Kp {pid['kp_ma_per_in']:g} "
             f"mA/in, Kd {pid['kd']:g} mA s/in, N {pid['derivative_filter_n']:g} 1/s, "
             f"T = {c['period_s'] * 1e3:g} ms.", "",
             "## Actuator trims (no Coulomb friction)", "",
             "| surface [deg] | rod [in] | trim current [mA] | P1-P2 [psi] | DC gain [in/mA] | "
             "velocity gain [in/s/mA] | hydraulic f_n [Hz] | damping | closed form [Hz] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for s in details["trims"]["none"]:
        lines.append(f"| {s['surface_deg']:+.0f} | {s['rod_in']:+.4f} | {s['trim_current_ma']:+.4f}"
                     f" | {s['load_pressure_psi']:+.0f} | {s['dc_gain_rod_in_per_ma']:.2f} | "
                     f"{s['velocity_gain_in_per_s_per_ma']:.4f} | "
                     f"{_fmt(s['hydraulic_natural_hz'])} | {_fmt(s['hydraulic_damping'], '.4f')} | "
                     f"{s['hydraulic_closed_form_hz']:.2f} |")
    lines += ["", "## Loop margins", "",
              "| sensor model | GM [dB] | PM [deg] | crossover [Hz] | bandwidth [Hz] | "
              "peak |S| [dB] | closed loop stable | least-damped mode |", "|---|---|---|---|---|---|---|---|"]
    rows = [(k, v) for k, v in m.items()] + [
        (f"ideal, friction: {k}", v) for k, v in details["friction_treatments"].items()
        if k != "none"]
    for name, v in rows:
        mode = v["least_damped_closed_loop_modes"][0] if v["least_damped_closed_loop_modes"] else None
        mode_s = "-" if mode is None else f"{mode['freq_hz']:.1f} Hz, zeta {mode['damping']:+.3f}"
        lines.append(f"| {name} | {_fmt(v['gain_margin_db'])} | {_fmt(v['phase_margin_deg'], '.1f')}"
                     f" | {_fmt(v['crossover_hz'])} | {_fmt(v['bandwidth_hz'])} | "
                     f"{_fmt(v['sensitivity_peak_db'])} | {v['closed_loop_stable']} | {mode_s} |")
    for name, v in m.items():
        gc = ", ".join(f"{g['freq_hz']:.2f} Hz (PM {g['phase_margin_deg']:+.1f})"
                       for g in v["gain_crossovers"])
        pc = ", ".join(f"{p['freq_hz']:.2f} Hz (GM {p['gain_margin_db']:+.1f})"
                       for p in v["phase_crossovers"])
        lines.append(f"\n{name}: gain crossovers {gc}; phase crossovers {pc}.")
    if summary["validation"]:
        bw = {"ideal": m["ideal"]["bandwidth_hz"], "acquisition": m["acquisition"]["bandwidth_hz"]}
        lines += ["", "## Validation against the hybrid simulation", "",
                  "| sensor | algorithm | f [Hz] | amplitude [deg] | linear [dB] | sim [dB] | "
                  "linear [deg] | sim [deg] | diff [dB] | diff [deg] | residual rms [deg] | "
                  "max current [mA] |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for e, p in zip(summary["validation"], details["validation_points"]):
            dg = e["sim_gain_db"] - e["linear_gain_db"]
            dp = e["sim_phase_deg"] - e["linear_phase_deg"]
            lines.append(f"| {e['sensor']} | {e['algorithm'] or '-'} | {e['freq_hz']:g} | "
                         f"{p['amplitude_deg']:g} | {e['linear_gain_db']:+.2f} | "
                         f"{e['sim_gain_db']:+.2f} | {e['linear_phase_deg']:+.1f} | "
                         f"{e['sim_phase_deg']:+.1f} | {dg:+.2f} | {dp:+.1f} | "
                         f"{p['residual_rms_deg']:.1e} | {p['max_current_ma']:.2f} |")
        ideal = [e for e in summary["validation"] if e["sensor"] == "ideal"
                 and bw["ideal"] and e["freq_hz"] <= bw["ideal"]]
        ok = all(abs(e["sim_gain_db"] - e["linear_gain_db"]) <= 1.0
                 and abs(e["sim_phase_deg"] - e["linear_phase_deg"]) <= 10.0 for e in ideal)
        lines.append(f"\nIdeal sensor, up to the {_fmt(bw['ideal'])} Hz bandwidth: "
                     f"{'within' if ok else 'NOT within'} 1 dB and 10 deg at every point.")
    s = details["step_check"]
    lines += ["", "## Small step", "",
              f"{s['amplitude_deg']} deg step: linear model "
              + (f"overshoot {s['linear_overshoot_pct']:.2f} %, settling "
                 f"{_fmt(s['linear_settling_s'], '.3f')} s" if s["linear_stable"]
                 else "UNSTABLE (a growing oscillation)")
              + ("" if "sim_overshoot_pct" not in s else
                 f"; hybrid simulation overshoot {s['sim_overshoot_pct']:.2f} %, settling "
                 f"{_fmt(s['sim_settling_s'], '.3f')} s, peak-to-peak over the last 0.3 s "
                 f"{s['sim_peak_to_peak_late_deg']:.4f} deg."), ""]
    return "\n".join(lines) + "\n"


# --- the command --------------------------------------------------------------------------

def _parse_freqs(text: str, period_s: float) -> tuple:
    freqs = number_list("--freqs", text, "Hz", "0.2,1,5")
    nyquist = 0.5 / period_s
    for f in freqs:
        if not 0.0 < f < nyquist:
            raise ParameterError("--freqs", f, f"is outside the valid range (0, {nyquist:g}) Hz "
                                 "(below the Nyquist frequency of the control period)", "Hz")
    return freqs


class Analyze(Study, name="analyze",
              help="linearisation, margins and frequency-response validation of the loop"):
    """Linearisation, sampled-data loop, margins and the hybrid validation."""

    def add_arguments(self, p) -> None:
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
        add_config_options(p)

    def run(self, args) -> int:
        from drake_lvdt.studies.hybrid_frequency_response import DEFAULT_FREQUENCIES_HZ
        from drake_lvdt.config_io import dump_toml
        from drake_lvdt.validation import check_int_at_least, check_range

        refuse_with_dump_config(args, ("out", "jobs", "freqs", "amplitude", "no_validation"))
        paths = []
        if args.rod_damping is not None:
            check_range("--rod-damping", args.rod_damping, 0.0, 1e4, "lbf s/in")
            paths.append(("actuator.rod_damping_lbf_s_per_in", args.rod_damping, "--rod-damping"))
        base = finish_config(base_config(args), args, paths)
        if args.no_validation:
            for name in ("freqs", "amplitude"):
                if getattr(args, name) is not None:
                    raise ParameterError(option_flag(name), getattr(args, name),
                                         "has no effect with --no-validation (it sets the "
                                         "hybrid validation's sines)", None)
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

        summary = run_analysis(base, out, freqs, amplitude, args.jobs,
                               validate=not args.no_validation, progress=True)
        for key in ("gain_margin_db", "phase_margin_deg", "crossover_hz", "bandwidth_hz",
                    "sensitivity_peak_db", "hydraulic_natural_hz", "hydraulic_damping"):
            v = summary[key]
            print(f"{key:>22s}: {'-' if v is None else f'{v:.4g}'}")
        print(f"wrote {out / 'analysis.json'}, {out / 'analysis_details.json'}, "
              f"{out / 'analysis.md'} and the figures in {out}")
        return 0
