"""``drake-lvdt identify``: the chapter-4 reading identified from the dissertation's own tables.

The text leaves several choices of its experiments open (``chapter4.Reading``: the noise's
injection, channels, where its Vrms is read and its hold; the Peak Detector's peak rule; the
crossing merge; the zero-crossing threshold; the hinge spring; the final value; eq. 4.9's
r_max; the signs of the worst-case ADC gain and offset errors). This study searches them
jointly against the printed steady-state errors, in three stages:

1. **Open-loop proxies, coarse factorial.** For every combination of the choices that shape
   the codes (noise, channels, point of the Vrms, hold on a coarse grid) the chain's codes
   are computed with the rod held at ``PROXY_POSITIONS_IN`` (``open_loop.static_codes``) at
   each test condition of Tables 4.5-4.11, and every detector variant (peak rule x merge)
   reads them. The loop settles where the mean reading equals the command (the actuator
   integrates, the PID is proportional; ``tests/test_loop.py`` checks the loop against the
   chain held at its final position), so the predicted error is theta(x*) / 30 - 1 with
   m(x*) = x_cmd, plus the ideal sensor's own closed-loop error (with or without the hinge
   spring); r_max rescales m. Cheap: no simulation of the loop.
2. **Successive halving** over the choices the text leaves continuous or unsigned, for the
   best chains of stage 1: the hold on its whole allowed grid in 0.1-5 us (it must divide
   the 1 us sample period or be whole samples dividing the frame), the signs of the ADC
   errors and the zero-crossing threshold; rungs of 8, 24 and 48 frames, a third kept at
   each.
3. **Closed loop.** The best readings of stage 2 and the current ``text`` reading, every table
   of 4.5-4.11 for both of the dissertation's demodulators, over ``seeds`` seeds each
   (``chapter4.planned_runs``), both final values read off each run.

Fit and check. The readings are ranked on Tables 4.5, 4.10 and 4.11 (``FIT_TABLES``: the
noise-free offsets and the noise tables) and checked on Tables 4.7, 4.8 and 4.9
(``CHECK_TABLES``: the decimation tables at 60 mVrms and 0.238 Vrms at 1/8, conditions not
fitted). An entry's residual is ours minus the dissertation's, in percentage points, and
scaled by ``entry_scale_pct`` (0.2 pp + 20 % of the printed value: an absolute tolerance for
the small entries, a relative one for the Peak Detector's breakdown); a table's and a part's
score is the rms of its scaled residuals.

The seven conclusions of chapter 4 (``CONCLUSIONS``) are assessed on every closed-loop
reading, and ``offset_sources`` quantifies the candidate sources of Table 4.5's positive
offsets.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from drake_lvdt.actuator.kinematics import surface_deg_from_rod_in
from drake_lvdt.runner import run_all
from drake_lvdt.studies.chapter4 import DEFAULT_SEEDS, READINGS, Reading, run_readings
from drake_lvdt.studies.options import writable_dir
from drake_lvdt.studies.reference import DECIMATIONS, DISSERTATION, NOISE_LEVELS
from drake_lvdt.studies.study import Study
from drake_lvdt.validation import ParameterError, check_int_at_least

ALGORITHMS = ("peak_detector", "oversampling_averaging")
FIT_TABLES = ("4.5", "4.10", "4.11")
CHECK_TABLES = ("4.7", "4.8", "4.9")
#: Rod positions [in] of the open-loop proxies: the 30 deg point (3.40 in), the stop
#: (3.74 in) and positions down to the Peak Detector's breakdown (21.8 deg is 2.4 in).
PROXY_POSITIONS_IN = (1.6, 2.4, 3.0, 3.4, 3.74)
COMMAND_DEG = 30.0
#: Allowed holds in 0.1 .. 5 us: 1 us / k (k = 1 .. 10) and whole samples dividing the
#: 2000-sample frame.
HOLDS_S = tuple(sorted({1e-6 / k for k in range(1, 11)} | {2e-6, 4e-6, 5e-6}))
COARSE_HOLDS_S = (1e-7, 2e-7, 5e-7, 1e-6, 2e-6, 5e-6)
THRESHOLDS_CODES = (100.0, 150.0, 250.0)
SIGNS = ((1, 1), (1, -1), (-1, 1), (-1, -1))


@dataclass(frozen=True)
class Entry:
    """One printed steady-state error: its table, column, demodulator and test condition
    (noise level [Vrms], decimation, worst-case ADC errors or none)."""

    table: str
    column: str
    algorithm: str
    level_v: float
    decimation: int
    worst: bool

    @property
    def dissertation_pct(self) -> float:
        return DISSERTATION[self.table][self.column]["steady_state_error_pct"]


def entries() -> list[Entry]:
    """The 20 steady-state errors of Tables 4.5-4.11."""
    out = [Entry("4.5", a, a, 0.0, 1, False) for a in ALGORITHMS]
    for table, algo in (("4.7", "peak_detector"), ("4.8", "oversampling_averaging")):
        out += [Entry(table, str(d), algo, 0.060, d, True) for d in DECIMATIONS]
    out += [Entry("4.9", a, a, 0.238, 8, True) for a in ALGORITHMS]
    for table, algo in (("4.10", "peak_detector"), ("4.11", "oversampling_averaging")):
        out += [Entry(table, v, algo, float(v), 1, True) for v in NOISE_LEVELS]
    return out


def entry_scale_pct(dissertation_pct: float) -> float:
    """The scale of an entry's residual [pp]: 0.2 pp + 20 % of the printed value."""
    return 0.2 + 0.2 * abs(dissertation_pct)


