"""Frequency analysis of the position loop, step by step, as an engineer would do it.

1. Trim the actuator where it works (0, +-15, +-30 deg of surface, hinge load on) and
   linearise it with Drake's Linearize: poles, DC gain, the hydraulic resonance.
2. Decide what to do with the seal friction (the tanh's slope at rest is a huge damper).
3. Close the loop in discrete time (ZOH plant, eq. 3.45 PID, ideal or acquisition sensor) and
   read the margins, crossover, bandwidth, sensitivity peak and closed-loop poles.
4. Check the verdict in the time domain: a small step through the hybrid Drake loop.
5. Validate the frequency response: a few small sines through the full mixed-rate loop.
6. What-if: the first calibration's small aerodynamic damping (300 in lbf s/rad): the
   loop loses its margin at the hydraulic resonance.

Runs in about 30 s (a few short simulations); ``drake-lvdt analyze`` does the full set
(9 frequencies x 3 sensors) and writes analysis.json and the figures.

    .venv/bin/python examples/frequency_analysis.py [--out results/frequency_analysis]
"""

import argparse
import dataclasses
import math
from pathlib import Path

import numpy as np

from drake_lvdt.actuator.aero import CONDITIONS
from drake_lvdt.actuator.params import ActuatorParams
from drake_lvdt.analysis.linearize import friction_comparison, linearize_actuator, trim_table
from drake_lvdt.analysis.sampled_data import (
    SensorModel, build_sampled_loop, frequency_grid, loop_metrics)
from drake_lvdt.config import LoopConfig
from drake_lvdt.control.pid import PidParams
from drake_lvdt.studies import frequency_analysis_figures as figures
from drake_lvdt.studies.frequency_analysis import step_check
from drake_lvdt.studies.hybrid_frequency_response import measure_point, validation_configs


def show_trims(p):
    print("1. Trims and linearised actuator (Coulomb friction removed)")
    print("   surface  rod [in]  current [mA]  P1-P2 [psi]  DC [in/mA]  f_h [Hz]  zeta_h")
    for s in trim_table(p):
        print(f"   {s.surface_deg:+6.0f}  {s.rod_in:+8.4f}  {s.trim_current_ma:+11.4f}  "
              f"{s.load_pressure_psi:+11.0f}  {s.dc_gain_rod_in_per_ma:10.2f}  "
              f"{s.hydraulic_natural_hz:8.2f}  {s.hydraulic_damping:6.4f}")
    plant = linearize_actuator(p, 0.0)
    poles = np.sort_complex(np.linalg.eigvals(plant.A))
    print("   poles at 0 deg [rad/s]:", ", ".join(f"{z.real:.3g}{z.imag:+.4g}j" for z in poles))
    print("   (flapper pair ~4300 rad/s, spool 953, hydraulic pair 286, rod leak ~0.02 and "
          "mean-pressure ~0.05 rad/s)")


def show_friction(p, pid):
    print("\n2. Friction treatment (0 deg trim, ideal sensor)")
    for name, plant in friction_comparison(p).items():
        m = loop_metrics(build_sampled_loop(plant, pid, SensorModel("ideal")))
        mode = m["least_damped_closed_loop_modes"][0]
        print(f"   {name:20s} GM {m['gain_margin_db']:+6.1f} dB  PM {m['phase_margin_deg']:+6.1f}"
              f" deg  least-damped closed-loop mode {mode['freq_hz']:.1f} Hz "
              f"zeta {mode['damping']:+.3f}")
    print("   'none' is used below: for motions well above v_s = 0.02 in/s the tanh is saturated")
    print("   and adds no incremental damping; 'smoothed' holds only for micro-slip (|v| < v_s).")


def show_margins(p, pid, label):
    plant = linearize_actuator(p, 0.0)
    loops = {k: build_sampled_loop(plant, pid, SensorModel(k)) for k in ("ideal", "acquisition")}
    metrics = {}
    for k, loop in loops.items():
        m = metrics[k] = loop_metrics(loop)
        mode = m["least_damped_closed_loop_modes"][0]
        print(f"   {k:12s} GM {m['gain_margin_db']:+6.2f} dB  PM {m['phase_margin_deg']:+7.1f} deg"
              f"  crossover {m['crossover_hz']:5.2f} Hz  bandwidth {m['bandwidth_hz']:5.2f} Hz  "
              f"|S|max {m['sensitivity_peak_db']:+5.2f} dB  stable {m['closed_loop_stable']}"
              f"  (mode {mode['freq_hz']:.1f} Hz, zeta {mode['damping']:+.3f})")
        crossings = ", ".join(f"{g['freq_hz']:.1f} Hz/PM {g['phase_margin_deg']:+.0f}"
                              for g in m["gain_crossovers"])
        print(f"   {'':12s} all gain crossovers: {crossings}")
    return loops, metrics


