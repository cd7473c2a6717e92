"""``drake-lvdt montecarlo``: the error budget of the chain over tolerances and temperature.

The parts vary as the tolerance table says (``tolerance.model``); the demodulator's constants
stay those of the nominal design. Each sample is one set of parts at one temperature, and is
evaluated for every demodulator asked for (the same parts for all: their differences are not
sampling noise):

* ``open`` loop: the real chain (``open_loop.static_codes``: front end, filter, range
  converter, both ADCs, the configuration's noise; the digital demodulators read the same
  codes, an analog one its own chain's) with the rod held at
  ``OPEN_LOOP_POSITIONS_IN``; the error is the mean estimate over ``OPEN_LOOP_FRAMES``
  frames minus the true rod, % of full scale (the stroke); the sample's error is the
  largest over the positions (signed);
* ``closed`` loop: the 2 s, 30 deg step of ``reproduce`` (``loop.simulate``); the error is
  the steady-state error of the surface, % of the command (Tables 4.5-4.11's measure).

Three methods on the same model, side by side:

* ``mc``: ``samples`` random part sets (each from ``SeedSequence(seed, spawn_key=(i,))``:
  its parts, its temperature if a range is given, and its noise seed);
* ``rss``: sensitivities by central differences at +-1 tolerance of each row (and +-1 of
  each temperature coefficient's tolerance) about the nominal, at each temperature (the
  given one, or the range's ends and 25 degC), with the same noise seed (common random
  numbers); sigma = sqrt(sum (s_j sigma_j)^2), the bound |e0| + 3 sigma;
* ``wc``: the same sensitivities give, per demodulator, the corner that pushes the error
  up (every row at +-1 in the sensitivity's direction) and the one that pushes it down;
  both corners are simulated. They share the sensitivities' noise seed, so the bound adds
  a noise allowance (``noise_allowance``, from the nominal parts with ``NOISE_SEEDS``
  other seeds): the noise is not a tolerance, but every part set sees it.

In open loop ``rss`` and ``wc`` linearise the error at each position on its own
(``metric_keys``: the largest over the positions is not smooth where the position holding
it changes) and report the position with the largest bound.

The share of each row in the spread: standardised regression of the Monte Carlo errors on
the drawn deviations (``mc``), (s_j sigma_j)^2 / sigma^2 (``rss``), |s_j| / sum |s| (``wc``).
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import binomtest, norm

from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import dump_toml, update
from drake_lvdt.dask_runner import check_scheduler, dask_client, run_samples
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.open_loop import estimates_at_rest, saturation_warning
from drake_lvdt.studies.options import (add_config_options, add_dask_options, base_config,
                                        check_dask_options, finish_config, number_list,
                                        refuse_with_dump_config)
from drake_lvdt.studies.study import Study as StudyCommand
from drake_lvdt.tolerance.ageing import aged_rows, load_ageing
from drake_lvdt.tolerance.model import (ROOM_C, TEMPERATURE_RANGE_C, apply,
                                        demodulator_parts, draw_sample, load_tolerances,
                                        nominal_config, nominals, overridden, with_parts)
from drake_lvdt.validation import (ParameterError, check_choice, check_int_at_least,
                                   check_range)

METHODS = ("mc", "rss", "wc")
LOOPS = ("open", "closed")
OPEN_LOOP_POSITIONS_IN = (-4.0, -2.0, 0.0, 2.0, 4.0)
OPEN_LOOP_FRAMES = 4
LIMIT_PCT = 1.0
#: The noise of the study's base loop [Vrms]: Table 4.10/4.11's second level.
DEFAULT_NOISE_RMS_V = 0.238


@dataclass(frozen=True)
class Study:
    """What one ``montecarlo`` run evaluates (checked before any simulation)."""

    method: str = "mc"
    samples: int = 100
    seed: int = 0
    loop: str = "open"
    algorithms: tuple = ()
    temperature_c: float | None = None           # one temperature, or
    temperature_range_c: tuple = TEMPERATURE_RANGE_C   # drawn uniformly (mc) / ends (rss, wc)
    base: LoopConfig = LoopConfig()
    rows: tuple = ()
    age_hours: float = 0.0          # end of life: ``rows`` aged (tolerance.ageing), and
    new_part_rows: tuple = ()       # the same rows new

    def __post_init__(self):
        if self.base.acquisition is None:
            raise ParameterError("acquisition", "none", "is invalid for the tolerance study: "
                                 "it varies the acquisition chain's parts, so it needs the "
                                 "chain (drop acquisition=none)", None)
        check_choice("--method", self.method, METHODS)
        check_choice("--loop", self.loop, LOOPS)
        check_int_at_least("--samples", self.samples, 1)
        check_int_at_least("--seed", self.seed, 0)
        for name in self.algorithms:
            DEMODULATORS[name]
        if not self.algorithms:
            raise ParameterError("--algorithm", self.algorithms, "is empty")
        if self.temperature_c is not None:
            check_range("--temperature-c", self.temperature_c, -273.0, 300.0, "degC")
        lo, hi = self.temperature_range_c
        check_range("--temperature-range low", lo, -273.0, 300.0, "degC")
        check_range("--temperature-range high", hi, lo, 300.0, "degC")
        if not self.rows:
            raise ParameterError("--tolerances", self.rows, "is invalid: no rows")

    @property
    def temperatures_c(self) -> tuple:
        """The temperatures of the sensitivity methods."""
        if self.temperature_c is not None:
            return (float(self.temperature_c),)
        lo, hi = self.temperature_range_c
        return tuple(sorted({float(lo), ROOM_C, float(hi)})) if lo <= ROOM_C <= hi else (
            float(lo), float(hi))

    def settings(self) -> dict:
        """What a resumed run must share with the first one."""
        return {"method": self.method, "seed": self.seed, "loop": self.loop,
                "algorithms": list(self.algorithms), "temperature_c": self.temperature_c,
                "temperature_range_c": list(self.temperature_range_c),
                "base": dump_toml(self.base), "age_hours": self.age_hours,
                "rows": [[r.path, r.nominal, r.tolerance, r.kind, r.distribution, r.tc_per_k,
                          r.tc_tolerance_per_k, r.t_ref_c] for r in self.rows]}


# --------------------------------------------------------------------------- evaluation

def _params(cfg, name, parts=None):
    """Demodulator ``name``'s parameters: ``cfg``'s if it is that demodulator, else the
    defaults, with the sample's ``parts`` (``tolerance.model.demodulator_parts``)."""
    demod = cfg.acquisition.demod
    own = demod if isinstance(demod, DEMODULATORS[name]) else DEMODULATORS.default(name)
    return with_parts(own, parts or {})


