"""``drake-lvdt demod-study``: every registered demodulator in open loop through the real chain.

The rod is driven by a prescribed motion instead of the loop (``open_loop.chain_codes``: the
front end, filter, range converter, both ADCs with the worst-case gain and offset errors of
Tables 4.7-4.11 and the chapter-4 text reading's noise), and the same frames are demodulated
by every estimator of ``DEMODULATORS``:

* **static**: 21 positions over the stroke (-5 to +5 in), noise-free; bias against the true
  rod and linearity (largest residual from the best straight line), % of full scale (5 in).
  Eq. 4.9's full-scale ratio is calibrated to the LVDT's (``base_acquisition``);
* **noise**: rod at 2 in, 0 to 1.12 Vrms injected; the estimate's standard deviation beside
  the Cramer-Rao bound for the same samples and the noise as it reaches the ADC (the
  injected-noise part of the codes, its auto- and cross-covariance between the two channels
  estimated from the frames; a sine per channel with unknown amplitude and offset and one
  unknown phase common to both, the position through eqs. 4.1 and 4.9). The bound is for
  unbiased estimators;
* **dynamics**: 0.1 in sines at 1 to 100 Hz; gain and phase of the estimate against the true
  rod at the instant the demodulator outputs it, the -3 dB bandwidth and the group delay at
  low frequency (the window's centroid against the output instant);
* **sensitivities**: the change of the estimate at 2 in for an excitation amplitude of
  +-10 %, an excitation frequency of +-5 % (the demodulators keep assuming the nominal
  carrier) and a quadrature null voltage of 0.1 % of full scale (a cos component added to
  both channels' codes; not for the analog demodulators, whose rectifiers see no ADC codes),
  in % of full scale. A primary-secondary phase shift matters only to an estimator with a
  fixed phase reference, the analog synchronous one: its switch is set +-10 deg off the
  matched phase (``phase_sensitivity_pct_fs_per_deg``, the slope). The others ignore the phase
  (Peak Detector, Oversampling/Averaging, the rectifiers) or estimate it in every frame
  (synchronous, tracking loop): None;
* **cost**: microseconds per frame of the digital part (``frame.demodulate_frames``) on this
  machine (an analog demodulator's is its readout: the mean of each window).
"""

from __future__ import annotations

import json
from dataclasses import replace
import math
import time
from pathlib import Path

import numpy as np
from pydrake.trajectories import PiecewisePolynomial
from scipy.linalg import cho_factor, cho_solve, toeplitz

from drake_lvdt.config import configure
from drake_lvdt.demod import DEMODULATORS, is_analog
from drake_lvdt.demod.frame import demodulate_frames
from drake_lvdt.frontends.frame import adc_noise_covariance
from drake_lvdt.sensor.lvdt import LvdtParams
from drake_lvdt.studies.chapter4 import READINGS
from drake_lvdt.studies.open_loop import chain_codes, estimator_chains, window_times
from drake_lvdt.studies.reference import WORST_ADC_ERRORS_LSB
from drake_lvdt.studies.runner import run_all

STATIC_POSITIONS_IN = tuple(np.linspace(-5.0, 5.0, 21))
NOISE_LEVELS_V = (0.0, 0.060, 0.120, 0.238, 0.595, 1.120)
FREQUENCIES_HZ = (1.0, 2.0, 5.0, 10.0, 20.0, 40.0, 70.0, 100.0)
SINE_AMPLITUDE_IN = 0.1
NOISE_POSITION_IN = 2.0
FULL_SCALE_IN = 5.0



def base_acquisition(noise_rms_v: float = 0.0, **paths):
    """The chain of the study: the loop's, with the worst-case ADC errors, the text reading's
    noise, and eq. 4.9's full-scale ratio calibrated to the LVDT's (0.50070, not the
    dissertation's 0.5, whose +0.14 % of position would hide every estimator's own bias)."""
    worst = {f"acquisition__adc__{k}": v for k, v in WORST_ADC_ERRORS_LSB.items()}
    paths.setdefault("acquisition__full_scale_ratio", LvdtParams().full_stroke_ratio)
    return configure(acquisition__noise__rms_v=noise_rms_v, **worst,
                     **READINGS["text"].paths("synchronous"), **paths).acquisition


