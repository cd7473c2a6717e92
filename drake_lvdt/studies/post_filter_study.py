"""``drake-lvdt post-filter``: the post-demodulation filter's delay against the loop's phase
margin and the noise left in it.

For each filter (none; Butterworth and Bessel, second order, cutoffs 50, 80, 125 and 200 Hz):
its group delay at 1 Hz; the sampled-data loop's gain and phase margins (the base's flight
condition, 0 deg, the acquisition sensor with that filter) for the dissertation's PID and the
pressure-feedback controller; and hybrid runs of the base loop (default: the 30 deg step with
0.238 Vrms of the chapter-4 text reading's noise, the dissertation's PID), one per seed
(``seeds`` independent seeds, 8 by default), with the settling time and, over the last 0.3 s,
the standard deviation of the sensor's own error (measured minus true rod position) and of
the surface angle. A standard deviation is the square root of the mean of the seeds'
variances with its 95 % t interval (``numerics.sampling.seed_std_interval``: each seed one
independent value, whatever the filter's memory within the tail); a mean, its 95 % t interval
over the seeds.

The base configuration comes from ``--config`` / ``--set`` (``default_base``); the post filter
and the seed are the study's, and a base that sets them is refused.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from drake_lvdt.analysis.linearize import linearize_actuator
from drake_lvdt.analysis.sampled_data import acquisition_sensor, build_sampled_loop, loop_metrics
from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import configure, update
from drake_lvdt.control import CONTROLLERS
from drake_lvdt.demod.post_filter import (BesselPostFilter, ButterworthPostFilter, NoPostFilter,
                                          POST_FILTERS, low_frequency_delay_s)
from drake_lvdt.numerics.sampling import disjoint, mean_interval, seed_std_interval
from drake_lvdt.runner import run_all
from drake_lvdt.studies.options import add_config_options, seeded_study_start
from drake_lvdt.studies.study import Study
from drake_lvdt.studies.study_base import check_base
from drake_lvdt.validation import check_int_at_least

CUTOFFS_HZ = (50.0, 80.0, 125.0, 200.0)
NOISE_VRMS = 0.238
TAIL_S = 0.3
SEEDS = 8
COMMAND = "post-filter"
SWEEPS = {"acquisition.post_filter": "the study runs every filter",
          "simulation.seed": "the study runs its own seeds (--seeds)"}


def default_base() -> LoopConfig:
    """The loop with 0.238 Vrms of the text reading's noise (Fig. 4.14: one source into both
    channel nodes)."""
    return configure(acquisition__noise__rms_v=NOISE_VRMS,
                     acquisition__noise__injection="node_current",
                     acquisition__noise__channels="common")


def check_study_base(base: LoopConfig) -> None:
    """Refuse a base without the acquisition chain, or one that sets a filter or a seed."""
    check_base(base, default_base(), COMMAND, reads=tuple(LoopConfig.__dataclass_fields__),
               sweeps=SWEEPS)


def filters() -> list:
    return [NoPostFilter()] + [kind(cutoff_hz=c) for kind in (ButterworthPostFilter,
                                                              BesselPostFilter)
                               for c in CUTOFFS_HZ]


def _label(p) -> str:
    name = POST_FILTERS.name_of(p)
    return name if isinstance(p, NoPostFilter) else f"{name} {p.cutoff_hz:g} Hz"


def _config(base: LoopConfig, p, seed: int = 0) -> LoopConfig:
    return update(base, {"acquisition.post_filter": p, "simulation.seed": seed})


def hybrid_point(item) -> dict:
    from drake_lvdt.loop import simulate

    base, p, seed = item
    r = simulate(_config(base, p, seed))
    tail = r.t >= r.t[-1] - TAIL_S
    m = r.step_metrics()
    err = r.measured_rod_in[tail] - r.rod_in[tail]
    return {"seed": seed, "settling_time_s": m.settling_time_s,
            "overshoot_pct": m.overshoot_pct, "sensor_error_var_in2": float(np.var(err)),
            "sensor_error_mean_in": float(np.mean(err)),
            "surface_var_deg2": float(np.var(r.surface_deg[tail]))}


def _summary(runs: list[dict]) -> dict:
    """The seeds' runs of one filter: means and standard deviations with their intervals."""
    settled = [r["settling_time_s"] for r in runs if r["settling_time_s"] is not None]
    sensor = seed_std_interval([r["sensor_error_var_in2"] for r in runs])
    surface = seed_std_interval([r["surface_var_deg2"] for r in runs])
    bias = mean_interval([r["sensor_error_mean_in"] for r in runs])
    over = mean_interval([r["overshoot_pct"] for r in runs])
    settle = mean_interval(settled) if settled else None
    return {"seeds": len(runs), "settled_runs": len(settled),
            "settling_time_s": None if settle is None else settle["mean"],
            "settling_time_s_ci95": None if settle is None else settle["ci"],
            "overshoot_pct": over["mean"], "overshoot_pct_ci95": over["ci"],
            "sensor_error_std_in": sensor["std"], "sensor_error_std_in_ci95": sensor["ci"],
            "sensor_error_mean_in": bias["mean"], "sensor_error_mean_in_ci95": bias["ci"],
            "surface_std_deg": surface["std"], "surface_std_deg_ci95": surface["ci"]}


