"""``drake-lvdt thresholds``: the cross-channel thresholds from the healthy spread.

Two healthy channels on one rod disagree by d = x_a - x_b. The threshold of a pair of
demodulators (i on channel a, j on channel b) is the sum of four bounds, each from the model
(the real chain in open loop, ``open_loop``, with the rod held or driven):

Every channel is rigged (``redundancy.redundancy_config.rigging_of``): at installation, at room
temperature, without injected noise, its reading at the two ends of the +-30 deg command
travel calibrates its offset and gain; what is left is the nonlinearity, the temperature
drift and the noise.

* **design** B_nom: the largest |d| of two nominal chains without noise, with the rod held
  over the travel (``positions_in``) and driven over it at the actuator's no-load rate
  (rated flow / piston area): the demodulators' own static curves and delays;
* **tolerances** B_tol: the parts of each channel drawn from the tolerance table
  (``tolerance.model``, every row that applies to the hardware, its nominal the hardware's
  own value, the two channels' parts independent: separate sensors and excitations, the
  widest case), both at one temperature drawn over the range; at each position the change
  of d from the design's is fitted with a normal law (a sum of some thirty small independent
  contributions) and bounded at |mean| + z_s sd, z_s for a two-sided exceedance
  ``static_exceedance`` per installation (sd at its 95 % upper confidence limit,
  chi-square);
* **noise bias** B_bias: the largest change of the mean of d that the series noise brings
  (rectify-and-average and peak detection read high under noise), nominal parts, at each of
  ``noise_levels_vrms``;
* **noise** z_n sd_n: sd_n of d per frame at the highest noise level (independent noise per
  channel: separate harnesses); z_n such that ``confirm_frames`` consecutive exceedances
  happen less than ``false_alarms_per_hour`` times per flight hour:
  F p^n_eff <= lambda, p = 2 Q(z_n), F the frames per hour, n_eff the confirmation count
  divided by (1 + rho) / (1 - rho) for the measured lag-one correlation rho of d.

The bounds add linearly (conservative: they are not all at their extremes at once). The
table (``redundancy/thresholds.json``) keeps every term beside the threshold, and the
settings. The healthy closed-loop campaign (``drake-lvdt faults``) checks the result.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import chi2, norm

from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import configure
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.redundancy.redundancy_config import channel_seed, own_adcs, rigged, rigging_of
from drake_lvdt.redundancy.thresholds import TABLE, pair_key
from drake_lvdt.runner import run_all
from drake_lvdt.sensor import TRANSIENT_FILTERS
from drake_lvdt.studies.options import writable_dir
from drake_lvdt.studies.study import Study
from drake_lvdt.tolerance.model import (ROOM_C, TEMPERATURE_RANGE_C, apply, check_rows,
                                        draw_sample, load_tolerances, nominal_config)
from drake_lvdt.validation import (ParameterError, check_int_at_least, check_open_range,
                                   check_positive)

#: The demodulators the table covers (the carrier estimators the monitors can watch).
ALGORITHMS = ("oversampling_averaging", "synchronous", "tracking_loop", "peak_detector")


def hardware() -> dict:
    """{filter name: base LoopConfig}: the default chain (simplified filter) and the
    protected interface of the fault catalogue (complete filter, matched converter, bias
    network, ``studies.fault_catalogue.protected_config``)."""
    from drake_lvdt.studies.fault_catalogue import protected_config

    return {"simplified": configure(), "complete": protected_config(True, noise_vrms=0.0)}


@dataclass(frozen=True)
class Derivation:
    """What ``drake-lvdt thresholds`` derives (module docstring for each term)."""

    samples: int = 200
    seed: int = 0
    noise_levels_vrms: tuple = (0.06, 0.12, 0.238)
    noise_frames: int = 200
    confirm_frames: int = 4
    false_alarms_per_hour: float = 1e-7
    static_exceedance: float = 1e-4
    temperature_range_c: tuple = TEMPERATURE_RANGE_C
    algorithms: tuple = ALGORITHMS

    def __post_init__(self):
        check_int_at_least("--samples", self.samples, 3)
        check_int_at_least("--seed", self.seed, 0)
        check_int_at_least("--noise-frames", self.noise_frames, 10)
        check_int_at_least("confirm_frames", self.confirm_frames, 1)
        check_open_range("false_alarms_per_hour", self.false_alarms_per_hour, 0.0, 1.0)
        check_open_range("static_exceedance", self.static_exceedance, 0.0, 1.0)
        for v in self.noise_levels_vrms:
            check_positive("noise level", v, "Vrms")
        for name in self.algorithms:
            DEMODULATORS[name]


def positions_in(cfg: LoopConfig) -> tuple:
    """The rod positions [in] the spread is measured at: mid stroke, and half and all of
    the rod travel of a +-30 deg command, both ways."""
    from drake_lvdt.actuator.kinematics import rod_in_from_surface_deg

    full = float(rod_in_from_surface_deg(30.0, cfg.actuator.kinematics))
    return (-full, -0.5 * full, 0.0, 0.5 * full, full)


def tolerance_rows(cfg: LoopConfig) -> tuple:
    """The tolerance table's rows that apply to ``cfg``'s hardware (``apply`` varies each
    about ``cfg``'s own value; the table's nominals are the default chain's)."""
    rows = []
    for r in load_tolerances():
        if r.demod_fields:
            continue
        try:
            check_rows([r], cfg)
        except ParameterError:
            continue                   # a part this hardware does not have
        rows.append(r)
    return tuple(rows)


def _estimators(names) -> dict:
    return {n: DEMODULATORS.default(n) for n in names}


def _errors(acq, positions, frames: int, seeds, names) -> dict:
    """{name: errors [in] (positions, frames)} of the chain ``acq`` at rest."""
    from drake_lvdt.open_loop import estimates_at_rest

    est = estimates_at_rest(acq, positions, frames, seeds, _estimators(names))
    return {n: est[n] - np.asarray(positions)[:, None] for n in names}


def _own_adcs(acq, channel: int):
    return dataclasses.replace(acq, adc=own_adcs(acq.adc, channel))


def _rigs(acq, positions, names) -> dict:
    """{name: rigging} of the chain ``acq`` (no noise) by each demodulator, at the ends of
    ``positions``."""
    ends = (positions[0], positions[-1])
    e = _errors(acq, ends, 2, [0, 0], names)
    return {n: rigging_of(np.asarray(ends) + v.mean(axis=1), ends) for n, v in e.items()}


def _rig_errors(errors, positions, rig) -> np.ndarray:
    """Errors [in] (positions, ...) of a channel after its rigging."""
    x = np.asarray(positions)[:, None] + np.atleast_2d(np.asarray(errors).T).T
    return rigged(x, rig) - np.asarray(positions)[:, None]


def sample_task(task: dict) -> dict:
    """One pair of channels with their own parts, each rigged with its parts at room
    temperature: each demodulator's static error at each position at the sample's
    temperature (no noise, the mean of two frames), channel a then b."""
    nominal, rows, positions = task["nominal"], task["rows"], task["positions"]
    out = {"sample": task["sample"], "temperature_c": task["temperature_c"]}
    for label, channel, key in (("a", 1, task["parts_a"]), ("b", 2, task["parts_b"])):
        u, w = draw_sample(rows, key)
        at_room = _own_adcs(apply(nominal, rows, u, w, ROOM_C).acquisition, channel)
        rigs = _rigs(at_room, positions, task["names"])
        acq = _own_adcs(apply(nominal, rows, u, w, task["temperature_c"]).acquisition, channel)
        e = _errors(acq, positions, 2, [0] * len(positions), task["names"])
        out[label] = {n: _rig_errors(v.mean(axis=1), positions, rigs[n])[:, 0].tolist()
                      for n, v in e.items()}
    return out


def noise_task(task: dict) -> dict:
    """Two nominal channels (own ADC INL tables, own seeds, rigged without noise) at one
    noise level (0: the design's static errors): each demodulator's error per frame at each
    position, channel a then b."""
    base = task["nominal"].acquisition
    acq = dataclasses.replace(base, noise=dataclasses.replace(base.noise, rms_v=task["rms_v"]))
    out = {"rms_v": task["rms_v"]}
    positions = task["positions"]
    for label, channel in (("a", 1), ("b", 2)):
        rigs = _rigs(_own_adcs(base, channel), positions, task["names"])
        seeds = [channel_seed(task["seed"] + p, channel) for p in range(len(positions))]
        e = _errors(_own_adcs(acq, channel), positions, task["frames"], seeds, task["names"])
        out[label] = {n: _rig_errors(v, positions, rigs[n]).tolist() for n, v in e.items()}
    return out


def ramp_task(task: dict) -> dict:
    """A nominal chain without noise, the rod driven over the travel and back at the
    no-load rate: each demodulator's error per frame against the rod at the window's
    middle (``open_loop.chain_codes``)."""
    from pydrake.trajectories import PiecewisePolynomial

    from drake_lvdt.demod.frame import demodulate_frames
    from drake_lvdt.open_loop import chain_codes, window_times

    cfg = task["nominal"]
    acq = cfg.acquisition
    full = max(task["positions"])
    rate = cfg.actuator.rated_flow_in3_per_s / cfg.actuator.piston_area_in2
    leg = 2.0 * full / rate
    times = [0.0, 0.05, 0.05 + leg, 0.1 + leg, 0.1 + 2 * leg, 0.15 + 2 * leg]
    rods = [-full, -full, full, full, -full, -full]
    path = PiecewisePolynomial.FirstOrderHold(times, np.array([rods]))
    frames = int(times[-1] / acq.frame_period_s)
    codes, read = chain_codes(acq, path, frames, seed=0)
    mid = np.array([window_times(acq, t).mean() for t in read])
    truth = np.array([path.value(t)[0, 0] for t in mid])
    spec = acq.frame_spec()
    rigs = _rigs(acq, task["positions"], task["names"])
    out = {"rate_in_per_s": rate}
    for n, p in _estimators(task["names"]).items():
        x = demodulate_frames(codes, spec, p, acq.frame_period_s, -full)
        out[n] = (rigged(x, rigs[n]) - truth).tolist()
    return out


def _pairs(names):
    return list(itertools.combinations_with_replacement(names, 2))


def _z_noise(d: Derivation, rho: float, frame_s: float) -> tuple:
    per_hour = 3600.0 / frame_s
    n_eff = d.confirm_frames * ((1 - rho) / (1 + rho) if rho > 0 else 1.0)
    n_eff = max(1.0, n_eff)
    p = (d.false_alarms_per_hour / per_hour) ** (1.0 / n_eff)
    return float(norm.isf(0.5 * min(p, 1.0))), n_eff


def _lag1(series: np.ndarray) -> float:
    x = series - series.mean(axis=-1, keepdims=True)
    num = np.sum(x[..., 1:] * x[..., :-1])
    den = np.sum(x * x)
    return float(num / den) if den > 0 else 0.0


def pair_terms(d: Derivation, i: str, j: str, samples, noise, ramp, positions,
               frame_s: float) -> dict:
    """The terms and the threshold of the pair (i on channel a, j on channel b)."""
    a_nom = np.array(noise["nominal"]["a"][i])          # (positions,) without noise
    b_nom = np.array(noise["nominal"]["b"][j])
    design = a_nom - b_nom
    ramp_d = np.abs(np.array(ramp[i]) - np.array(ramp[j]))
    b_nom_in = float(max(np.max(np.abs(design)), np.max(ramp_d[5:])))  # after start-up
    dev = np.array([np.array(s["a"][i]) - np.array(s["b"][j]) - design for s in samples])
    m = dev.shape[0]
    z_s = float(norm.isf(0.5 * d.static_exceedance))
    sd_upper = dev.std(axis=0, ddof=1) * math.sqrt((m - 1) / chi2.ppf(0.05, m - 1))
    tol = np.abs(dev.mean(axis=0)) + z_s * sd_upper
    bias, sd, rho = 0.0, 0.0, 0.0
    top = max(noise["levels"], key=lambda r: r["rms_v"])
    for level in noise["levels"]:
        diff = np.array(level["a"][i]) - np.array(level["b"][j])     # (positions, frames)
        bias = max(bias, float(np.max(np.abs(diff.mean(axis=1) - design))))
        if level is top:
            sd = float(np.max(diff.std(axis=1, ddof=1)))
            rho = _lag1(diff)
    z_n, n_eff = _z_noise(d, rho, frame_s)
    terms = dict(design_in=b_nom_in, tolerance_in=float(np.max(tol)),
                 tolerance_position_in=float(positions[int(np.argmax(tol))]),
                 tolerance_sd_in=float(np.max(dev.std(axis=0, ddof=1))),
                 tolerance_max_seen_in=float(np.max(np.abs(dev))), noise_bias_in=bias,
                 noise_sd_in=sd, noise_lag1=rho, z_noise=z_n, confirm_frames_effective=n_eff,
                 z_static=z_s, samples=m)
    terms["threshold_in"] = (terms["design_in"] + terms["tolerance_in"]
                             + terms["noise_bias_in"] + z_n * sd)
    return terms


def derive(d: Derivation = Derivation(), jobs: int = 2, progress: bool = True,
           filters=None) -> dict:
    """The table (``redundancy/thresholds.json``'s content) for every filter of
    :func:`hardware` (or ``filters``) and every pair of ``d.algorithms``."""
    check_int_at_least("--jobs", jobs, 1)
    out = {"settings": {**dataclasses.asdict(d), "derivation": "studies.redundancy_thresholds"},
           "pairs": {}, "hardware": {}}
    for flt, base in hardware().items():
        if filters is not None and flt not in filters:
            continue
        rows = tolerance_rows(base)
        nominal = nominal_config(base, rows)
        positions = positions_in(base)
        lo, hi = d.temperature_range_c
        tasks = []
        for k in range(d.samples):
            temp, pa, pb = np.random.SeedSequence(d.seed, spawn_key=(k,)).spawn(3)
            tasks.append(dict(sample=k, nominal=nominal, rows=rows, parts_a=pa, parts_b=pb,
                              temperature_c=float(np.random.default_rng(temp).uniform(lo, hi)),
                              positions=positions, names=d.algorithms))
        samples = run_all(sample_task, tasks, jobs, progress, f"{flt}: tolerance pairs")
        common = dict(nominal=nominal, positions=positions, names=d.algorithms,
                      frames=d.noise_frames, seed=d.seed)
        levels = run_all(noise_task, [dict(common, rms_v=v) for v in d.noise_levels_vrms],
                         jobs, progress, f"{flt}: noise")
        clean = noise_task(dict(common, rms_v=0.0, frames=2))
        nominal_static = {lab: {n: np.mean(v, axis=1).tolist() for n, v in clean[lab].items()}
                          for lab in ("a", "b")}
        ramp = ramp_task(dict(common))
        noise = {"nominal": nominal_static, "levels": levels}
        frame_s = nominal.acquisition.frame_period_s
        for i, j in _pairs(d.algorithms):
            out["pairs"][pair_key(flt, i, j)] = pair_terms(d, i, j, samples, noise, ramp,
                                                           positions, frame_s)
        out["hardware"][flt] = dict(filter=TRANSIENT_FILTERS.name_of(
            base.acquisition.transient_filter), rows=[r.path for r in rows],
            positions_in=list(positions), rate_in_per_s=ramp["rate_in_per_s"])
    return out


def write_table(table: dict, out_dir) -> tuple:
    """``thresholds.json`` and ``thresholds.md`` in ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / TABLE.name
    path.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
    md = out / "thresholds.md"
    md.write_text(format_table(table) + "\n")
    return path, md


def format_table(table: dict) -> str:
    s = table["settings"]
    lines = [f"Cross-channel thresholds: {s['samples']} tolerance pairs over "
             f"{s['temperature_range_c'][0]:g}..{s['temperature_range_c'][1]:g} degC, static "
             f"exceedance {s['static_exceedance']:g} per installation, noise "
             f"{', '.join(f'{v:g}' for v in s['noise_levels_vrms'])} Vrms "
             f"({s['noise_frames']} frames per position), {s['false_alarms_per_hour']:g} false "
             f"alarms per flight hour with {s['confirm_frames']} frames' confirmation.", "",
             "| filter:pair | design [in] | tolerances [in] | noise bias [in] | noise sd [in] "
             "| lag-1 | z_noise | threshold [in] |", "|---|---|---|---|---|---|---|---|"]
    for key, t in sorted(table["pairs"].items()):
        lines.append(f"| {key} | {t['design_in']:.4f} | {t['tolerance_in']:.4f} | "
                     f"{t['noise_bias_in']:.4f} | {t['noise_sd_in']:.4f} | "
                     f"{t['noise_lag1']:+.2f} | {t['z_noise']:.2f} | {t['threshold_in']:.4f} |")
    return "\n".join(lines)


# --- the command --------------------------------------------------------------------------

class Thresholds(Study, name="thresholds",
                 help="cross-channel thresholds of the redundant sensing from the healthy "
                      "spread (tolerances, noise, rate)"):
    """The cross-channel thresholds of the redundant sensing, from the healthy spread."""

    def add_arguments(self, p) -> None:
        p.add_argument("--out", default="results/thresholds",
                       help="output folder (drake_lvdt/redundancy: the table the loop reads)")
        p.add_argument("--samples", type=int, default=200, help="tolerance pairs per filter")
        p.add_argument("--noise-frames", type=int, default=200,
                       help="frames per position and noise level")
        p.add_argument("--seed", type=int, default=0, help="seed of the tolerance draws")
        p.add_argument("--jobs", type=int, default=2, help="parallel processes")

    def run(self, args) -> int:
        from drake_lvdt.validation import check_int_at_least

        study = Derivation(samples=args.samples, seed=args.seed, noise_frames=args.noise_frames)
        check_int_at_least("--jobs", args.jobs, 1)
        out = writable_dir("--out", args.out)
        table = derive(study, jobs=args.jobs, progress=True)
        path, md = write_table(table, out)
        print(format_table(table))
        print(f"wrote {path} and {md} (the loop reads drake_lvdt/redundancy/thresholds.json)")
        return 0