def _estimates(codes, spec, x0_in: float, names, period_s: float) -> dict:
    """Each estimator's positions of consecutive frames ``period_s`` apart (a tracking one
    carries its state from frame to frame, starting locked at ``x0_in``)."""
    return {n: demodulate_frames(codes, spec, DEMODULATORS.default(n), period_s, x0_in)
            for n in names}


def chain_estimates(acq, rod, frames: int, x0_in: float, spec=None, edit=None):
    """({name: positions of the frames}, read times) of every estimator with the rod at
    ``rod`` (``open_loop.estimator_chains``: the digital ones on the codes of ``acq``'s
    chain, changed by ``edit(codes, times)`` if given, ``spec``: what they assume, default
    the chain's; each analog one on its own chain's, NaN where ``edit`` applies: it acts on
    the carrier)."""
    out = {}
    defaults = {n: DEMODULATORS.default(n) for n in DEMODULATORS.names()}
    for chain, names in estimator_chains(acq, defaults):
        codes, times = chain_codes(chain, rod, frames)
        analog = chain is not acq
        if edit is not None and not analog:
            codes = edit(codes, times)
        own = chain.frame_spec() if spec is None or analog else spec
        for name, est in _estimates(codes, own, x0_in, list(names),
                                    chain.frame_period_s).items():
            out[name] = np.full_like(est, np.nan) if edit is not None and analog else est
    return {n: out[n] for n in DEMODULATORS.names()}, times


def static_point(position_in: float) -> dict:
    est, _ = chain_estimates(base_acquisition(), position_in, 6, position_in)
    return {n: float(np.mean(e)) for n, e in est.items()}


def noise_point(level_v: float, frames: int = 60) -> dict:
    acq_clean, acq = base_acquisition(), base_acquisition(level_v)
    clean, _ = chain_codes(acq_clean, NOISE_POSITION_IN, frames)
    noisy, _ = chain_codes(acq, NOISE_POSITION_IN, frames)
    spec = acq.frame_spec()
    est, _ = chain_estimates(acq, NOISE_POSITION_IN, frames, NOISE_POSITION_IN)
    out = {"noise_vrms": level_v,
           "adc_noise_codes_rms": float(np.sqrt(np.mean((noisy - clean) ** 2))),
           "std_in": {n: float(np.nanstd(e)) for n, e in est.items()},
           "mean_in": {n: float(np.nanmean(e)) for n, e in est.items()}}
    out["crb_std_in"] = (cramer_rao_std_in(
        clean, chain_noise_covariance(acq, NOISE_POSITION_IN, clean.shape[2]), spec)
        if level_v > 0 else 0.0)
    return out


def chain_noise_covariance(acq, position_in: float, n: int) -> np.ndarray:
    """(2, 2, n) noise covariance [codes^2] at the ADC of the chain ``acq`` with the rod at
    ``position_in``: the injected noise through the circuit
    (``frontends.frame.adc_noise_covariance``) plus the converters' own white part
    (quantisation, 1/12 LSB^2, and internal noise) at lag 0."""
    r = adc_noise_covariance(acq, position_in / acq.lvdt.stroke_in, n)
    white = 1.0 / 12.0 + acq.adc[0].internal_noise_lsb_rms ** 2
    r[0, 0, 0] += white
    r[1, 1, 0] += white
    return r


