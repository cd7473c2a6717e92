"""30 deg surface step with an ideal position sensor (the dissertation's reference loop).

    SurfaceCommand (500 Hz rod command) -> DiscretePid (2 ms) -> servo-actuator
                                                            ^                    |
                                                            +---- rod_position --+

Prints settling time (1 % of peak error, from 0.202 s), overshoot, steady-state error (mean of
the last 0.3 s) and 10-90 % rise, and saves results/step_ideal_sensor.png. With
``--first-stage all`` it overlays the three first-stage formulations: the 7-state continuous
reference, the closed form between PID samples (the loop's default, several times faster) and
the dissertation's Tustin discretisation (Figs. 3.42-3.43).

    .venv/bin/python examples/step_ideal_sensor.py [--first-stage continuous|exact|tustin|all]
"""

import argparse
import time
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from drake_lvdt.actuator.servo_actuator import ActuatorParams, make_servo_actuator, set_initial_state
from drake_lvdt.control.command import CommandProfile, SurfaceCommand
from drake_lvdt.control.pid import DiscretePid, PidParams


def run(first_stage="continuous", t_end=2.0, p=ActuatorParams(), profile=CommandProfile()):
    builder = DiagramBuilder()
    cmd = builder.AddSystem(SurfaceCommand(profile))
    pid = builder.AddSystem(DiscretePid(PidParams()))
    act = builder.AddSystem(make_servo_actuator(p, first_stage))
    builder.Connect(cmd.GetOutputPort("rod_position_command"),
                    pid.GetInputPort("rod_position_command"))
    builder.Connect(act.GetOutputPort("rod_position"), pid.GetInputPort("measured_rod_position"))
    builder.Connect(pid.GetOutputPort("servo_current"), act.GetInputPort("servo_current"))
    logs = {}
    for name, port in (("surface_deg", act.GetOutputPort("surface_angle")),
                       ("current_ma", pid.GetOutputPort("servo_current")),
                       ("rod_in", act.GetOutputPort("rod_position"))):
        logs[name] = builder.AddSystem(VectorLogSink(port.size(), 1e-3))
        builder.Connect(port, logs[name].get_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.get_mutable_integrator().set_target_accuracy(1e-4)   # converged (see servo_actuator)
    set_initial_state(act.GetMyMutableContextFromRoot(sim.get_mutable_context()), p)
    start = time.perf_counter()
    sim.AdvanceTo(t_end)
    wall = time.perf_counter() - start
    ctx = sim.get_context()
    t = logs["surface_deg"].FindLog(ctx).sample_times()
    series = {k: v.FindLog(ctx).data()[0] for k, v in logs.items()}
    series["command_deg"] = cmd.held_surface_deg(t)   # the command is a function of time
    return t, series, wall


def step_metrics(t, y, command_deg=30.0, t_step=0.202):
    y_final = y[-1]
    after = t >= t_step
    err = np.abs(y[after] - y_final)
    outside = np.nonzero(err >= 0.01 * err.max())[0]
    ta, ya = t[after], y[after]
    return {"settling_s": ta[outside[-1] + 1] - t_step,
            "overshoot_pct": max(0.0, (y.max() - y_final) / y_final * 100.0),
            "steady_state_error_pct": (np.mean(y[t >= t[-1] - 0.3]) - command_deg) / command_deg * 100,
            "rise_10_90_s": ta[np.argmax(ya >= 0.9 * y_final)] - ta[np.argmax(ya >= 0.1 * y_final)]}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--first-stage", choices=("continuous", "exact", "tustin", "all"),
                        default="continuous")
    parser.add_argument("--out", default="results/step_ideal_sensor.png")
    args = parser.parse_args()
    variants = (("continuous", "exact", "tustin") if args.first_stage == "all"
                else (args.first_stage,))

    fig, (ax_s, ax_i) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    for first_stage in variants:
        t, y, wall = run(first_stage)
        m = step_metrics(t, y["surface_deg"])
        print(f"{first_stage:10s} settling {m['settling_s']:.3f} s  overshoot "
              f"{m['overshoot_pct']:.4f} %  steady-state error {m['steady_state_error_pct']:+.3f} %"
              f"  rise {m['rise_10_90_s']:.3f} s  (2 s simulated in {wall:.2f} s)")
        ax_s.plot(t, y["surface_deg"], label=f"surface ({first_stage})")
        ax_i.plot(t, y["current_ma"], label=first_stage)
    ax_s.plot(t, y["command_deg"], "k--", lw=0.8, label="command")
    ax_s.set_ylabel("surface angle [deg]")
    ax_s.legend()
    ax_i.set_ylabel("servo current [mA]")
    ax_i.set_xlabel("time [s]")
    ax_s.set_title("30 deg step, ideal position sensor, PID of Table 3.9")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"saved {out}")


if __name__ == "__main__":
    main()