def residual_report(ours: dict, fit=FIT_TABLES, check=CHECK_TABLES) -> dict:
    """Residuals of ``ours`` ({(table, column): error [%]}) against the dissertation: per
    entry (ours - printed [pp], and scaled), per table and per part (rms of the scaled
    residuals; entries missing from ``ours`` are left out)."""
    rows, by_table = [], {}
    for e in entries():
        if (e.table, e.column) not in ours or e.table not in fit + check:
            continue
        value = float(ours[(e.table, e.column)])
        d = e.dissertation_pct
        res = value - d
        rows.append({"table": e.table, "column": e.column, "ours_pct": value,
                     "dissertation_pct": d, "residual_pp": res,
                     "scaled": res / entry_scale_pct(d),
                     "part": "fit" if e.table in fit else "check"})
        by_table.setdefault(e.table, []).append(rows[-1])
    tables = {t: {"part": r[0]["part"], "rms_pp": _rms([x["residual_pp"] for x in r]),
                  "rms_scaled": _rms([x["scaled"] for x in r])} for t, r in by_table.items()}
    parts = {p: _rms([x["scaled"] for x in rows if x["part"] == p]) for p in ("fit", "check")}
    return {"entries": rows, "tables": tables, "fit": parts["fit"], "check": parts["check"]}


def _rms(values) -> float:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return float(np.sqrt(np.mean(np.square(v)))) if v else math.inf


# --- stage 1 and 2: open-loop proxies ------------------------------------------------------

#: The fields that shape the codes; the others are read off the same codes or the loop.
CHAIN_FIELDS = ("noise", "noise_channels", "noise_rms_at", "noise_hold_s", "gain_error_sign",
                "offset_error_sign")


def chain_part(reading: Reading) -> Reading:
    """``reading`` with only its code-shaping fields (the others at their defaults)."""
    return Reading(**{f: getattr(reading, f) for f in CHAIN_FIELDS})


@dataclass(frozen=True)
class Variant:
    """The detector choices read off one chain's codes."""

    peak_rule: str
    merge_crossings: bool
    zero_cross_threshold_codes: float | None = None


def _conditions() -> list[tuple[float, bool]]:
    """The (noise level [Vrms], worst-case ADC errors) of the entries, each once."""
    return sorted({(e.level_v, e.worst) for e in entries()})


def _detector(algorithm: str, variant: Variant, decimation: int):
    from drake_lvdt.demod import DEMODULATORS

    fields = {"decimation": decimation, "merge_crossings": variant.merge_crossings}
    if variant.zero_cross_threshold_codes is not None:
        fields["zero_cross_threshold_codes"] = variant.zero_cross_threshold_codes
    if algorithm == "peak_detector":
        fields["peak_rule"] = variant.peak_rule
    return replace(DEMODULATORS.default(algorithm), **fields)


def chain_acquisition(chain: Reading, level_v: float, worst: bool):
    """The acquisition chain of ``chain``'s noise at ``level_v`` (as the reading reads it),
    with the worst-case ADC errors of Tables 4.7-4.11 or none (Table 4.5)."""
    from drake_lvdt.config_io import configure

    paths = dict(chain.paths("synchronous"))
    paths.update(chain.adc_errors() if worst else {})
    return configure(acquisition__noise__rms_v=chain.noise_rms_v(level_v), **paths).acquisition