def open_loop_errors_pct(cfg: LoopConfig, algorithms, seed: int, parts=None) -> dict:
    """{name: [error % FS at each of OPEN_LOOP_POSITIONS_IN]} of the chain ``cfg``
    (``open_loop.estimates_at_rest``, position k with seed + k); ``parts``: the sample's
    values of the rows into the demodulator."""
    acq = cfg.acquisition
    est = estimates_at_rest(acq, OPEN_LOOP_POSITIONS_IN, OPEN_LOOP_FRAMES,
                            [seed + k for k in range(len(OPEN_LOOP_POSITIONS_IN))],
                            {n: _params(cfg, n, parts) for n in algorithms})
    return {n: [100.0 * (float(np.mean(e)) - x) / acq.lvdt.stroke_in
                for e, x in zip(est[n], OPEN_LOOP_POSITIONS_IN)] for n in algorithms}


def closed_loop_errors_pct(cfg: LoopConfig, algorithms, seed: int, parts=None) -> dict:
    """{name: (steady-state error % of the command, sensor error % FS)} of the 2 s step
    (``parts`` as ``open_loop_errors_pct``)."""
    from drake_lvdt.loop import simulate

    out = {}
    for name in algorithms:
        run = update(cfg, {"acquisition.demod": _params(cfg, name, parts),
                           "simulation.seed": seed})
        m = simulate(run).step_metrics("tail_mean")
        out[name] = (m.final_error_pct,
                     100.0 * m.sensor_error_mean_in / cfg.acquisition.lvdt.stroke_in)
    return out


def _worst(values) -> float:
    values = [v for v in values if math.isfinite(v)]
    return max(values, key=abs) if values else math.nan


