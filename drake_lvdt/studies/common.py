"""What the chapter-2 and chapter-3 tables share: the analog benches run once and cached, the
carrier fits, and the figure helpers.

Measurement conventions
-----------------------
* Amplitudes and phases: least-squares fit ``c + a sin(wt) + b cos(wt)`` at 3 kHz over the
  last 30 carrier periods (10 ms) of the logged (1 us) signal; phases relative to the fitted
  excitation voltage.
* Benches: ``studies.benches.build_bench``; the 10 Mohm meter load is stiff (L/R = 4 ns) and
  runs with Radau3, the filtered benches with RK3; max step 1 us (the log period), target
  accuracy 1e-6 (1e-8 changes the fitted values by < 1e-6 relative, checked; so does
  20 ms instead of 30 ms of simulated time).
* Ramps (Table 3.5, Figs. 3.7, 3.8, 3.11, 3.16): hold at x = -1, linear ramp to +1, hold
  (default 10 + 60 + 10 ms); x(t) is a first-order-hold PiecewisePolynomial whose derivative
  drives the LVDT's dM/dt terms.

Benches are cached per (load, position, duration, accuracy) within a process, so tables that
share a run (2.4 / 2.9 / 2.10) simulate it once; ``clear_cache()`` empties the cache.
"""

from __future__ import annotations

import functools
import os
import time

import numpy as np
from matplotlib.figure import Figure
from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator
from pydrake.trajectories import PiecewisePolynomial

import drake_lvdt.studies.benches as bench
from drake_lvdt.numerics.carrier import fit_rms_phase as fit_carrier
from drake_lvdt.sensor.lvdt import LvdtParams, check_core_position
from drake_lvdt.sensor.phasor import solve_steady_state
from drake_lvdt.sensor.transient_filter import TransientFilterParams
from drake_lvdt.studies.benches import BenchRecord
from drake_lvdt.validation import ParameterError, check_positive, check_range

CARRIER_HZ = LvdtParams().excitation_hz          # the benches' LVDT is the default one
EXCITATION_RMS_V = LvdtParams().excitation_rms_v
FIT_PERIODS = 30


def ramp_trajectory(hold_s: float = 0.01, ramp_s: float = 0.06) -> PiecewisePolynomial:
    """x(t): hold -1 for ``hold_s``, ramp to +1 over ``ramp_s``, hold +1 for ``hold_s``."""
    check_positive("hold_s", hold_s, "s")
    check_positive("ramp_s", ramp_s, "s")
    breaks = [0.0, hold_s, hold_s + ramp_s, 2 * hold_s + ramp_s]
    return PiecewisePolynomial.FirstOrderHold(breaks, np.array([[-1.0, -1.0, 1.0, 1.0]]))


def _position_key(position):
    if isinstance(position, tuple):
        return position
    return float(position)


@functools.lru_cache(maxsize=12)
def _bench_cached(load: str, position, duration_s: float, accuracy: float):
    if isinstance(position, tuple):  # ("ramp", hold_s, ramp_s)
        x = ramp_trajectory(position[1], position[2])
    else:
        x = position
    diagram, logs = bench.build_bench(load=load, position=x)
    simulator = Simulator(diagram)
    integrator = "radau3" if load == "meter" else "runge_kutta3"
    ResetIntegratorFromFlags(simulator, integrator, 1e-6)
    simulator.get_mutable_integrator().set_target_accuracy(accuracy)
    t0 = time.perf_counter()
    simulator.AdvanceTo(duration_s)
    wall = time.perf_counter() - t0
    context = simulator.get_context()

    def data(name):
        return logs[name].FindLog(context).data() if name in logs else None

    record = BenchRecord(
        t=logs["excitation"].FindLog(context).sample_times(), excitation_v=data("excitation")[0],
        primary_current_a=data("ip")[0], lvdt_terminal_v=data("terminal"),
        filter_output_v=data("filter"), converter_output_v=data("converter"),
        core_position=data("x")[0] if "x" in logs else np.zeros(0))
    return record, wall, integrator