def proxy_readings(item) -> dict:
    """Stage 1-2 worker. ``item`` = (chain reading, variants, frames): the mean reading [in]
    at each of ``PROXY_POSITIONS_IN`` (r_max 0.5), {variant: {(table, column): [m(x)]}},
    over ``frames`` frames per position (seeds 0 .. P-1 by position, common to every
    chain: common random numbers)."""
    from drake_lvdt.open_loop import static_codes

    chain, variants, frames = item
    seeds = list(range(len(PROXY_POSITIONS_IN)))
    out = {v: {} for v in variants}
    for level, worst in _conditions():
        acq = chain_acquisition(chain, level, worst)
        codes = static_codes(acq, PROXY_POSITIONS_IN, frames, seeds)
        spec = acq.frame_spec()
        done = {}               # variants that give one detector (OA has no peak rule)
        for e in entries():
            if (e.level_v, e.worst) != (level, worst):
                continue
            for v in variants:
                params = _detector(e.algorithm, v, e.decimation)
                if params not in done:
                    done[params] = [_mean_reading(c, spec, params) for c in codes]
                out[v][(e.table, e.column)] = done[params]
    return out


def _mean_reading(frames_at_x, spec, params) -> float:
    """The mean position [in] over frames (invalid frames left out: the loop holds the last
    valid one); NaN if none is valid."""
    from drake_lvdt.demod.frame import demodulate

    x = np.array([demodulate(a, b, spec, params).position_in for a, b in frames_at_x])
    return float(np.nanmean(x)) if np.isfinite(x).any() else math.nan


def settled_rod_in(means_in, x_cmd_in: float) -> float:
    """The rod position x* where the loop settles, m(x*) = x_cmd, from the mean readings at
    ``PROXY_POSITIONS_IN`` (piecewise linear): the crossing with a rising reading nearest the
    command; the stop (3.74 in) if every reading is below the command, the lowest position
    if every one is above."""
    xs = np.array(PROXY_POSITIONS_IN)
    m = np.array(means_in, dtype=float)
    ok = np.isfinite(m)
    xs, m = xs[ok], m[ok]
    if xs.size == 0:
        return math.nan
    if np.all(m < x_cmd_in):
        return float(PROXY_POSITIONS_IN[-1])
    if np.all(m > x_cmd_in):
        return float(xs[0])
    best = math.nan
    for i in range(xs.size - 1):
        lo, hi = m[i] - x_cmd_in, m[i + 1] - x_cmd_in
        if lo <= 0.0 <= hi and hi > lo:
            x = xs[i] + (xs[i + 1] - xs[i]) * (-lo) / (hi - lo)
            if not math.isfinite(best) or abs(x - x_cmd_in) < abs(best - x_cmd_in):
                best = x
    if math.isfinite(best):
        return float(best)
    return float(xs[np.argmin(np.abs(m - x_cmd_in))])


def command_rod_in(command_deg: float = COMMAND_DEG) -> float:
    """The rod position of the command (eq. 4.6 inverted): 3.401 in for 30 deg."""
    from scipy.optimize import brentq

    return float(brentq(lambda x: surface_deg_from_rod_in(x) - command_deg, 0.0, 3.74))


def predict(means: dict, r_max: float, ideal_error_pct: float) -> dict:
    """Predicted steady-state errors {(table, column): %} from the proxy readings ``means``
    (at r_max 0.5), read with ``r_max`` and with the ideal sensor's closed-loop error added."""
    x_cmd = command_rod_in()
    scale = 0.5 / r_max
    out = {}
    for key, m in means.items():
        x = settled_rod_in([scale * v for v in m], x_cmd)
        out[key] = (surface_deg_from_rod_in(x) / COMMAND_DEG - 1.0) * 100.0 + ideal_error_pct
    return out


def ideal_errors_pct() -> dict:
    """The ideal sensor's closed-loop steady-state error [%] with and without the hinge
    spring (the final value of each rule)."""
    from drake_lvdt.config_io import configure
    from drake_lvdt.loop import simulate

    out = {}
    for hinge in (True, False):
        load = {} if hinge else {"actuator__surface__ch_delta_per_rad": 0.0}
        r = simulate(configure(acquisition="none", **load))
        out[hinge] = {fv: r.step_metrics(fv).final_error_pct
                      for fv in ("tail_mean", "last_sample")}
    return out


