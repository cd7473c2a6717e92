"""Continue the loop analysis in python-control (``pip install control``, or
``pip install -e ".[examples]"``).

drake_lvdt linearises the actuator with Drake and assembles the sampled-data loop
(``drake_lvdt.analysis.export.linear_models``); from there the models are plain numpy arrays
that python-control takes as they are. This script compares python-control's margins with the
project's for the dissertation's PID and the pressure-feedback controller at the ground and
sizing conditions (ideal sensor, 0 deg trim), then looks at the closed loop's poles and step
response in python-control.

One caution, seen here: ``control.margin(sys)`` on these stiff 12- to 14-state discrete
models falls back to a frequency-response method on its own coarse grid and misreads some
crossovers (it reported 3.8 dB for a loop with 24 dB); margins computed from the frequency
response on a dense grid (``control.frd``) agree with the project's to 0.01 dB.

    python examples/python_control_margins.py
"""

import math

import control
import numpy as np

from drake_lvdt.analysis.export import linear_models
from drake_lvdt.analysis.linearize import linearize_actuator
from drake_lvdt.analysis.sampled_data import build_sampled_loop, loop_metrics
from drake_lvdt.config_io import configure


def main():
    print("controller  condition | python-control (dense FRD): GM [dB] PM [deg] | "
          "drake_lvdt: GM PM | closed loop (python-control)")
    for controller in ("pid", "pid_dpf"):
        for condition in ("ground", "sizing"):
            cfg = configure(controller=controller, actuator__condition=condition,
                            acquisition="none")
            models = linear_models(cfg)
            ol, cl = models["open_loop"], models["closed_loop"]
            L = control.ss(ol.A, ol.B, ol.C, ol.D, ol.dt)
            w = np.logspace(-1, math.log10(math.pi / ol.dt), 20000)
            gm, pm, *_ = control.stability_margins(control.frd(L, w))
            ours = loop_metrics(build_sampled_loop(linearize_actuator(cfg.actuator, 0.0),
                                                   cfg.controller))
            T = control.ss(cl.A, cl.B, cl.C, cl.D, cl.dt)
            poles = control.poles(T)
            if np.all(np.abs(poles) < 1.0):
                info = control.step_info(T * 0.5, T=np.arange(0.0, 2.0, cl.dt))
                closed = (f"0.5 deg step: overshoot {info['Overshoot']:.2f} %, settling "
                          f"{info['SettlingTime']:.3f} s")
            else:
                z = poles[np.argmax(np.abs(poles))]
                s = np.log(complex(z)) / cl.dt
                closed = (f"unstable: pole at {abs(s) / (2 * math.pi):.1f} Hz, damping "
                          f"{-s.real / abs(s):+.3f}")
            print(f"{controller:>10s} {condition:>10s} | {20 * math.log10(gm):27.2f} "
                  f"{pm:8.1f} | {ours['gain_margin_db']:10.2f} {ours['phase_margin_deg']:5.1f} "
                  f"| {closed}")
    print("(python-control's phase margin is 180 + arg L, the project's the angle from -1, "
          "negative for an unstable loop; for the unstable PID on the ground python-control's "
          "margins describe crossings of a loop that is not stable at all.)")


if __name__ == "__main__":
    main()