def evaluate(task: dict) -> dict:
    """One table row: the task's parts, temperature and seed, every metric, and its cost
    (``wall_s`` and the process's CPU ``process_time_s``; the imports come before the timed
    part, so a worker's first row does not carry them)."""
    import drake_lvdt.loop  # noqa: F401  (closed loop's modules, imported before timing)

    study, nominal = task["study"], task["nominal"]
    start, cpu = time.perf_counter(), time.process_time()
    row = {"sample": task["sample"], "label": task["label"],
           "temperature_c": task["temperature_c"], "seed": task["seed"], "error": ""}
    for r, x0, u, w in zip(study.rows, nominals(study.rows, nominal), task["u"], task["w"]):
        row[r.path] = r.value(u, w, task["temperature_c"], nominal=x0)
        row[f"u:{r.path}"], row[f"w:{r.path}"] = float(u), float(w)
    names = task["algorithms"]
    for name in study.algorithms:       # every row has every column (NaN: not evaluated)
        row[f"error_pct:{name}"] = math.nan
        if study.loop == "open":
            row.update({f"error_pct:{name}@{x:+g}in": math.nan
                        for x in OPEN_LOOP_POSITIONS_IN})
        else:
            row[f"sensor_error_pct:{name}"] = math.nan
    try:
        cfg = apply(nominal, study.rows, task["u"], task["w"], task["temperature_c"])
        parts = demodulator_parts(study.rows, task["u"], task["w"], task["temperature_c"])
        if study.loop == "open":
            for name, errs in open_loop_errors_pct(cfg, names, task["seed"], parts).items():
                row[f"error_pct:{name}"] = _worst(errs)
                for x, e in zip(OPEN_LOOP_POSITIONS_IN, errs):
                    row[f"error_pct:{name}@{x:+g}in"] = e
        else:
            for name, (e, s) in closed_loop_errors_pct(cfg, names, task["seed"],
                                                       parts).items():
                row[f"error_pct:{name}"] = e
                row[f"sensor_error_pct:{name}"] = s
    except ParameterError as err:       # an invalid combination of parts: kept, not fatal
        row["error"] = str(err)
    row["wall_s"] = time.perf_counter() - start
    row["process_time_s"] = time.process_time() - cpu
    return row


# ------------------------------------------------------------------------------- tasks

def _seed_of(ss: np.random.SeedSequence) -> int:
    return int(ss.generate_state(1)[0] & 0x7FFFFFFF)


def mc_tasks(study: Study):
    """The Monte Carlo samples, one at a time (a generator: a large study never holds its
    task list)."""
    lo, hi = study.temperature_range_c
    for i in range(study.samples):
        parts, temp, noise = np.random.SeedSequence(study.seed, spawn_key=(i,)).spawn(3)
        u, w = draw_sample(study.rows, parts)
        t = (study.temperature_c if study.temperature_c is not None
             else float(np.random.default_rng(temp).uniform(lo, hi)))
        yield dict(sample=i, label="mc", u=list(u), w=list(w), temperature_c=t,
                   seed=_seed_of(noise), algorithms=list(study.algorithms))


def sensitivity_tasks(study: Study) -> list[dict]:
    """The nominal and the +-1 perturbation of each row (and each coefficient's tolerance
    away from its reference temperature) at each temperature; one noise seed for all."""
    n = len(study.rows)
    tasks = []

    def add(label, t, u, w):
        tasks.append(dict(sample=len(tasks), label=label, u=u, w=w, temperature_c=t,
                          seed=study.seed, algorithms=list(study.algorithms)))

    for t in study.temperatures_c:
        add(f"nominal@{t:g}", t, [0.0] * n, [0.0] * n)
        for j, r in enumerate(study.rows):
            for sign in (1.0, -1.0):
                if r.tolerance > 0.0:
                    u = [0.0] * n
                    u[j] = sign
                    add(f"u{sign:+.0f}:{r.path}@{t:g}", t, u, [0.0] * n)
                if r.tc_tolerance_per_k > 0.0 and t != r.t_ref_c:
                    w = [0.0] * n
                    w[j] = sign
                    add(f"w{sign:+.0f}:{r.path}@{t:g}", t, [0.0] * n, w)
    return tasks


def metric_keys(study: Study, name: str) -> list:
    """[(column, rod position [in] or None)]: what is linearised. The open loop's sample
    error is the largest over the positions, not smooth where the largest changes, so each
    position's error is linearised on its own; the closed loop has one error."""
    if study.loop == "open":
        return [(f"error_pct:{name}@{x:+g}in", x) for x in OPEN_LOOP_POSITIONS_IN]
    return [(f"error_pct:{name}", None)]


