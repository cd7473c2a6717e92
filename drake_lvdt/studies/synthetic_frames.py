"""Synthetic frames and a seeded noise sweep of the demodulators (pure numpy).

The frames are what the ADCs would deliver for an ideal LVDT at a fixed core position: two
in-phase sines at the carrier around the digital offset, plus white Gaussian noise of a given
rms *in codes at the ADC input*, independent per sample (1 MSPS) and per channel, optionally
rounded to integer codes. This isolates the demodulators: in the full model the noise is
injected at the LVDT (Fig. 4.14) and the 30 kHz filter correlates it over ~5 samples, which
reduces the number of independent samples each estimator averages (state this beside any
comparison with the closed-loop results).

Amplitudes follow the ratiometric law: with a constant sum Va + Vb = ``sum_amplitude_codes``
(2426 codes: the largest and smallest carrier amplitudes 1820 + 606 of Table 4.1 mapped to
codes, see :mod:`drake_lvdt.demod.zero_crossings`), the position x gives r = x / S_max * r_max and
Va = sum (1 + r) / 2, Vb = sum (1 - r) / 2 (inverse of eqs. 4.1, 4.9).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from drake_lvdt.demod import DEMODULATORS, carrier_estimators
from drake_lvdt.demod.frame import FrameSpec, demodulate
from drake_lvdt.validation import ParameterError, check_int_at_least, check_nonnegative, \
    check_positive

SUM_AMPLITUDE_CODES = 2426.0
#: The synthetic frames' mid code: the dissertation's V_off_d of eq. 4.7 (the study gives the
#: demodulators the frames' own offset, so it need not be the modelled converter's).
OFFSET_CODE = 2012.0


def amplitudes_for_position(position_in: float, sum_amplitude_codes: float = SUM_AMPLITUDE_CODES,
                            r_max: float = FrameSpec.r_max,
                            stroke_in: float = FrameSpec.stroke_in) -> tuple[float, float]:
    """Carrier amplitudes (Va, Vb) [codes, peak] that eqs. 4.1 and 4.9 map to ``position_in``."""
    check_positive("sum_amplitude_codes", sum_amplitude_codes, "codes")
    r = position_in / stroke_in * r_max
    if not -1.0 < r < 1.0:
        raise ParameterError("position_in", position_in,
                             f"is invalid: its ratio {r!r} must lie in (-1, 1)", "in")
    return 0.5 * sum_amplitude_codes * (1.0 + r), 0.5 * sum_amplitude_codes * (1.0 - r)


def synthetic_frames(amplitude_codes: float, *, n_frames: int = 1, n_samples: int = 1200,
                     offset_code: float = OFFSET_CODE, phase_rad=0.0,
                     noise_rms_codes: float = 0.0, quantize: bool = False,
                     carrier_hz: float = FrameSpec.carrier_hz,
                     sample_rate_hz: float = FrameSpec.sample_rate_hz,
                     rng: np.random.Generator | None = None) -> np.ndarray:
    """``offset + A sin(2 pi fc t + phase) + n`` at ``t = k / fs``; shape (n_frames, n_samples).

    ``phase_rad`` is a scalar or one value per frame. Noise is white Gaussian of rms
    ``noise_rms_codes`` (needs ``rng`` if > 0). ``quantize`` rounds to integer codes (the
    rails of a 12-bit ADC are not modelled: keep offset +- A +- a few sigma within 0..4095).
    """
    check_int_at_least("n_frames", n_frames, 1)
    check_int_at_least("n_samples", n_samples, 3)
    check_nonnegative("noise_rms_codes", noise_rms_codes, "codes")
    t = np.arange(n_samples) / sample_rate_hz
    phase = np.broadcast_to(np.asarray(phase_rad, dtype=float), (n_frames,))[:, None]
    x = offset_code + amplitude_codes * np.sin(2.0 * np.pi * carrier_hz * t + phase)
    if noise_rms_codes > 0:
        if rng is None:
            raise ParameterError("rng", None, "is missing: noise_rms_codes > 0 needs a "
                                 "seeded numpy Generator")
        x = x + rng.normal(0.0, noise_rms_codes, x.shape)
    return np.round(x) if quantize else x


@dataclasses.dataclass(frozen=True)
class NoiseSweepResult:
    """Position error statistics per algorithm (rows) and noise level (columns).

    ``bias_in``/``std_in``/``rms_in`` are the mean / standard deviation / rms of
    (demodulated - true) position [in] over the valid frames; ``valid_fraction`` the share of
    frames the algorithm accepted.
    """

    noise_rms_codes: tuple[float, ...]
    algorithms: tuple[str, ...]
    position_in: float
    decimation: int
    n_frames: int
    bias_in: np.ndarray
    std_in: np.ndarray
    rms_in: np.ndarray
    valid_fraction: np.ndarray
    noise_model: str
    n_samples: int = 1200
    sum_amplitude_codes: float = SUM_AMPLITUDE_CODES

    def format_table(self) -> str:
        """Plain-text table (mil = 1e-3 in) for logs and reports."""
        lines = [f"position {self.position_in:g} in, decimation 1/{self.decimation}, "
                 f"{self.n_frames} frames per point; {self.noise_model}",
                 f"{'algorithm':24s} {'noise[codes]':>12s} {'bias[mil]':>10s} "
                 f"{'std[mil]':>9s} {'valid':>6s}"]
        for i, alg in enumerate(self.algorithms):
            for j, s in enumerate(self.noise_rms_codes):
                lines.append(f"{alg:24s} {s:12.1f} {1e3 * self.bias_in[i, j]:10.3f} "
                             f"{1e3 * self.std_in[i, j]:9.3f} {self.valid_fraction[i, j]:6.2f}")
        return "\n".join(lines)


def noise_sweep(noise_rms_codes, *, position_in: float = 2.5, algorithms=None,
                n_frames: int = 200, decimation: int = 1,
                sum_amplitude_codes: float = SUM_AMPLITUDE_CODES,
                offset_code: float = OFFSET_CODE, offset_error_codes: float = 0.0,
                quantize: bool = True, n_samples: int = 1200, seed: int = 0,
                spec: FrameSpec | None = None) -> NoiseSweepResult:
    """Bias and spread of the demodulated position vs white noise rms, per algorithm.

    Args:
        noise_rms_codes: noise levels [codes rms at the ADC input], e.g. (0, 20, 50, 100).
        position_in: true core position [in] (sets Va, Vb by :func:`amplitudes_for_position`).
        algorithms: names or parameter dataclasses of ``DEMODULATORS`` (default: all,
            with their default parameters).
        n_frames: frames per noise level; each has a uniformly random carrier phase (the
            loop's own phase is fixed if the 2 ms frame holds whole carrier periods; the
            random phase averages the sampling-grid effects instead of picking one).
        decimation: Table 4.6 rule 1/N.
        offset_error_codes: the frames' true mid code is ``offset_code + offset_error_codes``
            while the demodulator is given ``offset_code`` (a digital offset error).
        quantize: round the frames to integer codes (as the ADC does).
        seed: the same noise realisations are used for every algorithm (common random
            numbers), so differences between algorithms are not sampling noise.
        spec: the frame (carrier, sample rate, full-scale ratio, stroke); its offset is
            replaced by ``offset_code``.
    """
    levels = tuple(float(check_nonnegative("noise_rms_codes", float(s), "codes"))
                   for s in np.atleast_1d(noise_rms_codes))
    # synthetic carrier frames: the estimators that read the carrier (not the analog ones)
    variants = [DEMODULATORS.resolve(a) for a in (carrier_estimators() if algorithms is None
                                                  else algorithms)]
    check_int_at_least("n_frames", n_frames, 2)
    spec = dataclasses.replace(FrameSpec() if spec is None else spec, offset_code=offset_code)
    per_alg = [dataclasses.replace(v, decimation=decimation) for v in variants]
    algorithms = tuple(DEMODULATORS.name_of(v) for v in variants)
    amp_a, amp_b = amplitudes_for_position(position_in, sum_amplitude_codes, spec.r_max,
                                           spec.stroke_in)
    shape = (len(algorithms), len(levels))
    bias, std, rms, valid = (np.full(shape, math.nan) for _ in range(4))
    rng = np.random.default_rng(seed)
    true_mid = offset_code + offset_error_codes
    for j, sigma in enumerate(levels):
        phase = rng.uniform(0.0, 2.0 * np.pi, n_frames)
        kw = dict(n_frames=n_frames, n_samples=n_samples, offset_code=true_mid,
                  phase_rad=phase, noise_rms_codes=sigma, quantize=quantize,
                  carrier_hz=spec.carrier_hz, sample_rate_hz=spec.sample_rate_hz, rng=rng)
        frames_a = synthetic_frames(amp_a, **kw)
        frames_b = synthetic_frames(amp_b, **kw)
        for i, p in enumerate(per_alg):
            x = np.array([demodulate(fa, fb, spec, p).position_in
                          for fa, fb in zip(frames_a, frames_b)])
            ok = np.isfinite(x)
            valid[i, j] = ok.mean()
            if ok.sum() >= 2:
                err = x[ok] - position_in
                bias[i, j], std[i, j] = err.mean(), err.std(ddof=1)
                rms[i, j] = math.sqrt(np.mean(err ** 2))
    model = ("white Gaussian noise, independent per sample (1 MSPS) and per channel, rms in "
             "codes at the ADC input" + (", frames rounded to integer codes" if quantize else "")
             + (f", digital offset error {offset_error_codes:g} codes"
                if offset_error_codes else ""))
    return NoiseSweepResult(levels, algorithms, float(position_in), decimation, n_frames,
                            bias, std, rms, valid, model, n_samples, float(sum_amplitude_codes))