def _readings_of(chain: Reading, variant: Variant) -> list[Reading]:
    """The readings a chain's proxies score: the variant with each r_max and hinge choice."""
    base = replace(chain, peak_rule=variant.peak_rule,
                   merge_crossings=variant.merge_crossings,
                   zero_cross_threshold_codes=variant.zero_cross_threshold_codes,
                   final_value="last_sample")
    return [replace(base, full_scale_ratio=r, hinge_stiffness=h)
            for r in ("eq_4_9", "lvdt") for h in (False, True)]


def score_proxies(chain: Reading, means: dict, ideal: dict) -> list[dict]:
    """[{reading, predicted, fit, check}] for every reading the chain's proxies score."""
    from drake_lvdt.sensor.lvdt import LvdtParams

    out = []
    for variant, by_entry in means.items():
        for reading in _readings_of(chain, variant):
            r_max = 0.5 if reading.full_scale_ratio == "eq_4_9" else \
                LvdtParams().full_stroke_ratio
            pred = predict(by_entry, r_max, ideal[reading.hinge_stiffness]["last_sample"])
            rep = residual_report(pred)
            out.append({"reading": reading, "predicted": pred, "fit": rep["fit"],
                        "check": rep["check"]})
    return out


def coarse_chains() -> list[Reading]:
    """Stage 1's chains: noise x channels x point of the Vrms x coarse hold (the point
    ``pin`` is the definition point of the node current, so it is not repeated there)."""
    out = []
    for noise in ("series", "fig_4_14"):
        points = ("source", "pin", "filter_output") if noise == "series" else \
            ("source", "filter_output")
        for channels in ("independent", "common"):
            for at in points:
                for hold in COARSE_HOLDS_S:
                    out.append(Reading(noise=noise, noise_channels=channels, noise_rms_at=at,
                                       noise_hold_s=hold))
    return out


COARSE_VARIANTS = tuple(Variant(rule, merge) for rule in ("running_max", "first_decrease")
                        for merge in (True, False))
FINE_VARIANTS = tuple(Variant(v.peak_rule, v.merge_crossings, t) for v in COARSE_VARIANTS
                      for t in THRESHOLDS_CODES)


def _best_per_chain(scored: list[dict]) -> dict:
    best = {}
    for s in scored:
        key = chain_part(s["reading"])
        if key not in best or s["fit"] < best[key]["fit"]:
            best[key] = s
    return best


def run_proxy_stage(chains, variants, frames, ideal, jobs, progress, desc) -> list[dict]:
    """Every reading of ``chains`` x ``variants`` scored by its proxies, best first."""
    for c in chains:                # refused before any work, not in a worker
        chain_acquisition(c, 0.060, True)
    items = [(c, tuple(variants), frames) for c in chains]
    means = run_all(proxy_readings, items, jobs, progress, desc=desc)
    scored = [s for c, m in zip(chains, means) for s in score_proxies(c, m, ideal)]
    return sorted(scored, key=lambda s: s["fit"])


def refine_chains(top_chains) -> list[Reading]:
    """Stage 2's candidates: each chain at every allowed hold and ADC sign pair."""
    return [replace(c, noise_hold_s=h, gain_error_sign=g, offset_error_sign=o)
            for c in top_chains for h in HOLDS_S for g, o in SIGNS]


# --- stage 3: closed loop --------------------------------------------------------------------

def closed_loop(readings: dict, seeds, jobs: int, progress: bool,
                duration_s: float = 2.0) -> dict:
    """{label: {table: {column: cell}}} of each reading's closed-loop runs (the fit and check
    tables, both demodulators, every seed; ``chapter4.run_readings``)."""
    return run_readings(readings, FIT_TABLES + CHECK_TABLES, seeds, jobs, progress,
                        duration_s, ALGORITHMS)


def errors_of(tables: dict) -> dict:
    """{(table, column): mean steady-state error [%]} of closed-loop tables."""
    return {(t, c): cell["steady_state_error_pct"] for t, cols in tables.items()
            for c, cell in cols.items()}


# --- the seven conclusions ---------------------------------------------------------------------

def _err(tables, table, column):
    return tables[table][column]["steady_state_error_pct"]


def _settle(tables, table, column):
    return tables[table][column].get("settling_time_s")


def _c1(t):
    pd, oa = _err(t, "4.5", "peak_detector"), _err(t, "4.5", "oversampling_averaging")
    return abs(oa) < abs(pd), f"PD {pd:+.3f} %, OA {oa:+.3f} %"