def validate(base, loops, freqs, sensors):
    rows = []
    for sensor, algorithm in sensors:
        for f, cfg in zip(freqs, validation_configs(base, freqs, sensors=[(sensor, algorithm)])):
            fit = measure_point(cfg)
            T = loops[sensor].T([f])[0]
            lin_db, lin_deg = 20 * math.log10(abs(T)), math.degrees(np.angle(T))
            sim_deg = fit.phase_deg + 360 * round((lin_deg - fit.phase_deg) / 360)
            print(f"   {algorithm or 'ideal':23s} {f:5.1f} Hz  linear {lin_db:+6.2f} dB "
                  f"{lin_deg:+7.1f} deg  sim {fit.gain_db:+6.2f} dB {sim_deg:+7.1f} deg  "
                  f"residual {fit.residual_rms_deg:.1e} deg  |i|max {fit.max_current_ma:.1f} mA")
            rows.append({"sensor": sensor, "algorithm": algorithm, "freq_hz": f,
                         "linear_gain_db": lin_db, "sim_gain_db": fit.gain_db,
                         "linear_phase_deg": lin_deg, "sim_phase_deg": sim_deg})
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/frequency_analysis")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    p, pid = ActuatorParams(), PidParams()

    show_trims(p)
    show_friction(p, pid)
    print("\n3. Sampled-data loop, model as calibrated")
    loops, metrics = show_margins(p, pid, "nominal")
    f = frequency_grid(pid.period_s)
    figures.plot_open_loop_bode(f, loops, metrics, out / "bode_open_loop_nominal.png")
    figures.plot_nyquist(f, loops, out / "nyquist_nominal.png")
    print("   -> the gain margin is set at the hydraulic resonance: Merritt's bound asks the")
    print("      PID's velocity constant (K_v = 49 1/s) to stay below 2 zeta_h w_h, which the")
    print("      aerodynamic hinge damping provides (docs/frequency_analysis.md).")

    print("\n4. Time-domain check: 0.5 deg step through the hybrid loop (ideal sensor)")
    base = LoopConfig()
    s, (t_lin, y_lin, sim) = step_check(base, loops["ideal"])
    print(f"   hybrid: overshoot {s['sim_overshoot_pct']:.1f} %, peak-to-peak over the last "
          f"0.3 s {s['sim_peak_to_peak_late_deg']:.4f} deg (a limit cycle would show here; the "
          "30 deg step could not show one: its slew is rate-limited with the current saturated)")
    figures.plot_step_check(t_lin, y_lin, sim, out / "step_check_nominal.png", 0.5)

    print("\n5. Validation, 0.5 deg sines (0.25 deg above 10 Hz)")
    rows = validate(base, loops, (0.5, 2.0, 7.0), (("ideal", None), ("acquisition", "synchronous")))
    figures.plot_closed_loop(f, loops, rows, out / "bode_closed_loop_nominal.png")
    print("   -> compare the fitted points with the linear curves (bode_closed_loop_nominal.png)")

    print("\n6. What-if: lower airspeed at sea level (approach, 70 m/s): rho V is 0.28 of the")
    print("   sizing point's, and so is the aerodynamic damping")
    light = dataclasses.replace(p, condition=CONDITIONS["approach"])
    loops_l, metrics_l = show_margins(light, pid, "approach")
    figures.plot_open_loop_bode(f, loops_l, metrics_l, out / "bode_open_loop_approach.png")
    print("   -> negative gain margin (about -4.7 dB): the small-signal loop is unstable. In the")
    print("      hybrid simulation a 0.5 deg step still settles (15 % overshoot: Coulomb friction")
    print("      stops the oscillation once the motion is small); on the ground it limit-cycles at")
    print("      ~44 Hz. drake-lvdt envelope maps it; docs/controllers.md fixes it.")
    print(f"\nfigures in {out}; the full analysis: drake-lvdt analyze --out results/analysis")


if __name__ == "__main__":
    main()