def run_post_filter_study(out: Path, jobs: int = 1, progress: bool = True,
                          base: LoopConfig | None = None, seeds: int = SEEDS) -> dict:
    """Every filter about ``base`` (default ``default_base()``); writes post_filter.json and
    post_filter.md."""
    base = default_base() if base is None else base
    check_study_base(base)
    check_int_at_least("seeds", seeds, 2)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plant = linearize_actuator(base.actuator, 0.0)
    items = [(base, p, s) for p in filters() for s in range(seeds)]
    hybrid = run_all(hybrid_point, items, jobs, progress, desc="post-filter runs")
    rows = []
    for i, p in enumerate(filters()):
        sensor = acquisition_sensor(_config(base, p).acquisition)
        row = {"filter": _label(p),
               "delay_ms": 1e3 * low_frequency_delay_s(p, base.acquisition.frame_period_s)}
        for controller in ("pid", "pid_dpf"):
            m = loop_metrics(build_sampled_loop(plant, CONTROLLERS.default(controller), sensor))
            row[f"{controller}_gain_margin_db"] = m["gain_margin_db"]
            row[f"{controller}_phase_margin_deg"] = m["phase_margin_deg"]
        row.update(_summary(hybrid[i * seeds:(i + 1) * seeds]))
        rows.append(row)
    (out / "post_filter.json").write_text(json.dumps({"rows": rows, "seeds": seeds},
                                                     indent=1) + "\n")
    md = markdown(rows, base, seeds)
    (out / "post_filter.md").write_text(md)
    return {"rows": rows, "markdown": md}


def _ci(v, ci, spec: str) -> str:
    if v is None:
        return "-"
    return format(v, spec) + ("" if ci is None else
                              f" [{format(ci[0], spec)}, {format(ci[1], spec)}]")


def findings(rows: list[dict]) -> list[str]:
    """The sensor-noise comparisons with the unfiltered loop that the intervals support."""
    none = rows[0]
    out = []
    for r in rows[1:]:
        if disjoint([r["sensor_error_std_in_ci95"], none["sensor_error_std_in_ci95"]]):
            cut = 1.0 - r["sensor_error_std_in"] / none["sensor_error_std_in"]
            out.append(f"{r['filter']} changes the sensor's noise by {-100 * cut:+.0f} % "
                       "(disjoint intervals).")
        if disjoint([r["surface_std_deg_ci95"], none["surface_std_deg_ci95"]]):
            out.append(f"{r['filter']} changes the surface's jitter (disjoint intervals).")
    return out or ["No filter's noise figures differ from the unfiltered loop's beyond their "
                   "intervals."]


def _condition(base: LoopConfig) -> str:
    from drake_lvdt.actuator.aero import CONDITIONS

    c = base.actuator.condition
    names = [n for n, v in CONDITIONS.items() if v == c]
    return names[0] if names else f"{c.airspeed_m_s:g} m/s at {c.altitude_m:g} m"


def markdown(rows: list[dict], base: LoopConfig, seeds: int) -> str:
    noise = base.acquisition.noise
    lines = ["# Post-demodulation filter: delay, margins, residual noise", "",
             f"Flight condition {_condition(base)}, 0 deg, acquisition sensor; hybrid: the "
             f"base loop ({noise.rms_v:g} Vrms, "
             f"{noise.injection}, {noise.channels}), {seeds} seeds per filter, statistics over "
             f"the last {TAIL_S:g} s; [95 % intervals over the seeds].", "",
             "| filter | delay at 1 Hz [ms] | PID GM [dB] | PID PM [deg] | DPF GM [dB] | "
             "DPF PM [deg] | settling [s] | sensor error sd [in] | surface sd [deg] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['filter']} | {r['delay_ms']:.2f} | {r['pid_gain_margin_db']:.2f} | "
                     f"{r['pid_phase_margin_deg']:.1f} | {r['pid_dpf_gain_margin_db']:.2f} | "
                     f"{r['pid_dpf_phase_margin_deg']:.1f} | "
                     f"{_ci(r['settling_time_s'], r['settling_time_s_ci95'], '.3f')} | "
                     f"{_ci(r['sensor_error_std_in'], r['sensor_error_std_in_ci95'], '.2e')} | "
                     f"{_ci(r['surface_std_deg'], r['surface_std_deg_ci95'], '.4f')} |")
    lines += ["", "What the intervals support:", ""] + [f"- {s}" for s in findings(rows)]
    return "\n".join(lines) + "\n"


# --- the command --------------------------------------------------------------------------

class PostFilter(Study, name="post-filter",
                 help="the post-demodulation filter: delay, margins and residual noise per "
                      "filter and cutoff"):
    """The post-demodulation filter's delay, margins and residual noise."""

    def add_arguments(self, p) -> None:
        p.add_argument("--out", default="results/post_filter", help="output folder")
        p.add_argument("--jobs", type=int, default=2, help="parallel processes")
        p.add_argument("--seeds", type=int, default=8,
                       help="independent hybrid runs per filter (>= 2)")
        add_config_options(p)

    def run(self, args) -> int:
        base, out = seeded_study_start(args, default_base(), check_study_base)
        if out is None:
            return 0                                  # --dump-config
        res = run_post_filter_study(out, args.jobs, base=base, seeds=args.seeds)
        print(res["markdown"])
        print(f"wrote {out / 'post_filter.json'} and {out / 'post_filter.md'}")
        return 0