def _c2(t):
    pd, oa = _settle(t, "4.5", "peak_detector"), _settle(t, "4.5", "oversampling_averaging")
    if pd is None or oa is None:
        return False, "a run did not settle"
    return pd < oa, f"PD {pd:.4f} s, OA {oa:.4f} s"


def _c3(t):
    e = [_err(t, "4.7", str(d)) for d in DECIMATIONS]
    return abs(e[3]) < abs(e[0]), " / ".join(f"{x:+.3f}" for x in e) + " % at 1/1 .. 1/8"


def _c4(t):
    e = [_err(t, "4.8", str(d)) for d in DECIMATIONS]
    pd8 = _err(t, "4.7", "8")
    return (abs(e[3]) > abs(e[0]) and abs(e[3]) > abs(pd8),
            " / ".join(f"{x:+.3f}" for x in e) + f" % at 1/1 .. 1/8; PD at 1/8 {pd8:+.3f} %")


def _c5(t):
    pd, oa = _err(t, "4.9", "peak_detector"), _err(t, "4.9", "oversampling_averaging")
    return abs(oa) < abs(pd), f"PD {pd:+.3f} %, OA {oa:+.3f} %"


def _c6(t):
    e = [_err(t, "4.10", v) for v in NOISE_LEVELS]
    holds = abs(e[0]) < 1.0 and abs(e[1]) > abs(e[0]) and min(abs(e[2]), abs(e[3])) > 3.0
    return holds, " / ".join(f"{x:+.2f}" for x in e) + " %"


def _c7(t):
    e = [_err(t, "4.11", v) for v in NOISE_LEVELS]
    holds = all(abs(x) < 1.0 for x in e[:3]) and all(b > a for a, b in zip(e, e[1:]))
    return holds, " / ".join(f"{x:+.2f}" for x in e) + " %"


#: The seven conclusions of chapter 4 (Section 4.4 and Chapter 5), as numbers can test them.
CONCLUSIONS = (
    ("C1", "Without injected noise Oversampling/Averaging has the smaller steady-state error "
           "(|OA| < |PD|, Table 4.5)", "Section 4.4.1, Chapter 5", _c1),
    ("C2", "Without injected noise the Peak Detector is faster (its 1 % settling time is the "
           "shorter, Table 4.5)", "Section 4.4.1, Chapter 5", _c2),
    ("C3", "At 60 mVrms the Peak Detector improves when the points are reduced (|1/8| < |1/1|, "
           "Table 4.7)", "Section 4.4.2, Chapter 5", _c3),
    ("C4", "At 60 mVrms Oversampling/Averaging degrades when the points are reduced, past the "
           "Peak Detector at 1/8 (|1/8| > |1/1| and > |PD 1/8|, Tables 4.7-4.8)",
     "Section 4.4.2, Chapter 5", _c4),
    ("C5", "With more noise (0.238 Vrms, 1/8) Oversampling/Averaging outperforms the Peak "
           "Detector (|OA| < |PD|, Table 4.9)", "Section 4.4.2, Chapter 5", _c5),
    ("C6", "The Peak Detector is near the 1 % limit at 0.120 Vrms (below it), worse at 0.238 "
           "and degraded (> 3 %) at 0.595 and 1.120 Vrms (Table 4.10)",
     "Section 4.4.3, Chapter 5", _c6),
    ("C7", "Oversampling/Averaging stays within 1 % up to 0.595 Vrms, its error growing with "
           "the noise at every level (Table 4.11)", "Section 4.4.3, Chapter 5", _c7),
)


def assess(tables: dict) -> list[dict]:
    """Each conclusion of ``CONCLUSIONS`` on closed-loop tables ({table: {column: cell}})."""
    out = []
    for cid, statement, source, test in CONCLUSIONS:
        holds, detail = test(tables)
        out.append({"id": cid, "statement": statement, "source": source,
                    "holds": bool(holds), "ours": detail})
    return out