def simulate_bench(load: str, position=1.0, duration_s: float = 0.03,
                   accuracy: float = 1e-6):
    """Drake bench run (cached). ``position``: constant x, or ("ramp", hold_s, ramp_s).

    Returns (BenchRecord, wall seconds of the original run, integrator name).
    """
    check_positive("duration_s", duration_s, "s")
    check_range("accuracy", accuracy, 1e-12, 1e-2)
    if not isinstance(position, tuple):
        check_core_position(position)  # ValueError naming core_position, before building
    return _bench_cached(load, _position_key(position), float(duration_s), float(accuracy))


def clear_cache():
    _bench_cached.cache_clear()


def fit(record: BenchRecord, signal: np.ndarray, periods: int = FIT_PERIODS):
    """(rms, phase relative to the excitation [deg], dc) over the last ``periods`` periods."""
    dt = record.t[1] - record.t[0]
    n = int(round(periods / CARRIER_HZ / dt))
    if n > record.t.size - 1:
        raise ParameterError("duration", float(record.t[-1]),
                             f"is too short for a {periods}-period fit", "s")
    t = record.t[-n:]
    _, exc_phase, _ = fit_carrier(t, record.excitation_v[-n:], CARRIER_HZ)
    rms, phase, dc = fit_carrier(t, signal[-n:], CARRIER_HZ)
    return float(rms), float(wrap_deg(phase - exc_phase)), float(dc)


def wrap_deg(a):
    return (a + 180.0) % 360.0 - 180.0


def envelope(t, y, window_periods: int = 3):
    """Carrier amplitude (peak) and DC fitted over consecutive windows of whole periods."""
    dt = t[1] - t[0]
    n = int(round(window_periods / CARRIER_HZ / dt))
    centers, amp, dc = [], [], []
    for k in range(0, t.size - n + 1, n):
        rms, _, c = fit_carrier(t[k:k + n], y[k:k + n], CARRIER_HZ)
        centers.append(t[k:k + n].mean())
        amp.append(np.sqrt(2) * rms)
        dc.append(c)
    return np.array(centers), np.array(amp), np.array(dc)


def rel_pct(a, b):
    return 100.0 * (a - b) / b if b != 0 else float("nan")


def floats(d):
    return {k: float(v) for k, v in d.items()}


def new_figure(nrows=1, ncols=1, height=4.2, width=8.0, sharex=True, height_ratios=None):
    fig = Figure(figsize=(width, height * (1 if nrows == 1 else 0.62 * nrows)),
                 layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False,
                        gridspec_kw=None if height_ratios is None
                        else {"height_ratios": height_ratios})
    return fig, axes


def save(fig, figures_dir, name, saved):
    if figures_dir is None:
        return
    os.makedirs(figures_dir, exist_ok=True)
    path = os.path.join(figures_dir, name)
    fig.savefig(path, dpi=120)
    saved.append(path)


def textbox(ax, text, loc="upper right", fontsize=8):
    xy = {"upper right": (0.99, 0.98, "right", "top"), "upper left": (0.01, 0.98, "left", "top"),
          "lower right": (0.99, 0.02, "right", "bottom"),
          "lower left": (0.01, 0.02, "left", "bottom"),
          "outside lower right": (1.02, 0.0, "left", "bottom"),
          "outside upper right": (1.02, 1.0, "left", "top")}[loc]
    ax.text(xy[0], xy[1], text, transform=ax.transAxes, ha=xy[2], va=xy[3], fontsize=fontsize,
            family="monospace", bbox=dict(boxstyle="round", fc="white", ec="0.6", alpha=0.9))


def last_periods(record: BenchRecord, periods: float = 2.0):
    n = int(round(periods / CARRIER_HZ / (record.t[1] - record.t[0])))
    return slice(record.t.size - n - 1, record.t.size)


def phasor_sweep(freqs_hz, x: float, load: str):
    """Channel A (and B) voltage / excitation vs frequency from the phasor solution."""
    out_a, out_b = [], []
    for f in freqs_hz:
        ss = solve_steady_state(x, load, lvdt=LvdtParams(excitation_hz=float(f)),
                                flt=TransientFilterParams())
        v = ss.secondary_voltages_v if load == "meter" else ss.filter_output_v
        out_a.append(v[0])
        out_b.append(v[1])
    vexc = np.sqrt(2.0) * EXCITATION_RMS_V
    return np.array(out_a) / vexc, np.array(out_b) / vexc


