"""Frequency response of the nonlinear hybrid loop, for comparison with the linear model.

Each point is one run of the full mixed-rate Drake loop (``loop.simulate``) with a sinusoidal
surface command c(t) = A sin(2 pi f t) from rest at 0 deg. After ``settle_s`` the surface
angle, sampled at the PID instants t_k (where the sampled-data model is exact), is fitted by
least squares with

    y(t_k) = a sin(w t_k) + b cos(w t_k) + c0 + c1 (t_k - t_mid)

over a whole number of periods (the offset and drift terms absorb slow transients). Since
y = Im{(a + j b) e^{jwt}} and c = Im{A e^{jwt}}, the gain is (a + j b) / A. The residual's RMS
measures what is not linear response at f (a limit cycle, friction, quantisation, noise).

Amplitude. The PID saturates the current at 10 mA, i.e. for rod errors above 10/60 in =
0.17 in (1.5 deg of surface), where the spool reaches its rated travel; the loop's peak
controller gain is |C| = Kp + Kd N = 110 mA/in at high frequency, so errors must stay below
0.07 in, 0.6 deg of surface. At the other end, the smoothed Coulomb friction (150 lbf,
v_s = 0.02 in/s) is a 7500 lbf s/in damper for |v| < v_s and a constant force above: a 0.5 deg
sine at 0.2 Hz moves the rod at 0.075 in/s peak, 3.7 v_s, so the rod is in the micro-slip zone
only near the reversals. Hence the default amplitude: 0.5 deg about the 0 deg trim, halved
above 10 Hz where the tracking error exceeds the command (``amplitude_for``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import update
from drake_lvdt.control.command import SineCommand
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.loop import simulate
from drake_lvdt.runner import run_all
from drake_lvdt.validation import check_positive

DEFAULT_FREQUENCIES_HZ = (0.2, 0.5, 1.0, 2.0, 4.0, 7.0, 10.0, 15.0, 25.0)
DEFAULT_AMPLITUDE_DEG = 0.5
VALIDATION_SENSORS = (("ideal", None), ("acquisition", "oversampling_averaging"),
                      ("acquisition", "synchronous"))


@dataclass(frozen=True)
class SineFit:
    sensor: str
    algorithm: str | None
    freq_hz: float
    amplitude_deg: float
    gain_db: float
    phase_deg: float
    residual_rms_deg: float         # what the fit leaves: limit cycle, friction, noise
    max_current_ma: float           # |servo current| peak after settling (saturation: 10)
    duration_s: float
    wall_s: float

    def as_dict(self) -> dict:
        return asdict(self)


def run_length_s(freq_hz: float, settle_s: float = 0.3, min_window_s: float = 1.0):
    """(duration, number of periods fitted): whole periods covering at least min_window_s."""
    periods = max(1, math.ceil(min_window_s * freq_hz - 1e-9))
    return settle_s + periods / freq_hz, periods


def fit_sine(t, y, freq_hz: float) -> tuple[complex, np.ndarray]:
    """Least-squares phasor a + j b of y ~ a sin(wt) + b cos(wt) + c0 + c1 (t - t_mid), and
    the residual."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    w = 2.0 * math.pi * freq_hz
    M = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t), t - t.mean()])
    coef, *_ = np.linalg.lstsq(M, y, rcond=None)
    return complex(coef[0], coef[1]), y - M @ coef


def amplitude_for(freq_hz: float, amplitude_deg: float = DEFAULT_AMPLITUDE_DEG) -> float:
    """Command amplitude at ``freq_hz``: halved above 10 Hz, where |1 - T| > 1 and the rod
    error (and the 110 mA/in high-frequency controller gain) would reach the spool stops."""
    return amplitude_deg if freq_hz <= 10.0 else 0.5 * amplitude_deg


def sine_config(base: LoopConfig, freq_hz: float, amplitude_deg: float = DEFAULT_AMPLITUDE_DEG,
                settle_s: float = 0.3) -> LoopConfig:
    """``base`` with the sine command at ``freq_hz``, amplitude ``amplitude_for(f, A)``."""
    check_positive("freq_hz", freq_hz, "Hz")
    amplitude_deg = amplitude_for(freq_hz, amplitude_deg)
    duration, _ = run_length_s(freq_hz, settle_s)
    return replace(base, command=SineCommand(amplitude_deg=amplitude_deg, frequency_hz=freq_hz,
                                             start_s=0.0),
                   simulation=replace(base.simulation, duration_s=duration, log_period_s=1e-3))


def measure_point(cfg: LoopConfig, settle_s: float = 0.3) -> SineFit:
    """Simulate ``cfg`` (a sine command from ``sine_config``) and fit gain and phase."""
    f, amp = cfg.command.frequency_hz, cfg.command.amplitude_deg
    result = simulate(cfg)
    period = cfg.control_period_s
    k = np.round(result.t / period)
    at_pid = np.abs(result.t - k * period) < 1e-9            # samples at the PID instants
    _, periods = run_length_s(f, settle_s)
    window = result.t >= cfg.simulation.duration_s - periods / f - 1e-9
    sel = at_pid & window
    phasor, resid = fit_sine(result.t[sel], result.surface_deg[sel], f)
    g = phasor / amp
    algorithm = None if cfg.acquisition is None else DEMODULATORS.name_of(cfg.acquisition.demod)
    return SineFit(cfg.sensor, algorithm, f, amp,
                   float(20 * math.log10(abs(g))), float(math.degrees(math.atan2(g.imag, g.real))),
                   float(np.sqrt(np.mean(resid ** 2))),
                   float(np.max(np.abs(result.servo_current_ma[result.t >= settle_s]))),
                   cfg.simulation.duration_s, result.wall_s)


def validation_configs(base: LoopConfig, freqs_hz=DEFAULT_FREQUENCIES_HZ,
                       amplitude_deg: float = DEFAULT_AMPLITUDE_DEG,
                       sensors=VALIDATION_SENSORS) -> list[LoopConfig]:
    """``sensors``: (sensor, demodulator) pairs, ``("ideal", None)`` for the ideal sensor."""
    cfgs = []
    for sensor, algorithm in sensors:
        if sensor == "ideal":
            b = replace(base, acquisition=None)
        else:
            b = update(base, {"acquisition.demod": algorithm} if algorithm else {})
        cfgs += [sine_config(b, f, amplitude_deg) for f in freqs_hz]
    return cfgs


def run_validation(cfgs, jobs: int = 1, progress: bool = False) -> list[SineFit]:
    """``measure_point`` for each config over ``jobs`` processes (longest runs first); results
    in the order of ``cfgs``."""
    return run_all(measure_point, cfgs, jobs, progress, desc="validation runs", cost=_cost)


def _cost(cfg: LoopConfig) -> float:
    return cfg.simulation.duration_s * (1.0 if cfg.acquisition is None else 5.0)
