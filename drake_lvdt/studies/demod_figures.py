"""Figures of the demodulator studies (PNG; matplotlib ``Figure`` objects, no pyplot state
and no backend switching: nothing needs a display)."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.studies.synthetic_frames import NoiseSweepResult, amplitudes_for_position

MIL = 1e3  # 1 mil = 1e-3 in


def cramer_rao_position_std_in(result: NoiseSweepResult) -> np.ndarray:
    """Cramér-Rao bound on the position's standard deviation [in] at each noise level.

    Per channel sd(V) >= sqrt(2 sigma^2 / N) (N independent samples, known frequency);
    through x = 10 (Va - Vb) / (Va + Vb): dx/dVa = 20 Vb / S^2, dx/dVb = -20 Va / S^2, so
    sd(x) = (2 S_max / r_max) hypot(Va, Vb) / S^2 sqrt(2 sigma^2 / N).
    """
    va, vb = amplitudes_for_position(result.position_in, result.sum_amplitude_codes)
    s = va + vb
    n = math.ceil(result.n_samples / result.decimation)
    crb = np.sqrt(2.0 / n) * np.asarray(result.noise_rms_codes)
    return 2 * 10.0 * math.hypot(va, vb) / s ** 2 * crb


def plot_noise_sweep(result: NoiseSweepResult, path, title: str | None = None) -> Path:
    """Bias and spread (standard deviation) of the position error vs noise, per algorithm.

    Left: mean error with +-2 standard-error bars (so a bias is significant where the bar
    misses zero), on a symlog axis (linear within +-1 mil); right: standard deviation, with
    the Cramér-Rao bound for reference. Points where an algorithm rejected frames are
    labelled with the share it accepted. The noise model (``result.noise_model``) and the
    operating point are printed under the axes. Returns the path written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    noise = np.asarray(result.noise_rms_codes)
    fig = Figure(figsize=(11, 5.2))
    ax_b, ax_s = fig.subplots(1, 2)
    for i, alg in enumerate(result.algorithms):
        entry = DEMODULATORS[alg]
        kw = dict(color=entry.color, marker="o", ms=4, lw=1.4, label=entry.label)
        bias, std = MIL * result.bias_in[i], MIL * result.std_in[i]
        n_valid = np.maximum(result.valid_fraction[i] * result.n_frames, 1.0)
        ax_b.errorbar(noise, bias, yerr=2 * std / np.sqrt(n_valid), capsize=3, **kw)
        ax_s.plot(noise, std, **kw)
        for ax, y in ((ax_b, bias), (ax_s, std)):
            for xj, yj, v in zip(noise, y, result.valid_fraction[i]):
                if v < 1.0 and np.isfinite(yj):
                    ax.annotate(f"{100 * v:.0f}% valid", (xj, yj), textcoords="offset points",
                                xytext=(4, 4), fontsize=7, color=entry.color)
    ax_s.plot(noise, MIL * cramer_rao_position_std_in(result), "k:", lw=1.2,
              label="Cramér-Rao bound (white noise)")
    ax_b.axhline(0.0, color="0.5", lw=0.8)
    # symlog: linear within +-1 mil, logarithmic beyond, so the Peak Detector's hundreds of
    # mil and the other two's few mil are both readable.
    ax_b.set_yscale("symlog", linthresh=1.0)
    ax_b.set_ylabel("bias: mean position error [mil = 1e-3 in], symlog")
    ax_s.set_ylabel("spread: std of position error [mil]")
    ax_b.set_title("bias (error bars: +-2 standard errors)")
    ax_s.set_title("spread")
    for ax in (ax_b, ax_s):
        ax.set_xlabel("noise at the ADC input [codes rms]  (1 code = 2.44 mV)")
        ax.grid(True, alpha=0.3)
        ax.set_xlim(left=min(0.0, noise.min()) - 0.02 * max(noise.max(), 1.0))
    ax_s.set_ylim(bottom=0.0)
    ax_s.legend(fontsize=8, loc="upper left")
    fig.suptitle(title or f"Demodulated position error vs noise: x = {result.position_in:g} in, "
                 f"decimation 1/{result.decimation}, {result.n_frames} frames per point")
    note = (f"Noise model: {result.noise_model}. Frames: {result.n_samples} samples at 1 MSPS "
            f"(3 kHz carrier, random phase per frame), Va + Vb = "
            f"{result.sum_amplitude_codes:g} codes; same noise realisations for every "
            "algorithm.")
    fig.text(0.01, 0.01, "\n".join(textwrap.wrap(note, 150)), fontsize=8, va="bottom")
    fig.tight_layout(rect=(0, 0.07, 1, 0.95))
    fig.savefig(path, dpi=120)
    return path