def sensitivities(rows, study: Study) -> dict:
    """{(name, T, column): {"e0", "su": [per row], "sw": [per row]}} from the sensitivity
    rows: the change of each error (``metric_keys``) per unit u (or w), central
    differences."""
    by_label = {r["label"]: r for r in rows}
    out = {}
    for t in study.temperatures_c:
        for name in study.algorithms:
            for key, _ in metric_keys(study, name):
                e0 = by_label[f"nominal@{t:g}"][key]
                su, sw = [], []
                for r in study.rows:
                    for kind, acc in (("u", su), ("w", sw)):
                        plus = by_label.get(f"{kind}+1:{r.path}@{t:g}")
                        minus = by_label.get(f"{kind}-1:{r.path}@{t:g}")
                        acc.append(0.0 if plus is None else 0.5 * (plus[key] - minus[key]))
                out[(name, t, key)] = {"e0": e0, "su": su, "sw": sw}
    return out


#: Samples per regression coefficient before the contributors' shares are reported (a rule
#: of thumb for a standardised regression's coefficients to settle: 10 per parameter).
SAMPLES_PER_PARAMETER = 10
#: Samples before an |error| p99.7 is reported: the fewest n with 0.997^n <= 0.05, so that
#: the largest of n samples bounds the 99.7th percentile with 95 % confidence
#: (nonparametric, Wilks); below it the report gives the largest |error| instead.
P99_7_SAMPLES = math.ceil(math.log(0.05) / math.log(0.997))

#: Noise seeds of the worst case's noise allowance (``noise_tasks``) and its width in their
#: standard deviations: 1,000 normal draws pass 4 sigma with probability 6 %.
NOISE_SEEDS = 30
NOISE_SIGMAS = 4.0


def noise_tasks(study: Study, first: int) -> list[dict]:
    """The nominal parts at each temperature with ``NOISE_SEEDS`` other noise seeds: the
    spread the noise adds to every part set, which the corners (one seed, as the
    sensitivities) do not see."""
    n = len(study.rows)
    return [dict(sample=first + i * NOISE_SEEDS + k - 1, label=f"noise{k}@{t:g}",
                 u=[0.0] * n, w=[0.0] * n, temperature_c=t, seed=study.seed + k,
                 algorithms=list(study.algorithms))
            for i, t in enumerate(study.temperatures_c) for k in range(1, NOISE_SEEDS + 1)]


def noise_allowance(by_label: dict, key: str, t: float, e0: float) -> float:
    """How far the noise moves an error from its value with the study's seed ``e0``: the
    offset of the other seeds' mean plus ``NOISE_SIGMAS`` of their standard deviation."""
    e = np.array([by_label[f"noise{k}@{t:g}"][key] for k in range(1, NOISE_SEEDS + 1)])
    e = e[np.isfinite(e)]
    return float(abs(e.mean() - e0) + NOISE_SIGMAS * e.std(ddof=1)) if e.size > 1 else 0.0


def corner_tasks(study: Study, sens: dict, first: int) -> list[dict]:
    """Per demodulator, temperature and linearised error, the two corners the
    sensitivities point to."""
    tasks = []
    for (name, t, key), s in sens.items():
        for sign, label in ((1.0, "up"), (-1.0, "down")):
            tasks.append(dict(
                sample=first + len(tasks), label=f"corner_{label}:{key}@{t:g}",
                u=[sign * float(np.sign(v)) for v in s["su"]],
                w=[sign * float(np.sign(v)) for v in s["sw"]],
                temperature_c=t, seed=study.seed, algorithms=[name]))
    return tasks


# ------------------------------------------------------------------------------ summary

def within_probability(errors, limit_pct: float = LIMIT_PCT):
    """(p, (lo, hi)) of |error| <= limit: the fraction and its exact (Clopper-Pearson) 95 %
    interval."""
    e = np.asarray(errors, dtype=float)
    k, n = int(np.sum(np.abs(e) <= limit_pct)), int(e.size)
    ci = binomtest(k, n).proportion_ci(0.95, method="exact")
    return k / n, (float(ci.low), float(ci.high))


