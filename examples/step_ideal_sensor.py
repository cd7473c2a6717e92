"""30 deg surface step with an ideal position sensor (the dissertation's reference loop).

    surface command (500 Hz) -> PID (2 ms) -> servo-actuator
                                   ^                 |
                                   +-- rod_position -+

Prints settling time (1 % of the peak, from 0.202 s), overshoot, steady-state error (mean of
the last 0.3 s) and 10-90 % rise, and saves results/step_ideal_sensor.png. With
``--first-stage all`` it overlays the three first-stage formulations (``FIRST_STAGES``): the
closed form between PID samples (the loop's default), the 7-state continuous reference and
the dissertation's Tustin discretisation (Figs. 3.42-3.43).

    .venv/bin/python examples/step_ideal_sensor.py [--first-stage exact|continuous|tustin|all]
"""

import argparse
from pathlib import Path

import numpy as np

from drake_lvdt.actuator.first_stage import FIRST_STAGES
from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import replace_path
from drake_lvdt.loop import simulate
from drake_lvdt.plots import save, subplots


def rise_10_90_s(t, y, t_step=0.202):
    after = t >= t_step
    ta, ya, final = t[after], y[after], y[-1]
    return ta[np.argmax(ya >= 0.9 * final)] - ta[np.argmax(ya >= 0.1 * final)]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--first-stage", choices=FIRST_STAGES.names() + ("all",),
                        default="exact")
    parser.add_argument("--out", default="results/step_ideal_sensor.png")
    args = parser.parse_args()
    variants = FIRST_STAGES.names() if args.first_stage == "all" else (args.first_stage,)

    fig, (ax_s, ax_i) = subplots(2, 1, sharex=True, figsize=(8, 6))
    for name in variants:
        r = simulate(replace_path(LoopConfig(acquisition=None), "first_stage", name))
        m = r.step_metrics()
        print(f"{name:10s} settled {m.settled}, in {m.settling_time_s:.3f} s  overshoot "
              f"{m.overshoot_pct:.4f} %  steady-state error {m.final_error_pct:+.3f} %  "
              f"rise {rise_10_90_s(r.t, r.surface_deg):.3f} s  ({r.steps} integrator steps, "
              f"{r.wall_s:.2f} s)")
        entry = FIRST_STAGES[name]
        ax_s.plot(r.t, r.surface_deg, color=entry.color, label=f"surface ({entry.label})")
        ax_i.plot(r.t, r.servo_current_ma, color=entry.color, label=entry.label)
    ax_s.plot(r.t, r.command_deg, "k--", lw=0.8, label="command")
    ax_s.set_ylabel("surface angle [deg]")
    ax_s.legend()
    ax_i.set_ylabel("servo current [mA]")
    ax_i.set_xlabel("time [s]")
    ax_s.set_title("30 deg step, ideal position sensor, PID of Table 3.9")
    print(f"saved {save(fig, Path(args.out))}")


if __name__ == "__main__":
    main()