def cramer_rao_std_in(clean, covariance, spec) -> float:
    """The bound on the position's standard deviation (module docstring) for frames whose
    noise-free part is ``clean`` (frames, 2, window) and whose noise has the stationary
    covariance ``covariance[p][q][k] = E[n_p(i + k) n_q(i)]`` [codes^2], (2, 2, window)."""
    n = clean.shape[2]
    t = np.arange(n) / spec.sample_rate_hz
    w = 2.0 * math.pi * spec.carrier_hz
    # Noise-free fit per channel: amplitude and phase of the mean clean frame. Both
    # secondaries carry the carrier at one phase (Table 2.4: 7.55 deg each), so the model has
    # five unknowns: the two amplitudes, the common phase and the two offsets.
    mean = clean.mean(axis=0)
    design = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones(n)])
    amps, phases = [], []
    for c in range(2):
        (s, k, _), *_ = np.linalg.lstsq(design, mean[c], rcond=None)
        amps.append(math.hypot(s, k))
        phases.append(math.atan2(k, s))
    phase = 0.5 * (phases[0] + phases[1])
    j = np.zeros((2 * n, 5))          # [A_a, A_b, phase, offset_a, offset_b]
    for c in range(2):
        rows = slice(c * n, (c + 1) * n)
        j[rows, c] = np.sin(w * t + phase)
        j[rows, 2] = amps[c] * np.cos(w * t + phase)
        j[rows, 3 + c] = 1.0
    # block (p, q) holds E[x_p(i) x_q(j)]: Toeplitz with first column r[p][q], first row
    # r[q][p]
    r = covariance
    sigma = np.block([[toeplitz(r[0, 0], r[0, 0]), toeplitz(r[0, 1], r[1, 0])],
                      [toeplitz(r[1, 0], r[0, 1]), toeplitz(r[1, 1], r[1, 1])]])
    sigma += 1e-9 * np.trace(sigma) / sigma.shape[0] * np.eye(sigma.shape[0])
    fim = j.T @ cho_solve(cho_factor(sigma), j)
    crb = np.linalg.inv(fim)
    va, vb = amps
    scale = spec.stroke_in / spec.r_max
    g = np.zeros(5)
    g[0] = scale * 2.0 * vb / (va + vb) ** 2
    g[1] = -scale * 2.0 * va / (va + vb) ** 2
    return float(math.sqrt(g @ crb @ g))


def sine_point(freq_hz: float) -> dict:
    acq = base_acquisition()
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
    est = {n: e[keep] for n, e in est.items()}
    tk = times[keep]
    m = np.column_stack([np.sin(2 * math.pi * freq_hz * tk), np.cos(2 * math.pi * freq_hz * tk),
                         np.ones_like(tk)])
    out = {"freq_hz": freq_hz}
    for name, e in est.items():
        (s, c, _), *_ = np.linalg.lstsq(m, e, rcond=None)
        h = complex(s, c) / SINE_AMPLITUDE_IN
        out[name] = {"gain_db": 20 * math.log10(abs(h)), "phase_deg": math.degrees(
            math.atan2(h.imag, h.real))}
    return out


def sensitivity_point(item) -> dict:
    label, paths, quadrature = item
    acq = base_acquisition(**paths)
    nominal = base_acquisition()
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


SENSITIVITIES = (
    ("nominal", {}, False),
    ("excitation +10 %", {"acquisition__lvdt__excitation_rms_v": 7.7}, False),
    ("excitation -10 %", {"acquisition__lvdt__excitation_rms_v": 6.3}, False),
    ("frequency +5 %", {"acquisition__lvdt__excitation_hz": 3150.0}, False),
    ("frequency -5 %", {"acquisition__lvdt__excitation_hz": 2850.0}, False),
    ("quadrature null 0.1 % FS", {}, True),
)


def phase_sensitivity_pct_fs_per_deg(name: str, offset_deg: float = 10.0):
    """Slope of the estimate at 2 in against the switch's phase error [% FS / deg], for an
    entry with a fixed phase reference (``phase_compensation_deg``); None for the others."""
    from drake_lvdt.demod.analog import matched_phase_rad

    params = DEMODULATORS.default(name)
    if "phase_compensation_deg" not in params.__dataclass_fields__:
        return None
    acq = base_acquisition()
    matched = math.degrees(matched_phase_rad(acq))
    est = []
    for sign in (1.0, -1.0):
        own = replace(acq, demod=replace(params, phase_compensation_deg=matched
                                         + sign * offset_deg))
        codes, _ = chain_codes(own, NOISE_POSITION_IN, 6)
        est.append(float(np.mean(_estimates(codes, own.frame_spec(), NOISE_POSITION_IN,
                                            [name], own.frame_period_s)[name])))
    return (est[0] - est[1]) / (2.0 * offset_deg) / FULL_SCALE_IN * 100.0