def regression_shares(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Share of the variance of y explained by each column of x (standardised linear
    regression coefficients squared, normalised to 1)."""
    xs = (x - x.mean(axis=0)) / np.where(x.std(axis=0) > 0, x.std(axis=0), 1.0)
    design = np.column_stack([np.ones(len(y)), xs])
    beta = np.linalg.lstsq(design, y, rcond=None)[0][1:]
    shares = beta ** 2
    return shares / shares.sum() if shares.sum() > 0 else shares


def over_range(temperatures, values, lo: float, hi: float) -> tuple[float, float]:
    """(mean, variance) over T uniform in [lo, hi] of the polynomial through the points
    (temperatures, values), of degree one less than their number (a quadratic through the
    three temperatures of a range), integrated exactly."""
    x = (np.asarray(temperatures, dtype=float) - ROOM_C) / 100.0   # centred and scaled
    poly = np.polyfit(x, np.asarray(values, dtype=float), x.size - 1)
    a, b = (lo - ROOM_C) / 100.0, (hi - ROOM_C) / 100.0
    if b == a:
        return float(np.polyval(poly, a)), 0.0

    def average(q):
        integral = np.polyint(q)
        return float((np.polyval(integral, b) - np.polyval(integral, a)) / (b - a))

    mean = average(poly)
    return mean, max(average(np.polymul(poly, poly)) - mean ** 2, 0.0)


def rss_of(s: dict, rows) -> float:
    """sigma of the error from the sensitivities (u and w, each with its own sigma)."""
    var = sum((su * r.sigma_u) ** 2 + (sw / math.sqrt(3.0)) ** 2
              for su, sw, r in zip(s["su"], s["sw"], rows))
    return math.sqrt(var)


def summarise(study: Study, rows: list[dict]) -> dict:
    """``summary.json``'s content."""
    good = [r for r in rows if not r["error"]]
    per, shares_all = {}, []
    paths = [r.path for r in study.rows]
    # the shares' regression: a coefficient per part and the temperature (and a constant),
    # estimated from at least SAMPLES_PER_PARAMETER samples per coefficient
    contributor_samples = (SAMPLES_PER_PARAMETER * (len(paths) + 1) if study.method == "mc"
                           else 0)
    if study.method == "mc":
        for name in study.algorithms:
            e = np.array([r[f"error_pct:{name}"] for r in good
                          if math.isfinite(r[f"error_pct:{name}"])])
            if e.size == 0:
                continue
            p, ci = within_probability(e)
            cols = [f"u:{p_}" for p_ in paths] + ["temperature_c"]
            x = np.array([[r[c] for c in cols] for r in good
                          if math.isfinite(r[f"error_pct:{name}"])])
            shares = regression_shares(x, e) if e.size >= contributor_samples \
                else np.zeros(len(cols))
            shares_all.append(shares)
            per[name] = {"p_within_1pct": p, "p_within_1pct_ci95": list(ci),
                         "error_pct_p99_7": float(np.quantile(np.abs(e), 0.997))
                         if e.size >= P99_7_SAMPLES else None,
                         "error_pct_max_abs": float(np.max(np.abs(e))),
                         "error_pct_mean": float(e.mean()), "error_pct_std": float(e.std(ddof=1))
                         if e.size > 1 else None, "samples": int(e.size),
                         "top_contributors": _top(paths + ["temperature"], shares)}
            if study.loop == "closed":      # how much of the loop's error is the sensor's
                sensor = np.array([r[f"sensor_error_pct:{name}"] for r in good
                                   if math.isfinite(r[f"error_pct:{name}"])])
                per[name]["sensor_error_pct_fs_mean"] = float(np.mean(sensor))
                per[name]["sensor_error_pct_fs_std"] = float(np.std(sensor, ddof=1)) \
                    if sensor.size > 1 else None
        names = paths + ["temperature"]
    else:
        sens = sensitivities(rows, study)
        by_label = {r["label"]: r for r in rows}
        for name in study.algorithms:
            worst = None
            for t in study.temperatures_c:
                worst_t = None
                for key, position in metric_keys(study, name):
                    entry = _linearised(study, sens[(name, t, key)], by_label, key, t)
                    entry["position_in"] = position
                    if worst_t is None or entry["error_pct_p99_7"] > worst_t["error_pct_p99_7"]:
                        worst_t = entry
                if worst is None or worst_t["error_pct_p99_7"] > worst["error_pct_p99_7"]:
                    worst = worst_t
                per.setdefault(name, {"by_temperature": []})["by_temperature"].append(
                    {k: v for k, v in worst_t.items() if k != "shares"})
            shares_all.append(worst["shares"])
            per[name].update({k: v for k, v in worst.items() if k != "shares"},
                             top_contributors=_top(paths, worst["shares"]))
            if study.temperature_c is None and len(study.temperatures_c) > 1:
                per[name]["over_temperature_range"] = [
                    {"position_in": position,
                     "error_pct_std": _std_over_range(study, sens, name, key)}
                    for key, position in metric_keys(study, name)]
        names = paths
    mean_shares = np.mean(shares_all, axis=0) if shares_all else np.zeros(len(names))
    return {"method": study.method, "loop": study.loop, "samples": len(rows),
            "failed_samples": len(rows) - len(good), "limit_pct": LIMIT_PCT,
            "error_unit": "% of full scale (stroke)" if study.loop == "open"
            else "% of the command (steady state)",
            "per_algorithm": per, "top_contributors": _top(names, mean_shares),
            "contributor_min_samples": contributor_samples,
            **({"end_of_life": end_of_life_summary(study, rows)} if study.age_hours else {})}


def _std_over_range(study: Study, sens: dict, name: str, key: str) -> float:
    """The sd of an error with the temperature uniform over the study's range, as a Monte
    Carlo draws it: the mean of the RSS variance sigma^2(T) plus the variance of the
    nominal e0(T) (``over_range``). The noise is not in it (one seed, as the
    sensitivities)."""
    ts = study.temperatures_c
    var, _ = over_range(ts, [rss_of(sens[(name, t, key)], study.rows) ** 2 for t in ts],
                        *study.temperature_range_c)
    _, spread = over_range(ts, [sens[(name, t, key)]["e0"] for t in ts],
                           *study.temperature_range_c)
    return math.sqrt(max(var, 0.0) + spread)


def _linearised(study: Study, s: dict, by_label: dict, key: str, t: float) -> dict:
    """The rss or wc entry of one linearised error (``metric_keys``) at temperature t."""
    sigma = rss_of(s, study.rows)
    e0 = s["e0"]
    contrib = np.array([(su * r.sigma_u) ** 2 + (sw / math.sqrt(3.0)) ** 2
                        for su, sw, r in zip(s["su"], s["sw"], study.rows)])
    linear = np.array([abs(su) + abs(sw) for su, sw in zip(s["su"], s["sw"])])
    entry = {"temperature_c": t, "error_pct_nominal": e0, "error_pct_std": sigma}
    if study.method == "rss":
        p = float(norm.cdf((LIMIT_PCT - e0) / sigma) - norm.cdf((-LIMIT_PCT - e0) / sigma)) \
            if sigma > 0 else float(abs(e0) <= LIMIT_PCT)
        entry.update(p_within_1pct=p, p_within_1pct_ci95=None,
                     error_pct_p99_7=abs(e0) + 3.0 * sigma, error_pct_mean=e0,
                     shares=contrib / max(contrib.sum(), 1e-300))
    else:
        up = by_label[f"corner_up:{key}@{t:g}"][key]
        down = by_label[f"corner_down:{key}@{t:g}"][key]
        allowance = noise_allowance(by_label, key, t, e0)
        bound = max(abs(up), abs(down)) + allowance
        entry.update(corner_up_pct=up, corner_down_pct=down, noise_allowance_pct=allowance,
                     linear_bound_pct=abs(e0) + float(linear.sum()) + allowance,
                     p_within_1pct=float(bound <= LIMIT_PCT), p_within_1pct_ci95=None,
                     error_pct_p99_7=bound, error_pct_mean=e0,
                     shares=linear / max(linear.sum(), 1e-300))
    return entry


def _top(names, shares, n: int = 10) -> list:
    order = np.argsort(-np.asarray(shares))[:n]
    return [[names[i], float(shares[i])] for i in order if shares[i] > 0]


# ------------------------------------------------------------------------------ running

def _check_resume(out: Path, study: Study, write: bool = True) -> None:
    """Refuse a folder that holds a run with other settings; with ``write``, record this
    run's settings (``run.json``) if it holds none yet."""
    path = out / "run.json"
    settings = study.settings()
    if path.is_file():
        try:
            old = json.loads(path.read_text())
        except (OSError, ValueError):
            raise ParameterError("--out", str(out), "holds a run.json that cannot be read: "
                                 "choose another folder, or remove it to start anew",
                                 None) from None
        changed = sorted(k for k in settings if old.get(k) != settings[k])
        if changed:
            raise ParameterError("--out", str(out), "holds a run with other settings ("
                                 + ", ".join(changed) + "): choose another folder to start a "
                                 "new study, or the same settings to resume", None)
    elif write:
        path.write_text(json.dumps(settings, indent=1))


def evaluations(study: Study) -> int:
    """How many chain evaluations (tasks) the study makes: the samples (``mc``), the
    sensitivities (``rss``), and the worst case's noise seeds and corners (``wc``)."""
    if study.method == "mc":
        return study.samples
    n = len(sensitivity_tasks(study))
    if study.method == "wc":
        n += len(study.temperatures_c) * NOISE_SEEDS
        n += 2 * len(study.temperatures_c) * sum(len(metric_keys(study, name))
                                                 for name in study.algorithms)
    return n


def run_study(study: Study, out_dir, scheduler=None, workers=None, progress=True) -> dict:
    """Run (or resume) ``study`` into ``out_dir``: samples.parquet, summary.json, report.md
    and the figures. Returns the summary with ``computed`` and ``wall_s``. Nothing is
    written before the rows are checked and the cluster answers; interrupted, it raises
    ``Interrupted`` after writing the finished samples (the same call resumes)."""
    check_scheduler(scheduler)
    out = Path(out_dir)
    nominal = nominal_config(study.base, study.rows)     # refuses a bad row up front
    _check_resume(out, study, write=False)
    start = time.perf_counter()
    extra = {"study": study, "nominal": nominal}
    with dask_client(scheduler, workers) as client:
        out.mkdir(parents=True, exist_ok=True)
        _check_resume(out, study)
        if study.method == "mc":
            tasks, total = mc_tasks(study), study.samples
        else:
            tasks = sensitivity_tasks(study)
            if study.method == "wc":
                tasks += noise_tasks(study, len(tasks))
            total = len(tasks)
        rows, computed = run_samples(evaluate, (dict(t, **extra) for t in tasks), out,
                                     progress=progress, desc=f"{study.method} samples",
                                     total=total, client=client, scheduler=scheduler)
        if study.method == "wc":
            corners = corner_tasks(study, sensitivities(rows, study), total)
            rows, more = run_samples(evaluate, [dict(t, **extra) for t in corners], out,
                                     progress=progress, desc="wc corners", client=client,
                                     scheduler=scheduler)
            computed += more
    summary = summarise(study, rows)
    summary.update(computed=computed, wall_s=time.perf_counter() - start,
                   algorithms=list(study.algorithms),
                   varied_about_configuration=overridden(study.rows, study.base),
                   temperature=study.temperature_c if study.temperature_c is not None
                   else list(study.temperature_range_c))
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    from drake_lvdt.studies.montecarlo_report import write_report
    write_report(study, rows, summary, out)
    return summary


def default_base() -> LoopConfig:
    """The study's base loop when none is given: ``LoopConfig()`` with the noise at
    ``DEFAULT_NOISE_RMS_V`` (the command line applies ``--config`` and ``--set`` on top)."""
    return update(LoopConfig(), {"acquisition.noise.rms_v": DEFAULT_NOISE_RMS_V})


def make_study(method="mc", samples=100, seed=0, loop="open", algorithms=None,
               temperature_c=None, temperature_range_c=None, tolerances=None, base=None,
               noise_rms_v=None, age_hours=0.0, ageing=None) -> Study:
    """A checked ``Study``: the base loop (default ``default_base()``; its noise, or
    ``noise_rms_v`` where given), the tolerance table (default
    ``tolerance/tolerances.csv``), aged ``age_hours`` by the ageing table ``ageing``
    (default ``tolerance/ageing.csv``; ``tolerance.ageing``)."""
    base = default_base() if base is None else base
    if noise_rms_v is not None:
        if base.acquisition is None:
            raise ParameterError("--noise-vrms", noise_rms_v, "has no effect without the "
                                 "acquisition chain", "Vrms")
        base = update(base, {"acquisition.noise.rms_v": noise_rms_v})
    new = load_tolerances(tolerances)
    rows = aged_rows(new, age_hours, load_ageing(ageing)) if age_hours else new
    study = Study(method=method, samples=samples, seed=seed, loop=loop,
                  algorithms=tuple(algorithms or DEMODULATORS.names()),
                  temperature_c=temperature_c,
                  temperature_range_c=tuple(temperature_range_c or TEMPERATURE_RANGE_C),
                  base=base, rows=rows, age_hours=float(age_hours),
                  new_part_rows=new if age_hours else ())
    nominal_config(base, rows)
    return study


# --- the command --------------------------------------------------------------------------

def _temperature_range(text):
    values = number_list("--temperature-range", text, "degC", "-55,125")
    if len(values) != 2 or values[0] > values[1]:
        raise ParameterError("--temperature-range", text, "is invalid: give LO,HI in degC "
                             "with LO <= HI, e.g. -55,125", None)
    return values


#: The largest Monte Carlo: its table (some 100 columns a sample) stays within a few GB.
MAX_SAMPLES = 1_000_000


class Montecarlo(StudyCommand, name="montecarlo",
                 help="tolerance and temperature stack-up: Monte Carlo, RSS or worst case, on "
                      "Dask"):
    """Tolerance and temperature stack-up (Monte Carlo, RSS or worst case) on Dask."""

    def add_arguments(self, p) -> None:
        p.add_argument("--samples", type=int, default=None,
                       help=f"Monte Carlo samples, 1 to {MAX_SAMPLES:,} (--method mc only; "
                            "default 100)")
        p.add_argument("--method", choices=("mc", "rss", "wc"), default="mc",
                       help="Monte Carlo, root-sum-square of sensitivities, or worst case")
        p.add_argument("--out", default="results/montecarlo",
                       help="output folder (a run into the same folder resumes)")
        add_dask_options(p)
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
        add_config_options(p, temperature=False)

    def run(self, args) -> int:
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
        check_dask_options(args)
        noise = ([("acquisition.noise.rms_v", args.noise_vrms, "--noise-vrms")]
                 if args.noise_vrms is not None else [])
        base = finish_config(base_config(args, default_base()), args, noise)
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


# --- the stack-up at end of life beside the new parts ----------------------------------------

def end_of_life_summary(study, rows) -> dict:
    """The ``end_of_life`` entry of a montecarlo summary of an aged study: per demodulator,
    the bound of the new parts beside that of the aged ones, from the same sensitivities
    (``rss``: |e0| + 3 sigma; ``wc``: the linear bound |e0| + sum |s|; each the worst over
    the temperatures and positions). A sensitivity is per unit of a row's tolerance, so the
    new part's is the aged one's times new tolerance / aged tolerance. A Monte Carlo draws
    the aged parts only: its new-part figures are the same run without ``--age-hours``.

    Parameters
    ----------
    study : Study
        The aged study (``studies.montecarlo.Study`` with ``age_hours`` > 0).
    rows : list of dict
        The study's result rows.
    """
    widened = [{"path": a.path, "new_tolerance": n.tolerance, "end_of_life_tolerance":
                a.tolerance, "new_nominal": n.nominal, "end_of_life_nominal": a.nominal}
               for n, a in zip(study.new_part_rows, study.rows)
               if (n.tolerance, n.nominal) != (a.tolerance, a.nominal)]
    out = {"age_hours": study.age_hours, "method": study.method, "aged_rows": widened,
           "per_algorithm": {}}
    if study.method == "mc":
        return out
    scale = [n.tolerance / a.tolerance if a.tolerance > 0 else 0.0
             for n, a in zip(study.new_part_rows, study.rows)]
    sens = sensitivities(rows, study)
    for name in study.algorithms:
        new = old = -math.inf
        for t in study.temperatures_c:
            for key, _ in metric_keys(study, name):
                s = sens[(name, t, key)]
                s_new = dict(s, su=[v * k for v, k in zip(s["su"], scale)])
                if study.method == "rss":
                    b_new = abs(s["e0"]) + 3.0 * rss_of(s_new, study.new_part_rows)
                    b_old = abs(s["e0"]) + 3.0 * rss_of(s, study.rows)
                else:
                    b_new = abs(s["e0"]) + sum(map(abs, s_new["su"])) + sum(map(abs, s["sw"]))
                    b_old = abs(s["e0"]) + sum(map(abs, s["su"])) + sum(map(abs, s["sw"]))
                new, old = max(new, b_new), max(old, b_old)
        out["per_algorithm"][name] = {"new_part_bound_pct": new, "end_of_life_bound_pct": old}
    return out
