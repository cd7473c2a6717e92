"""``drake-lvdt demod-study``: every registered demodulator in open loop through the real chain.

The rod is held or driven by a prescribed motion instead of the loop (``open_loop``: the
front end, filter, range converter and both ADCs of the study's chain) and the same frames
are demodulated by every estimator of ``DEMODULATORS``. The chain is the base configuration
(``default_base``: the loop's, with the worst-case ADC gain and offset errors of Tables
4.7-4.11, the chapter-4 text reading's noise, and eq. 4.9's full-scale ratio calibrated to
the LVDT's; ``--config`` / ``--set`` change it, except the noise level and the demodulator,
which the study sweeps):

* **static**: 21 positions over the stroke (-5 to +5 in), noise-free: bias against the true
  rod and linearity (largest residual from the best straight line), % of full scale (5 in);
  the digital estimators' bias on the same noise-free frames as configured for each noise
  level (the whitened fit's operators designed for that chain's noise; a fixed quantisation
  pattern then moves it by ~0.002 % FS); and the bias under ``NOISY_BIAS_VRMS`` of noise,
  which dithers the quantisation, the mean over ``seeds`` independent seeds with its 95 %
  interval. Every run at rest drops ``SETTLE_FRAMES`` after the start-up frame;
* **noise**: rod at 2 in, 0 to 1.12 Vrms injected, each level with its own ``seeds`` seeds
  (independent per level) of ``NOISE_FRAMES`` frames: the pooled standard deviation of the
  estimate with its 95 % chi-square interval (effective sample size from the frames' lag
  autocorrelation, ``numerics.sampling``) beside the Cramer-Rao bound for the same samples
  (``numerics.gls.position_bound_in``, under the model's covariance of the noise at the ADC,
  ``demod.whitened.ChainNoise``; five unknowns: two amplitudes, one phase, two offsets). The
  bound is for unbiased estimators of the carrier samples; the analog demodulators read DC
  levels of their own chain, so their ratio to it compares noise, not efficiency. For the
  two linear estimators (synchronous, whitened) the exact first-order standard deviation
  under the model's covariance is given too, and ``covariance_mismatch`` is what the
  whitened fit loses with a wrong covariance (designed at another position, level, coherence
  or injection, or white);
* **dynamics**: 0.1 in sines at 1 to 100 Hz, noise-free: gain and phase of the estimate
  against the true rod at the instant the demodulator outputs it, the -3 dB bandwidth
  (interpolated between the sampled frequencies that bracket it; above the highest sampled
  one otherwise) and the group delay at low frequency;
* **sensitivities**: the change of the estimate at 2 in for an excitation amplitude of
  +-10 %, an excitation frequency of +-5 % (the demodulators keep assuming the nominal
  carrier) and a quadrature null voltage of 0.1 % of full scale (a cos component added to
  both channels' codes; not for the analog demodulators, whose rectifiers see no ADC codes),
  in % of full scale. A primary-secondary phase shift matters only to an estimator with a
  fixed phase reference, the analog synchronous one: its switch is set +-10 deg off the
  matched phase (``phase_sensitivity_pct_fs_per_deg``, the slope). The others ignore the
  phase or estimate it in every frame: None;
* **cost**: microseconds per frame of the digital part (``frame.demodulate_frames``) on this
  machine, the median of ``COST_REPEATS`` repeats with their range, beside the demodulator's float
  operation count per frame (``operations_per_frame``: implementation-independent).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import configure, update
from drake_lvdt.demod import DEMODULATORS, is_analog
from drake_lvdt.demod.frame import demodulate_frames
from drake_lvdt.demod.whitened import ChainNoise
from drake_lvdt.numerics import gls
from drake_lvdt.numerics.carrier import fit_operator
from drake_lvdt.numerics.sampling import disjoint, mean_interval, std_interval
from drake_lvdt.runner import run_all
from drake_lvdt.sensor.lvdt import LvdtParams
from drake_lvdt.studies.chapter4 import READINGS
from drake_lvdt.open_loop import (chain_codes, estimator_chains, static_codes,
                                          window_times)
from drake_lvdt.studies.options import add_config_options, seeded_study_start
from drake_lvdt.studies.reference import WORST_ADC_ERRORS_LSB
from drake_lvdt.studies.study import Study
from drake_lvdt.studies.study_base import check_base
from drake_lvdt.validation import check_int_at_least

STATIC_POSITIONS_IN = tuple(np.linspace(-5.0, 5.0, 21))
NOISE_LEVELS_V = (0.0, 0.060, 0.120, 0.238, 0.595, 1.120)
FREQUENCIES_HZ = (1.0, 2.0, 5.0, 10.0, 20.0, 40.0, 70.0, 100.0)
SINE_AMPLITUDE_IN = 0.1
NOISE_POSITION_IN = 2.0
FULL_SCALE_IN = 5.0
#: Seeds per noise level (independent per level) and frames per seed.
NOISE_SEEDS = 8
NOISE_FRAMES = 150
#: The noise of the static bias under noise [Vrms] (Tables 4.7-4.8's level: 7 codes rms at the
#: ADC, which dithers the quantisation) and its frames per seed.
NOISY_BIAS_VRMS = 0.060
NOISY_BIAS_FRAMES = 60
#: Frames dropped after the start-up frame of every run at rest: the carrier's start-up
#: transient (the primary's L/R = 0.4 ms leaves e^-5 after 2 ms) cancels in a ratio of
#: amplitudes but not in the whitened fit's weighting of the two channels.
SETTLE_FRAMES = 2
COST_REPEATS = 7
COST_FRAMES = 20
COMMAND = "demod-study"
SWEEPS = {"acquisition.noise.rms_v": "the study sweeps the noise level (0 to 1.12 Vrms)",
          "acquisition.demod": "every registered demodulator runs with its defaults"}


def default_base() -> LoopConfig:
    """The study's chain: the loop's, with the worst-case ADC errors, the text reading's noise
    and eq. 4.9's full-scale ratio calibrated to the LVDT's (0.50070, not the dissertation's
    0.5, whose +0.14 % of position would hide every estimator's own bias)."""
    worst = {f"acquisition__adc__{k}": v for k, v in WORST_ADC_ERRORS_LSB.items()}
    return configure(acquisition__full_scale_ratio=LvdtParams().full_stroke_ratio, **worst,
                     **READINGS["text"].paths("synchronous"))


def check_study_base(base: LoopConfig) -> None:
    """Refuse a base with a part the study does not read or a path it sweeps."""
    check_base(base, default_base(), COMMAND, reads=("acquisition",), sweeps=SWEEPS)


def study_acquisition(base: LoopConfig, noise_rms_v: float = 0.0):
    """The base's chain at the noise ``noise_rms_v`` [Vrms]."""
    return update(base, {"acquisition.noise.rms_v": noise_rms_v}).acquisition


def base_acquisition(noise_rms_v: float = 0.0, **paths):
    """``study_acquisition`` of ``default_base`` with the keyword paths (``configure``'s)."""
    return study_acquisition(configure(default_base(), **paths), noise_rms_v)


def _defaults() -> dict:
    return {n: DEMODULATORS.default(n) for n in DEMODULATORS.names()}


def codes_at_rest(acq, position_in: float, frames: int, seeds) -> np.ndarray:
    """Codes (seeds, frames, 2, window) with the rod at rest (``static_codes``, or the Drake
    chain for a front end it does not run)."""
    from drake_lvdt.frontends import FRONT_ENDS

    if FRONT_ENDS.name_of(acq.front_end) == "frame":
        return static_codes(acq, [position_in] * len(seeds), frames, seeds)
    return np.array([chain_codes(acq, position_in, frames, s)[0] for s in seeds])


def at_rest(acq, position_in: float, frames: int, seeds) -> dict:
    """{name: positions (seeds, frames)} of every estimator with the rod at rest, each
    digital one on the codes of ``acq``'s chain, an analog one on its own chain's, after
    ``SETTLE_FRAMES``; a tracking estimator starts each seed locked."""
    out = {}
    for chain, names in estimator_chains(acq, _defaults()):
        codes = codes_at_rest(chain, position_in, frames + SETTLE_FRAMES, seeds)
        spec = chain.frame_spec()
        for name, params in names.items():
            out[name] = np.array([demodulate_frames(c, spec, params, chain.frame_period_s,
                                                    position_in) for c in codes]
                                 )[:, SETTLE_FRAMES:]
    return {n: out[n] for n in DEMODULATORS.names()}


def chain_estimates(acq, rod, frames: int, x0_in: float, spec=None, edit=None):
    """({name: positions of the frames}, read times) of every estimator with the rod at
    ``rod`` (a position or a trajectory) through the Drake chain (``chain_codes``): the
    digital ones on the codes of ``acq``'s chain, changed by ``edit(codes, times)`` if
    given, ``spec``: what they assume, default the chain's; each analog one on its own
    chain's, NaN where ``edit`` applies: it acts on the carrier."""
    out = {}
    for chain, names in estimator_chains(acq, _defaults()):
        codes, times = chain_codes(chain, rod, frames)
        analog = chain is not acq
        if edit is not None and not analog:
            codes = edit(codes, times)
        own = chain.frame_spec() if spec is None or analog else spec
        for name, params in names.items():
            est = demodulate_frames(codes, own, params, chain.frame_period_s, x0_in)
            out[name] = np.full_like(est, np.nan) if edit is not None and analog else est
    return {n: out[n] for n in DEMODULATORS.names()}, times


# --------------------------------------------------------------------------- static

def static_point(item) -> dict:
    """At one position: every estimator's noise-free mean estimate; the digital ones' on the
    same noise-free codes as configured for each noisy level (their spec's noise model: the
    whitened fit's operators designed for it, its deterministic bias); and the per-seed means
    under ``NOISY_BIAS_VRMS`` of noise."""
    position, base, seeds, levels = item
    acq = study_acquisition(base)
    clean = at_rest(acq, position, 6, [0])
    codes = codes_at_rest(acq, position, 6 + SETTLE_FRAMES, [0])[0]
    digital = [n for n in DEMODULATORS.names() if not is_analog(n)]
    designed = {}
    for level in levels:
        spec = replace(acq.frame_spec(),
                       noise_model=study_acquisition(base, level).frame_spec().noise_model)
        designed[level] = {n: float(np.mean(demodulate_frames(
            codes, spec, DEMODULATORS.default(n), acq.frame_period_s, position)
            [SETTLE_FRAMES:])) for n in digital}
    noisy = at_rest(study_acquisition(base, NOISY_BIAS_VRMS), position, NOISY_BIAS_FRAMES,
                    seeds)
    return {"position_in": position, "clean": {n: float(np.mean(e)) for n, e in clean.items()},
            "designed": designed,
            "noisy_seed_means": {n: e.mean(axis=1).tolist() for n, e in noisy.items()}}


# --------------------------------------------------------------------------- noise

def chain_noise_covariance(acq, position_in: float, n: int) -> np.ndarray:
    """(2, 2, n) noise covariance [codes^2] at the ADC of the chain ``acq`` with the rod at
    ``position_in`` (``demod.whitened.ChainNoise.covariance``)."""
    return ChainNoise.of(acq).covariance(position_in, n)


def cramer_rao_std_in(clean, covariance, spec) -> float:
    """The bound on the position's standard deviation (module docstring) for frames whose
    noise-free part is ``clean`` (frames, 2, window) and whose noise is ``covariance``: its
    stationary covariance ``covariance[p][q][k] = E[n_p(i + k) n_q(i)]`` [codes^2] (2, 2,
    window), or a ``numerics.gls`` noise model."""
    return gls.position_bound_in(np.asarray(clean).mean(axis=0), covariance,
                                 spec.carrier_hz / spec.sample_rate_hz, spec.r_max,
                                 spec.stroke_in)


def linear_functionals(clean_mean, spec, noise_model) -> dict:
    """{name: weights h (2n) [in per code]}: the first-order position error h' [e_a; e_b] of
    the synchronous fit and of the whitened fit (designed with ``noise_model``)."""
    n = clean_mean.shape[1]
    cps = spec.carrier_hz / spec.sample_rate_hz
    (va, vb), phase = gls.carrier_of(clean_mean, cps)
    ga, gb = gls.position_gradient(va, vb, spec.r_max, spec.stroke_in)
    # the common phase in the (cos, sin) basis: V sin(wk + p) = V sin p cos + V cos p sin
    u = np.array([math.sin(phase), math.cos(phase)])
    ols = fit_operator(n, cps, True)[1:]
    op = noise_model.operator(NOISE_POSITION_IN, n, 1, cps)
    return {"synchronous": np.concatenate([ga * (u @ ols), gb * (u @ ols)]),
            "whitened": ga * (u @ op[:2]) + gb * (u @ op[2:])}


def noise_point(item) -> dict:
    """Every estimator's spread at one noise level over its seeds, beside the bound."""
    level_v, base, seeds, frames = item
    acq = study_acquisition(base, level_v)
    est = at_rest(acq, NOISE_POSITION_IN, frames, seeds)
    clean = codes_at_rest(study_acquisition(base), NOISE_POSITION_IN, frames + SETTLE_FRAMES,
                          seeds)[:, SETTLE_FRAMES:]
    noisy = codes_at_rest(acq, NOISE_POSITION_IN, frames + SETTLE_FRAMES,
                          seeds)[:, SETTLE_FRAMES:]
    out = {"noise_vrms": level_v, "seeds": list(seeds), "frames": frames,
           "adc_noise_codes_rms": float(np.sqrt(np.mean((noisy - clean) ** 2))),
           "std_in": {}, "std_in_ci95": {}, "effective_samples": {}, "mean_in": {},
           "crb_std_in": None, "exact_std_in": {}}
    for name, e in est.items():
        s = std_interval(e[np.isfinite(e).all(axis=1)])
        out["std_in"][name], out["std_in_ci95"][name] = s["std"], s["ci"]
        out["effective_samples"][name] = s["effective_samples"]
        out["mean_in"][name] = float(np.nanmean(e))
    if level_v > 0:
        spec = acq.frame_spec()
        mean = clean.reshape(-1, *clean.shape[2:]).mean(axis=0)
        n = mean.shape[1]
        r = spec.noise_model.covariance(NOISE_POSITION_IN, n)
        out["crb_std_in"] = cramer_rao_std_in(
            mean[None], spec.noise_model.markov(NOISE_POSITION_IN, n), spec)
        out["exact_std_in"] = {n: gls.linear_std_in(h, r) for n, h in
                               linear_functionals(mean, spec, spec.noise_model).items()}
    return out


#: Wrong covariances the whitened fit may be designed with: (label, what changes).
MISMATCHES = (
    ("white (the synchronous fit)", None),
    ("designed at 0 in", dict(position_in=0.0)),
    ("designed at -4 in", dict(position_in=-4.0)),
    ("designed at 0.238 Vrms", dict(rms_v=0.238)),
    ("independent channels", dict(channels="independent")),
    ("series-voltage injection", dict(injection="series_voltage")),
)


def covariance_mismatch(base, levels, position_in: float = NOISE_POSITION_IN) -> list[dict]:
    """The exact first-order standard deviation, over the bound, of the whitened fit at
    ``position_in`` designed with each covariance of ``MISMATCHES`` while the chain's noise
    is the model's at each of ``levels`` (0 excluded)."""
    clean = codes_at_rest(study_acquisition(base), position_in, 4 + SETTLE_FRAMES,
                          [0])[0, SETTLE_FRAMES:].mean(axis=0)
    n = clean.shape[1]
    chains = [study_acquisition(base, level) for level in levels]
    specs = [acq.frame_spec() for acq in chains]
    true = [spec.noise_model.covariance(position_in, n) for spec in specs]
    bounds = [cramer_rao_std_in(clean[None], spec.noise_model.markov(position_in, n), spec)
              for spec in specs]
    rows = []
    for label, change in MISMATCHES:
        ratios = []
        for acq, spec, r, bound in zip(chains, specs, true, bounds):
            if change is None:
                h = linear_functionals(clean, spec, spec.noise_model)["synchronous"]
            else:
                noise = replace(acq.noise, **{k: v for k, v in change.items()
                                              if k != "position_in"})
                model = _Designed(ChainNoise.of(replace(acq, noise=noise)),
                                  change.get("position_in", position_in))
                h = linear_functionals(clean, spec, model)["whitened"]
            ratios.append(gls.linear_std_in(h, r) / bound)
        rows.append({"design": label, "ratio_to_bound": ratios})
    return rows


class _Designed:
    """A noise model whose operator is always the one designed at ``position_in``."""

    def __init__(self, model, position_in):
        self.model, self.position_in = model, position_in

    def operator(self, _position_in, n, decimation, cps):
        return self.model.operator(self.position_in, n, decimation, cps)


# --------------------------------------------------------------------------- dynamics

def sine_point(item) -> dict:
    freq_hz, base = item
    acq = study_acquisition(base)
    period = acq.frame_period_s
    cycles = max(5, int(math.ceil(0.2 * freq_hz)))
    duration = 0.05 + cycles / freq_hz
    frames = int(math.ceil(duration / period))
    t = np.linspace(0.0, (frames + 2) * period, 40 * (frames + 2) + 1)
    x = SINE_AMPLITUDE_IN * np.sin(2.0 * math.pi * freq_hz * t)
    traj = PiecewisePolynomial.CubicHermite(t, x[None, :], (2.0 * math.pi * freq_hz
           * SINE_AMPLITUDE_IN * np.cos(2.0 * math.pi * freq_hz * t))[None, :])
    est, times = chain_estimates(acq, traj, frames, 0.0)
    keep = times >= 0.05
    tk = times[keep]
    m = np.column_stack([np.sin(2 * math.pi * freq_hz * tk), np.cos(2 * math.pi * freq_hz * tk),
                         np.ones_like(tk)])
    out = {"freq_hz": freq_hz}
    for name, e in est.items():
        (s, c, _), *_ = np.linalg.lstsq(m, e[keep], rcond=None)
        h = complex(s, c) / SINE_AMPLITUDE_IN
        out[name] = {"gain_db": 20 * math.log10(abs(h)), "phase_deg": math.degrees(
            math.atan2(h.imag, h.real))}
    return out


def bandwidth(freqs, gains_db):
    """(-3 dB frequency interpolated in log f between the sampled frequencies that bracket
    the first crossing, [f_low, f_high]) or (None, None) when every sampled gain is above
    -3 dB (the bandwidth is then above the highest sampled frequency)."""
    for i, g in enumerate(gains_db):
        if g < -3.0:
            if i == 0:
                return None, [0.0, freqs[0]]
            f0, f1, g0 = freqs[i - 1], freqs[i], gains_db[i - 1]
            frac = (g0 + 3.0) / (g0 - g)
            return float(f0 * (f1 / f0) ** frac), [f0, f1]
    return None, None


# --------------------------------------------------------------------------- sensitivities

def sensitivity_point(item) -> dict:
    (label, paths, quadrature), base = item
    acq = study_acquisition(update(base, paths))
    nominal = study_acquisition(base)
    spec = nominal.frame_spec()          # the demodulators assume the nominal carrier

    def add_quadrature(codes, times):
        # 0.1 % of the full-scale carrier amplitude at the ADC, in quadrature
        amp = 0.001 * spec.full_scale_code / 2.0
        for k, tk in enumerate(times):
            tw = window_times(nominal, tk)
            codes[k] += amp * np.cos(2.0 * math.pi * spec.carrier_hz * tw)
        return codes

    est, _ = chain_estimates(acq, NOISE_POSITION_IN, 6, NOISE_POSITION_IN, spec,
                             add_quadrature if quadrature else None)
    return {"label": label, **{n: float(np.mean(e)) for n, e in est.items()}}


def _get(base, path):
    from drake_lvdt.config_io import get_path
    return get_path(base, path)


SENSITIVITIES = (
    ("nominal", {}, False),
    ("excitation +10 %", {"acquisition.lvdt.excitation_rms_v": 1.10}, False),
    ("excitation -10 %", {"acquisition.lvdt.excitation_rms_v": 0.90}, False),
    ("frequency +5 %", {"acquisition.lvdt.excitation_hz": 1.05}, False),
    ("frequency -5 %", {"acquisition.lvdt.excitation_hz": 0.95}, False),
    ("quadrature null 0.1 % FS", {}, True),
)


def sensitivity_items(base) -> list:
    """The sensitivities' changes, relative to the base's values."""
    return [((label, {p: f * float(_get(base, p)) for p, f in change.items()}, quad), base)
            for label, change, quad in SENSITIVITIES]


def phase_sensitivity_pct_fs_per_deg(name: str, base=None, offset_deg: float = 10.0):
    """Slope of the estimate at 2 in against the switch's phase error [% FS / deg], for an
    entry with a fixed phase reference (``phase_compensation_deg``); None for the others."""
    from drake_lvdt.demod.analog import matched_phase_rad

    params = DEMODULATORS.default(name)
    if "phase_compensation_deg" not in params.__dataclass_fields__:
        return None
    acq = study_acquisition(default_base() if base is None else base)
    matched = math.degrees(matched_phase_rad(acq))
    est = []
    for sign in (1.0, -1.0):
        own = replace(acq, demod=replace(params, phase_compensation_deg=matched
                                         + sign * offset_deg))
        codes, _ = chain_codes(own, NOISE_POSITION_IN, 6)
        est.append(float(np.mean(demodulate_frames(
            codes, own.frame_spec(), own.demod, own.frame_period_s, NOISE_POSITION_IN))))
    return (est[0] - est[1]) / (2.0 * offset_deg) / FULL_SCALE_IN * 100.0


# --------------------------------------------------------------------------- cost

def cost_us_per_frame(base=None, repeats: int = COST_REPEATS, frames: int = COST_FRAMES) -> dict:
    """{name: {"median", "min", "max", "repeats"}} microseconds per frame of
    ``demodulate_frames`` on ``frames`` frames at 0.238 Vrms, after one untimed call (the
    caches: compiled kernels, the whitened fit's operators)."""
    acq = study_acquisition(default_base() if base is None else base, NOISY_BIAS_VRMS)
    out = {}
    for name in DEMODULATORS.names():
        params = DEMODULATORS.default(name)
        own = replace(acq, demod=params) if is_analog(name) else acq
        codes = codes_at_rest(own, NOISE_POSITION_IN, frames, [0])[0]
        spec = own.frame_spec()
        demodulate_frames(codes, spec, params, acq.frame_period_s, NOISE_POSITION_IN)
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            demodulate_frames(codes, spec, params, acq.frame_period_s, NOISE_POSITION_IN)
            times.append(1e6 * (time.perf_counter() - start) / len(codes))
        out[name] = {"median": float(np.median(times)), "min": float(min(times)),
                     "max": float(max(times)), "repeats": repeats}
    return out


def operations(base=None) -> dict:
    """{name: {"flops", "transcendental"}} per frame of each demodulator's
    ``operations_per_frame`` for the base's window (None where it gives none)."""
    acq = study_acquisition(default_base() if base is None else base)
    window = acq.schedule.window_slice(0)
    out = {}
    for name in DEMODULATORS.names():
        params = DEMODULATORS.default(name)
        n = len(range(window.start, window.stop, params.decimation))
        out[name] = params.operations_per_frame(acq.frame_spec(), n)
    return out


# --------------------------------------------------------------------------- the study

def _levels_seeds(levels, seeds: int) -> list:
    """Disjoint seeds per noise level: level j gets j * seeds .. (j + 1) * seeds - 1."""
    return [list(range(j * seeds, (j + 1) * seeds)) for j in range(len(levels))]


def run_demod_study(out: Path, jobs: int = 1, progress: bool = True, quick: bool = False,
                    base: LoopConfig | None = None, seeds: int = NOISE_SEEDS,
                    frames: int = NOISE_FRAMES):
    """All parts (module docstring) about ``base`` (default ``default_base()``); writes
    demod_study.json / .md and a figure."""
    base = default_base() if base is None else base
    check_study_base(base)
    check_int_at_least("seeds", seeds, 2)
    check_int_at_least("frames", frames, 2)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    positions = STATIC_POSITIONS_IN[::4] if quick else STATIC_POSITIONS_IN
    levels = NOISE_LEVELS_V[::2] if quick else NOISE_LEVELS_V
    freqs = FREQUENCIES_HZ[3::3] if quick else FREQUENCIES_HZ   # quick: 10 and 70 Hz
    level_seeds = _levels_seeds(levels, seeds)
    bias_seeds = list(range(len(levels) * seeds, (len(levels) + 1) * seeds))
    noisy_levels = [v for v in levels if v > 0]
    static = run_all(static_point, [(p, base, bias_seeds, noisy_levels) for p in positions],
                     jobs, progress, desc="static positions")
    noise = run_all(noise_point, [(v, base, s, frames) for v, s in zip(levels, level_seeds)],
                    jobs, progress, desc="noise levels")
    sines = run_all(sine_point, [(f, base) for f in freqs], jobs, progress,
                    desc="sine frequencies")
    sens = run_all(sensitivity_point, sensitivity_items(base), jobs, progress,
                   desc="sensitivities")
    result = {"algorithms": {}, "positions_in": list(positions), "noise_vrms": list(levels),
              "designed_noise_vrms": noisy_levels,
              "frequencies_hz": list(freqs), "sensitivities": sens, "noise": noise,
              "seeds": seeds, "frames": frames, "noise_seeds": level_seeds,
              "noisy_bias_vrms": NOISY_BIAS_VRMS, "noisy_bias_seeds": bias_seeds,
              "covariance_mismatch": covariance_mismatch(base, [v for v in levels if v > 0]),
              "ci_method": "chi-square, effective sample size from the frames' lag-1..5 "
                           "autocorrelation (numerics.sampling)"}
    cost, ops = cost_us_per_frame(base), operations(base)
    for name in DEMODULATORS.names():
        result["algorithms"][name] = _algorithm(name, static, noise, sines, sens, freqs,
                                                 base, cost[name], ops[name])
    (out / "demod_study.json").write_text(json.dumps(result, indent=1) + "\n")
    md = markdown(result)
    (out / "demod_study.md").write_text(md)
    figure(result, out / "demod_study.png")
    return result, md


def _algorithm(name, static, noise, sines, sens, freqs, base, cost, ops) -> dict:
    true = np.array([s["position_in"] for s in static])
    est = np.array([s["clean"][name] for s in static])
    bias = (est - true) / FULL_SCALE_IN * 100.0
    fit = np.polyval(np.polyfit(true, est, 1), true)
    noisy = [mean_interval((np.array(s["noisy_seed_means"][name]) - s["position_in"])
                           / FULL_SCALE_IN * 100.0) for s in static]
    dithered = true + np.array([b["mean"] for b in noisy]) / 100.0 * FULL_SCALE_IN
    dithered_fit = np.polyval(np.polyfit(true, dithered, 1), true)
    worst = max(range(len(noisy)), key=lambda i: abs(noisy[i]["mean"]))
    designed = None if is_analog(name) else [
        float(np.max(np.abs(np.array([s["designed"][v][name] for s in static]) - true)))
        / FULL_SCALE_IN * 100.0 for v in static[0]["designed"]]
    gains = [s[name]["gain_db"] for s in sines]
    phases = [s[name]["phase_deg"] for s in sines]
    bw, bracket = bandwidth(freqs, gains)
    crb = [n["crb_std_in"] for n in noise]
    std = [n["std_in"][name] for n in noise]
    ci = [n["std_in_ci95"][name] for n in noise]
    nominal = sens[0]
    return {
        "bias_pct_fs_max": float(np.max(np.abs(bias))),
        "linearity_pct_fs": float(np.max(np.abs(est - fit)) / FULL_SCALE_IN * 100.0),
        "designed_bias_pct_fs_max": designed,
        "noisy_linearity_pct_fs": float(np.max(np.abs(dithered - dithered_fit))
                                        / FULL_SCALE_IN * 100.0),
        "noisy_bias_pct_fs": [b["mean"] for b in noisy],
        "noisy_bias_pct_fs_ci95": [b["ci"] for b in noisy],
        "noisy_bias_pct_fs_max": noisy[worst]["mean"],
        "noisy_bias_pct_fs_max_ci95": noisy[worst]["ci"],
        "noise_std_in": std, "noise_std_in_ci95": ci, "crb_std_in": crb,
        "noise_effective_samples": [n["effective_samples"][name] for n in noise],
        "efficiency": [None if b is None else s / b for s, b in zip(std, crb)],
        "efficiency_ci95": [None if b is None else [c[0] / b, c[1] / b]
                            for c, b in zip(ci, crb)],
        "exact_efficiency": [None if b is None or name not in n["exact_std_in"] else
                             n["exact_std_in"][name] / b for n, b in zip(noise, crb)],
        "noise_vrms": [n["noise_vrms"] for n in noise],
        "bandwidth_hz": bw, "bandwidth_bracket_hz": bracket,
        # group delay from the phase at the lowest frequency: -phase / (360 f)
        "group_delay_ms": -phases[0] / (360.0 * freqs[0]) * 1e3,
        "phase_sensitivity_pct_fs_per_deg": phase_sensitivity_pct_fs_per_deg(name, base),
        "us_per_frame": cost["median"], "us_per_frame_range": [cost["min"], cost["max"]],
        "cost_repeats": cost["repeats"],
        "flops_per_frame": None if ops is None else ops["flops"],
        "transcendental_per_frame": None if ops is None else ops["transcendental"],
        "gain_db": gains, "phase_deg": phases, "bias_pct_fs": bias.tolist(),
        "sensitivity_pct_fs": {s["label"]: (s[name] - nominal[name]) / FULL_SCALE_IN
                               * 100.0 for s in sens[1:]},
    }


# --------------------------------------------------------------------------- report

def _num(v, spec: str) -> str:
    """``v`` formatted, or "-" where it does not apply (None or NaN)."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, spec)


def _ratio(a, i) -> str:
    e, c = a["efficiency"][i], a["efficiency_ci95"][i]
    return "-" if e is None else f"{e:.3f} [{c[0]:.3f}, {c[1]:.3f}]"


def _bandwidth_cell(a, freqs) -> str:
    if a["bandwidth_hz"] is not None:
        lo, hi = a["bandwidth_bracket_hz"]
        return f"{a['bandwidth_hz']:.0f} ({lo:g}-{hi:g})"
    if a["bandwidth_bracket_hz"] is not None:
        return f"< {freqs[0]:g}"
    return f"> {max(freqs):g}"


def findings(r: dict) -> list[str]:
    """The statements the intervals support (and only those)."""
    names = list(r["algorithms"])
    levels = [i for i, v in enumerate(r["noise_vrms"]) if v > 0]
    span = f"{r['noise_vrms'][levels[0]]:g}-{r['noise_vrms'][levels[-1]]:g} Vrms"
    out = []
    for n in names:
        a = r["algorithms"][n]
        ci = [a["efficiency_ci95"][i] for i in levels]
        if is_analog(n):
            out.append(f"`{n}` reads DC levels, not the carrier samples: its noise is "
                       f"{min(c[0] for c in ci):.2f}x or more the carrier samples' bound "
                       "(lower ends of the intervals).")
        elif all(c[1] <= 1.10 for c in ci) and all(a["efficiency"][i] <= 1.05 for i in levels):
            out.append(f"`{n}` is efficient at every level ({span}): pooled std / bound "
                       f"<= 1.05 with the upper end of its 95 % interval <= 1.10.")
        elif all(c[0] > 1.0 for c in ci):
            out.append(f"`{n}` is above the bound at every level ({span}; lower ends >= "
                       f"{min(c[0] for c in ci):.2f}).")
    if "whitened" in names and "synchronous" in names:
        w, s = r["algorithms"]["whitened"], r["algorithms"]["synchronous"]
        below = [r["noise_vrms"][i] for i in levels
                 if w["noise_std_in_ci95"][i][1] < s["noise_std_in_ci95"][i][0]]
        if below:
            out.append("`whitened` is below `synchronous` (disjoint intervals) at "
                       + ", ".join(f"{v:g}" for v in below) + " Vrms.")
    for n in names:
        a = r["algorithms"][n]
        ci = a["noisy_bias_pct_fs_max_ci95"]
        if ci is not None and (ci[0] > 0.0 or ci[1] < 0.0):
            out.append(f"`{n}` is biased under {r['noisy_bias_vrms']:g} Vrms: "
                       f"{a['noisy_bias_pct_fs_max']:+.4f} % FS at its worst position "
                       f"(95 % interval {ci[0]:+.4f} to {ci[1]:+.4f}).")
    return out


def markdown(r: dict) -> str:
    names = list(r["algorithms"])
    freqs = r["frequencies_hz"]
    lines = ["# Demodulators in open loop through the real chain", "",
             "Worst-case ADC gain/offset errors; noise: Fig. 4.14's (current into both channel "
             "nodes, rms at the node), held 0.1 us; eq. 4.9's ratio calibrated to the LVDT's "
             f"0.50070. Full scale 5 in. {r['seeds']} seeds per noise level (independent per "
             f"level) x {r['frames']} frames; intervals 95 %, {r['ci_method']}.", "",
             "| demodulator | bias max [% FS] | linearity [% FS] | bias max as configured for "
             "noise, noise-free [% FS] | bias max at "
             f"{r['noisy_bias_vrms']:g} Vrms [% FS] | linearity at {r['noisy_bias_vrms']:g} "
             "Vrms [% FS] | -3 dB bandwidth [Hz] | group delay [ms] "
             "| cost [us/frame] median (range) | float ops / frame |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for n in names:
        a = r["algorithms"][n]
        ci = a["noisy_bias_pct_fs_max_ci95"]
        noisy = f"{a['noisy_bias_pct_fs_max']:+.4f}" + (
            "" if ci is None else f" [{ci[0]:+.4f}, {ci[1]:+.4f}]")
        lo, hi = a["us_per_frame_range"]
        ops = "-" if a["flops_per_frame"] is None else (
            f"{a['flops_per_frame']:,} + {a['transcendental_per_frame']} transc.")
        designed = "-" if a["designed_bias_pct_fs_max"] is None else \
            f"{max(a['designed_bias_pct_fs_max']):.4f}"
        lines.append(f"| {n} | {a['bias_pct_fs_max']:.4f} | {a['linearity_pct_fs']:.4f} | "
                     f"{designed} | {noisy} | {a['noisy_linearity_pct_fs']:.4f} | "
                     f"{_bandwidth_cell(a, freqs)} | {a['group_delay_ms']:.2f} | "
                     f"{a['us_per_frame']:.0f} ({lo:.0f}-{hi:.0f}) | {ops} |")
    lines += ["", "Noise at 2 in: pooled standard deviation of the estimate over the seeds "
              "[in], 95 % interval in brackets, beside the Cramer-Rao bound for the same "
              "samples and noise (analog demodulators: the bound of the carrier samples, "
              "which they do not read).", "",
              "| noise [Vrms] | at the ADC [codes rms] | CRB [in] | "
              + " | ".join(names) + " |", "|---|---|---|" + "---|" * len(names)]
    for i, n in enumerate(r["noise"]):
        cells = [f"{n['std_in'][a]:.3e} [{n['std_in_ci95'][a][0]:.3e}, "
                 f"{n['std_in_ci95'][a][1]:.3e}]" for a in names]
        lines.append(f"| {n['noise_vrms']:.3f} | {n['adc_noise_codes_rms']:.1f} | "
                     f"{_num(n['crb_std_in'], '.3e')} | " + " | ".join(cells) + " |")
    lines += ["", "Efficiency: pooled std / bound [95 % interval]; the linear estimators' exact "
              "first-order value under the model's covariance in the last columns.", "",
              "| noise [Vrms] | " + " | ".join(names) + " | synchronous exact | whitened exact |",
              "|---|" + "---|" * (len(names) + 2)]
    for i, v in enumerate(r["noise_vrms"]):
        if v == 0:
            continue
        exact = [_num(r["algorithms"][k]["exact_efficiency"][i], ".4f") if k in names else "-"
                 for k in ("synchronous", "whitened")]
        lines.append(f"| {v:.3f} | " + " | ".join(_ratio(r["algorithms"][a], i) for a in names)
                     + " | " + " | ".join(exact) + " |")
    mis = r["covariance_mismatch"]
    lv = [v for v in r["noise_vrms"] if v > 0]
    lines += ["", f"What a wrong covariance costs the whitened fit at {NOISE_POSITION_IN:g} in: "
              "exact first-order std / bound under the chain's covariance.", "",
              "| designed with | " + " | ".join(f"{v:g} Vrms" for v in lv) + " |",
              "|---|" + "---|" * len(lv)]
    for m in mis:
        lines.append(f"| {m['design']} | " + " | ".join(f"{x:.4f}" for x in m["ratio_to_bound"])
                     + " |")
    lines += ["", "Sensitivities at 2 in [% FS]:", "",
              "| change | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for s in r["sensitivities"][1:]:
        lines.append(f"| {s['label']} | " + " | ".join(
            _num(r["algorithms"][a]["sensitivity_pct_fs"][s["label"]], "+.4f") for a in names)
            + " |")
    lines.append("| phase error [% FS / deg] | " + " | ".join(
        _num(r["algorithms"][a]["phase_sensitivity_pct_fs_per_deg"], "+.5f") for a in names)
        + " |")
    lines += ["", "Dynamics: gain [dB] / phase [deg] of the estimate against the true rod at "
              "the output instant.", "",
              "| f [Hz] | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for i, f in enumerate(freqs):
        lines.append(f"| {f:g} | " + " | ".join(
            f"{_num(r['algorithms'][a]['gain_db'][i], '+.2f')} / "
            f"{_num(r['algorithms'][a]['phase_deg'][i], '+.1f')}" for a in names) + " |")
    lines += ["", "What the intervals support:", ""] + [f"- {s}" for s in findings(r)]
    return "\n".join(lines) + "\n"


def figure(r: dict, path: Path):
    from drake_lvdt.plots import save, subplots

    fig, ax = subplots(2, 2, figsize=(13, 8))
    (bias_ax, eff_ax), (gain_ax, phase_ax) = ax
    levels = [i for i, v in enumerate(r["noise_vrms"]) if v > 0]
    for n, a in r["algorithms"].items():
        entry = DEMODULATORS[n]
        bias_ax.plot(r["positions_in"], a["bias_pct_fs"], "o-", color=entry.color,
                     label=entry.label)
        x = [r["noise_vrms"][i] for i in levels]
        e = np.array([a["efficiency"][i] for i in levels])
        ci = np.array([a["efficiency_ci95"][i] for i in levels])
        eff_ax.errorbar(x, e, yerr=[e - ci[:, 0], ci[:, 1] - e], fmt="o-", color=entry.color,
                        capsize=3, ms=4)
        gain_ax.semilogx(r["frequencies_hz"], a["gain_db"], "o-", color=entry.color)
        phase_ax.semilogx(r["frequencies_hz"], a["phase_deg"], "o-", color=entry.color)
    eff_ax.axhline(1.0, color="k", ls="--", lw=1, label="Cramer-Rao bound")
    eff_ax.set_xscale("log")
    gain_ax.axhline(-3.0, color="0.5", ls=":", lw=1, label="-3 dB")
    bias_ax.set(xlabel="rod [in]", ylabel="bias [% FS]", title="static bias, noise-free")
    eff_ax.set(xlabel="injected noise [Vrms]", ylabel="pooled std / bound",
               title=f"noise at 2 in: efficiency, 95 % intervals ({r['seeds']} seeds per level)")
    gain_ax.set(xlabel="f [Hz]", ylabel="gain [dB]", title="dynamics: gain")
    phase_ax.set(xlabel="f [Hz]", ylabel="phase [deg]", title="dynamics: phase")
    for a in ax.ravel():
        a.grid(alpha=0.3)
    bias_ax.legend(fontsize=7)
    eff_ax.legend(fontsize=7)
    gain_ax.legend(fontsize=7)
    return save(fig, path)


# --- the command --------------------------------------------------------------------------

class DemodStudy(Study, name="demod-study",
                 help="every demodulator in open loop through the real chain: bias, linearity, "
                      "noise beside the Cramer-Rao bound, dynamics, sensitivities, cost"):
    """Every demodulator in open loop through the real chain."""

    def add_arguments(self, p) -> None:
        p.add_argument("--out", default="results/demod_study", help="output folder")
        p.add_argument("--jobs", type=int, default=2, help="parallel processes")
        p.add_argument("--quick", action="store_true",
                       help="5 positions, 3 noise levels, 10 and 70 Hz")
        p.add_argument("--seeds", type=int, default=8,
                       help="independent seeds per noise level (>= 2)")
        add_config_options(p, condition=False)

    def run(self, args) -> int:
        base, out = seeded_study_start(args, default_base(), check_study_base)
        if out is None:
            return 0                                  # --dump-config
        _, md = run_demod_study(out, args.jobs, quick=args.quick, base=base, seeds=args.seeds)
        print(md)
        print(f"wrote {out / 'demod_study.json'}, {out / 'demod_study.md'} and "
              f"{out / 'demod_study.png'}")
        return 0