def cost_us_per_frame(repeats: int = 3) -> dict:
    acq = base_acquisition(0.238)
    out = {}
    for name in DEMODULATORS.names():
        params = DEMODULATORS.default(name)
        own = replace(acq, demod=params) if is_analog(name) else acq
        codes, _ = chain_codes(own, NOISE_POSITION_IN, 20)
        spec = own.frame_spec()
        best = math.inf
        for _ in range(repeats):
            start = time.perf_counter()
            demodulate_frames(codes, spec, params, acq.frame_period_s, NOISE_POSITION_IN)
            best = min(best, (time.perf_counter() - start) / len(codes))
        out[name] = 1e6 * best
    return out


def run_demod_study(out: Path, jobs: int = 1, progress: bool = True, quick: bool = False):
    """All parts (module docstring); writes demod_study.json / .md and a figure."""
    out = Path(out)
    positions = STATIC_POSITIONS_IN[::4] if quick else STATIC_POSITIONS_IN
    levels = NOISE_LEVELS_V[::2] if quick else NOISE_LEVELS_V
    freqs = FREQUENCIES_HZ[3::3] if quick else FREQUENCIES_HZ   # quick: 10 and 70 Hz
    static = run_all(static_point, positions, jobs, progress, desc="static positions")
    noise = run_all(noise_point, levels, jobs, progress, desc="noise levels")
    sines = run_all(sine_point, freqs, jobs, progress, desc="sine frequencies")
    sens = run_all(sensitivity_point, SENSITIVITIES, jobs, progress, desc="sensitivities")
    cost = cost_us_per_frame()
    result = {"algorithms": {}, "positions_in": list(positions), "noise_vrms": list(levels),
              "frequencies_hz": list(freqs), "sensitivities": sens, "noise": noise}
    true = np.array(positions)
    nominal = sens[0]
    for name in DEMODULATORS.names():
        est = np.array([s[name] for s in static])
        bias = (est - true) / FULL_SCALE_IN * 100.0
        fit = np.polyval(np.polyfit(true, est, 1), true)
        gains = [s[name]["gain_db"] for s in sines]
        phases = [s[name]["phase_deg"] for s in sines]
        below = [f for f, g in zip(freqs, gains) if g < -3.0]
        # group delay from the phase at the lowest frequency: -phase / (360 f)
        delay_ms = -phases[0] / (360.0 * freqs[0]) * 1e3
        result["algorithms"][name] = {
            "bias_pct_fs_max": float(np.max(np.abs(bias))),
            "linearity_pct_fs": float(np.max(np.abs(est - fit)) / FULL_SCALE_IN * 100.0),
            "noise_std_in": [n["std_in"][name] for n in noise],
            "crb_std_in": [n["crb_std_in"] for n in noise],
            "noise_vrms": list(levels),
            "bandwidth_hz": below[0] if below else None,
            "group_delay_ms": delay_ms,
            "phase_sensitivity_pct_fs_per_deg": phase_sensitivity_pct_fs_per_deg(name),
            "us_per_frame": cost[name],
            "gain_db": gains, "phase_deg": phases, "bias_pct_fs": bias.tolist(),
            "sensitivity_pct_fs": {s["label"]: (s[name] - nominal[name]) / FULL_SCALE_IN
                                   * 100.0 for s in sens[1:]},
        }
    (out / "demod_study.json").write_text(json.dumps(result, indent=1) + "\n")
    md = markdown(result)
    (out / "demod_study.md").write_text(md)
    figure(result, out / "demod_study.png")
    return result, md