def targets(tables: dict) -> dict:
    """The identification's numeric targets on Tables 4.10 and 4.11: the Peak Detector's sign and
    factor of two per level, Oversampling/Averaging within 0.5 pp per level."""
    pd = [(_err(tables, "4.10", v), DISSERTATION["4.10"][v]["steady_state_error_pct"])
          for v in NOISE_LEVELS]
    oa = [(_err(tables, "4.11", v), DISSERTATION["4.11"][v]["steady_state_error_pct"])
          for v in NOISE_LEVELS]
    sign = sum(np.sign(o) == np.sign(d) for o, d in pd)
    factor = sum(0.5 <= o / d <= 2.0 for o, d in pd)
    within = sum(abs(o - d) <= 0.5 for o, d in oa)
    return {"pd_sign_levels": int(sign), "pd_factor_two_levels": int(factor),
            "oa_within_half_pp_levels": int(within),
            "met": bool(sign >= 3 and factor >= 3 and within == 4)}


# --- Table 4.5's positive offsets ----------------------------------------------------------------

def offset_sources(frames: int = 20) -> list[dict]:
    """Candidate sources of Table 4.5's positive offsets, each alone, on the open-loop reading
    of the 30 deg point (rod held at 3.40 in, no injected noise): the position error [% of
    position] of the Peak Detector (running maximum and first decrease) and of
    Oversampling/Averaging, and its effect on the surface [pp] (a reading low by p % moves
    the surface up by about p x d ln(theta) / d ln(x))."""
    from drake_lvdt.config_io import configure
    from drake_lvdt.demod.frame import demodulate
    from drake_lvdt.sensor.lvdt import LvdtParams
    from drake_lvdt.open_loop import static_codes

    x = command_rod_in()
    dlog = (surface_deg_from_rod_in(x * 1.001) / COMMAND_DEG - 1.0) / 0.001
    cases = [("as modelled (r_max 0.5, offset from the modelled converter)", {}),
             ("r_max calibrated to the LVDT (0.50070)",
              {"acquisition__full_scale_ratio": LvdtParams().full_stroke_ratio}),
             ("digital offset 2012 codes as printed (eq. 4.7's end-point line)",
              {"acquisition__firmware_offset_code": 2012.0}),
             ("ADC internal noise 0.33 LSB rms (Table 3.7 read as an rms)",
              {"acquisition__adc__internal_noise_lsb_rms": 0.33}),
             ("ADC internal noise 1 LSB rms", {"acquisition__adc__internal_noise_lsb_rms": 1.0}),
             ("ADC internal noise 4 LSB rms", {"acquisition__adc__internal_noise_lsb_rms": 4.0})]
    detectors = {"peak_detector, running_max": Variant("running_max", False),
                 "peak_detector, first_decrease": Variant("first_decrease", False),
                 "oversampling_averaging": Variant("running_max", False)}
    out = []
    for label, paths in cases:
        acq = configure(**paths).acquisition
        codes = static_codes(acq, [x], frames, [0])[0]
        spec = acq.frame_spec()
        row = {"case": label}
        for name, v in detectors.items():
            params = _detector(name.split(",")[0], v, 1)
            m = np.nanmean([demodulate(a, b, spec, params).position_in for a, b in codes])
            err = (m / x - 1.0) * 100.0
            row[name] = {"position_error_pct": float(err),
                         "surface_effect_pp": float(-err * dlog)}
        out.append(row)
    return out


# --- the study -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class SearchPlan:
    """How much the study runs: stage-1 frames, stage-2 rungs (frames per rung) and the
    number of chains it refines, the closed-loop readings and seeds."""

    coarse_frames: int = 12
    rungs: tuple = (8, 24, 48)
    refine_chains: int = 4
    closed_loop_readings: int = 4
    seeds: tuple = DEFAULT_SEEDS

    def __post_init__(self):
        check_int_at_least("coarse_frames", self.coarse_frames, 2)
        for r in self.rungs:
            check_int_at_least("rungs", r, 2)
        check_int_at_least("refine_chains", self.refine_chains, 1)
        check_int_at_least("closed_loop_readings", self.closed_loop_readings, 1)
        if not self.seeds:
            raise ParameterError("seeds", self.seeds, "is invalid: give at least one seed")


QUICK_PLAN = SearchPlan(coarse_frames=4, rungs=(4,), refine_chains=1, closed_loop_readings=1,
                        seeds=(0,))


def _successive_halving(chains, ideal, plan: SearchPlan, jobs, progress) -> list[dict]:
    """Stage 2: every candidate chain at the first rung, the best third of the chains kept
    for the next rung (more frames), best first."""
    alive = list(chains)
    scored: list[dict] = []
    for k, frames in enumerate(plan.rungs):
        scored = run_proxy_stage(alive, FINE_VARIANTS, frames, ideal, jobs, progress,
                                 desc=f"stage 2, rung {k + 1} ({frames} frames)")
        best = _best_per_chain(scored)
        ranked = sorted(best, key=lambda c: best[c]["fit"])
        if k + 1 < len(plan.rungs):
            alive = ranked[:max(1, math.ceil(len(ranked) / 3))]
    return scored