def markdown(r: dict) -> str:
    names = list(r["algorithms"])
    lines = ["# Demodulators in open loop through the real chain", "",
             "Worst-case ADC gain/offset errors; noise: Fig. 4.14's (current into both channel "
             "nodes, rms at the node), held 0.1 us; eq. 4.9's ratio calibrated to the LVDT's "
             "0.50070. Full scale 5 in.", "",
             "| demodulator | bias max [% FS] | linearity [% FS] | -3 dB bandwidth [Hz] | "
             "group delay [ms] | cost [us/frame] |", "|---|---|---|---|---|---|"]
    for n in names:
        a = r["algorithms"][n]
        bw = "> 100" if a["bandwidth_hz"] is None else f"{a['bandwidth_hz']:g}"
        lines.append(f"| {n} | {a['bias_pct_fs_max']:.4f} | {a['linearity_pct_fs']:.4f} | {bw} "
                     f"| {a['group_delay_ms']:.2f} | {a['us_per_frame']:.0f} |")
    lines += ["", "Noise at 2 in: standard deviation of the estimate [in] beside the Cramer-Rao "
              "bound for the same samples and noise.", "",
              "| noise [Vrms] | at the ADC [codes rms] | CRB [in] | "
              + " | ".join(names) + " |", "|---|---|---|" + "---|" * len(names)]
    for i, n in enumerate(r["noise"]):
        cells = [f"{n['std_in'][a]:.2e}" for a in names]
        lines.append(f"| {n['noise_vrms']:.3f} | {n['adc_noise_codes_rms']:.1f} | "
                     f"{n['crb_std_in']:.2e} | " + " | ".join(cells) + " |")
    lines += ["", "Sensitivities at 2 in [% FS]:", "",
              "| change | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for s in r["sensitivities"][1:]:
        lines.append(f"| {s['label']} | " + " | ".join(
            f"{r['algorithms'][a]['sensitivity_pct_fs'][s['label']]:+.4f}" for a in names)
            + " |")
    lines.append("| phase error [% FS / deg] | " + " | ".join(
        "-" if r["algorithms"][a]["phase_sensitivity_pct_fs_per_deg"] is None else
        f"{r['algorithms'][a]['phase_sensitivity_pct_fs_per_deg']:+.5f}" for a in names) + " |")
    lines += ["", "Dynamics: gain [dB] / phase [deg] of the estimate against the true rod at "
              "the output instant.", "",
              "| f [Hz] | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    for i, f in enumerate(r["frequencies_hz"]):
        lines.append(f"| {f:g} | " + " | ".join(
            f"{r['algorithms'][a]['gain_db'][i]:+.2f} / {r['algorithms'][a]['phase_deg'][i]:+.1f}"
            for a in names) + " |")
    return "\n".join(lines) + "\n"


def figure(r: dict, path: Path):
    from drake_lvdt.plots import save, subplots

    fig, ax = subplots(1, 3, figsize=(15, 4))
    for n, a in r["algorithms"].items():
        entry = DEMODULATORS[n]
        ax[0].plot(r["positions_in"], a["bias_pct_fs"], "o-", color=entry.color,
                   label=entry.label)
        ax[1].semilogy(a["noise_vrms"][1:], a["noise_std_in"][1:], "o-", color=entry.color)
        ax[2].semilogx(r["frequencies_hz"], a["phase_deg"], "o-", color=entry.color)
    first = next(iter(r["algorithms"].values()))
    ax[1].semilogy(first["noise_vrms"][1:], first["crb_std_in"][1:], "k--", label="Cramer-Rao")
    ax[0].set(xlabel="rod [in]", ylabel="bias [% FS]", title="static bias")
    ax[1].set(xlabel="injected noise [Vrms]", ylabel="std [in]", title="noise")
    ax[2].set(xlabel="f [Hz]", ylabel="phase [deg]", title="dynamics")
    for a in ax:
        a.grid(alpha=0.3)
    ax[0].legend(fontsize=7)
    ax[1].legend(fontsize=7)
    return save(fig, path)