def _label(reading: Reading) -> str:
    at = "" if reading.noise_rms_at == "source" else f", rms at {reading.noise_rms_at}"
    return (f"{reading.noise}/{reading.channels}{at}, hold {reading.noise_hold_s * 1e6:g} us, "
            f"{reading.peak_rule}, merge {'on' if reading.merge_crossings else 'off'}, Z_xt "
            f"{reading.zero_cross_threshold_codes or 150:g}, r_max {reading.full_scale_ratio}, "
            f"hinge {'on' if reading.hinge_stiffness else 'off'}, ADC signs "
            f"{reading.gain_error_sign:+d}/{reading.offset_error_sign:+d}, "
            f"{reading.final_value}")


def run_identification(out: Path, plan: SearchPlan = SearchPlan(), jobs: int = 1,
                       progress: bool = True) -> dict:
    """The three stages; writes ``identification.json`` and ``identification.md``."""
    out = Path(out)
    ideal = ideal_errors_pct()
    coarse = run_proxy_stage(coarse_chains(), COARSE_VARIANTS, plan.coarse_frames, ideal, jobs,
                             progress, desc="stage 1, open-loop factorial")
    best = _best_per_chain(coarse)
    top_chains = sorted(best, key=lambda c: best[c]["fit"])[:plan.refine_chains]
    fine = _successive_halving(refine_chains(top_chains), ideal, plan, jobs, progress)
    picks, seen = [], set()
    for s in fine:      # the best of each reading that differs in more than the ADC signs
        r = s["reading"]
        key = replace(r, gain_error_sign=1, offset_error_sign=1)
        if key not in seen:
            seen.add(key)
            picks.append(r)
        if len(picks) == plan.closed_loop_readings:
            break
    candidates = {"text": READINGS["text"]}
    for k, r in enumerate(picks):
        candidates[f"candidate {k + 1}"] = r
        # the same simulations read with the other final value
        candidates[f"candidate {k + 1}, tail mean"] = replace(r, final_value="tail_mean")
    loop = closed_loop(candidates, plan.seeds, jobs, progress)
    results = {}
    for label, tables in loop.items():
        rep = residual_report(errors_of(tables))
        results[label] = {"reading": candidates[label], "tables": tables, "residuals": rep,
                          "conclusions": assess(tables), "targets": targets(tables)}
    chosen = min(results, key=lambda k: results[k]["residuals"]["fit"])
    doc = {"plan": plan, "ideal_error_pct": ideal,
           "stage1": [_brief(s) for s in coarse[:20]], "stage1_runs": len(coarse),
           "stage2": [_brief(s) for s in fine[:20]], "stage2_runs": len(fine),
           "closed_loop": results, "chosen": chosen, "offset_sources": offset_sources()}
    (out / "identification.json").write_text(json.dumps(_jsonable(doc), indent=1) + "\n")
    md = identification_markdown(doc)
    (out / "identification.md").write_text(md)
    return {**doc, "markdown": md}


def _brief(scored: dict) -> dict:
    return {"reading": scored["reading"], "label": _label(scored["reading"]),
            "fit": scored["fit"], "check": scored["check"],
            "predicted": {f"{t} {c}": v for (t, c), v in scored["predicted"].items()}}


def _jsonable(x):
    from dataclasses import asdict, is_dataclass

    if is_dataclass(x):
        return _jsonable(asdict(x))
    if isinstance(x, dict):
        return {(" ".join(k) if isinstance(k, tuple) else str(k)): _jsonable(v)
                for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    return x


def identification_markdown(doc: dict) -> str:
    res = doc["closed_loop"]
    labels = list(res)
    lines = ["# Chapter 4 identified from its own tables", "",
             f"Fit on Tables {', '.join(FIT_TABLES)}; checked on Tables "
             f"{', '.join(CHECK_TABLES)}. Residual: ours - dissertation [pp], scaled by "
             "0.2 pp + 20 % of the printed value; a table's score is the rms of its scaled "
             f"residuals. Stage 1 scored {doc['stage1_runs']} readings and stage 2 "
             f"{doc['stage2_runs']} on open-loop proxies; the closed loop ran "
             f"{len(doc['plan'].seeds)} seed(s) per entry.", "",
             "## Readings run in closed loop", ""]
    for label in labels:
        lines.append(f"* **{label}**: {_label(res[label]['reading'])}")
    lines += ["", "## Scores (rms of scaled residuals) per table and part", "",
              "| reading | " + " | ".join(FIT_TABLES + CHECK_TABLES) + " | fit | check |",
              "|---|" + "---|" * (len(FIT_TABLES + CHECK_TABLES) + 2)]
    for label in labels:
        rep = res[label]["residuals"]
        cells = [f"{rep['tables'][t]['rms_scaled']:.2f} ({rep['tables'][t]['rms_pp']:.2f} pp)"
                 if t in rep["tables"] else "-" for t in FIT_TABLES + CHECK_TABLES]
        lines.append(f"| {label} | " + " | ".join(cells)
                     + f" | {rep['fit']:.2f} | {rep['check']:.2f} |")
    lines += ["", f"Chosen (lowest fit score): **{doc['chosen']}**.", "",
              "## Per entry: steady-state error [%], mean +- sd over the seeds", "",
              "| table | column | " + " | ".join(labels) + " | dissertation |",
              "|---|---|" + "---|" * (len(labels) + 1)]
    for e in entries():
        cells = []
        for label in labels:
            c = res[label]["tables"].get(e.table, {}).get(e.column)
            sd = c.get("steady_state_error_pct_std") if c else None
            cells.append("-" if c is None else f"{c['steady_state_error_pct']:+.2f}"
                         + ("" if sd is None else f" +- {sd:.2f}"))
        lines.append(f"| {e.table} | {e.column} | " + " | ".join(cells)
                     + f" | {e.dissertation_pct:+.3f} |")
    lines += ["", "## The seven conclusions", "",
              "| conclusion | " + " | ".join(labels) + " |", "|---|" + "---|" * len(labels)]
    for k, (cid, statement, _, _) in enumerate(CONCLUSIONS):
        cells = [("holds" if res[l]["conclusions"][k]["holds"] else "does not hold") + ": "
                 + res[l]["conclusions"][k]["ours"] for l in labels]
        lines.append(f"| {cid}: {statement} | " + " | ".join(cells) + " |")
    lines += ["", "## Targets on Tables 4.10-4.11", "",
              "| reading | PD sign (of 4) | PD within x2 (of 4) | OA within 0.5 pp (of 4) |",
              "|---|---|---|---|"]
    for label in labels:
        t = res[label]["targets"]
        lines.append(f"| {label} | {t['pd_sign_levels']} | {t['pd_factor_two_levels']} | "
                     f"{t['oa_within_half_pp_levels']} |")
    lines += ["", "## Open-loop proxies: the best readings of each stage", "",
              "| stage | reading | fit | check |", "|---|---|---|---|"]
    for stage in ("stage1", "stage2"):
        for s in doc[stage][:8]:
            lines.append(f"| {stage[-1]} | {s['label']} | {s['fit']:.2f} | {s['check']:.2f} |")
    lines += ["", "## Table 4.5's positive offsets: candidate sources, each alone", "",
              "Open loop at the 30 deg point (3.40 in), no injected noise: position error "
              "[% of position] and its effect on the surface error [pp].", "",
              "| case | PD running max | PD first decrease | OA |", "|---|---|---|---|"]
    for row in doc["offset_sources"]:
        cells = [f"{row[k]['position_error_pct']:+.3f} % ({row[k]['surface_effect_pp']:+.3f} pp)"
                 for k in ("peak_detector, running_max", "peak_detector, first_decrease",
                           "oversampling_averaging")]
        lines.append(f"| {row['case']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


# --- the command --------------------------------------------------------------------------

class Identify(Study, name="identify",
               help="chapter 4's open choices identified from its own tables: open-loop "
                    "proxies, then closed loop"):
    """Chapter 4's open choices identified from its own tables (proxies, then closed loop)."""

    def add_arguments(self, p) -> None:
        p.add_argument("--out", default="results/identify", help="output folder")
        p.add_argument("--jobs", type=int, default=2, help="parallel processes")
        p.add_argument("--seeds", type=int, default=None,
                       help="closed-loop seeds 0 .. N-1 per entry (default: 5; --quick: 1)")
        p.add_argument("--quick", action="store_true",
                       help="smoke run: 4-frame proxies, one chain refined, one candidate, one "
                            "seed")

    def run(self, args) -> int:
        from dataclasses import replace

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
