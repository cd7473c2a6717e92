"""The linearised plant, the controller and the open and closed loops as plain state-space
data, for scipy.signal, python-control or any other tool.

    from drake_lvdt.analysis.export import linear_models
    models = linear_models(configure(controller="pid_dpf", actuator__condition="ground"))
    ol = models["open_loop"]
    scipy.signal.dfreqresp(ol.to_scipy(), w=...)          # or control.ss(ol.A, ol.B, ol.C,
                                                         #              ol.D, ol.dt)

Every model is a :class:`StateSpace` (A, B, C, D as numpy arrays, ``dt`` the sample period
or None for continuous time, and the names and units of its inputs and outputs). The models
are those of ``analysis.sampled_data`` (``examples/python_control_margins.py`` continues the
analysis in python-control).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_lvdt.analysis.linearize import OUTPUT_NAMES, linearize_actuator
from drake_lvdt.analysis.sampled_data import SensorModel, build_sampled_loop, controller_law
from drake_lvdt.config import LoopConfig
from drake_lvdt.validation import check_range


@dataclass(frozen=True)
class StateSpace:
    """x' = A x + B u (or x[k+1] with ``dt``), y = C x + D u.

    Parameters
    ----------
    A : np.ndarray
        The state matrix (n, n), 1/s continuous, or per step with ``dt``.
    B : np.ndarray
        The input matrix (n, inputs).
    C : np.ndarray
        The output matrix (outputs, n).
    D : np.ndarray
        The feedthrough (outputs, inputs).
    dt : float | None
        The sample period, s; None for continuous time.
    inputs : tuple
        The inputs' names, with their units (e.g. ``servo_current_ma``).
    outputs : tuple
        The outputs' names, with their units.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float | None
    inputs: tuple
    outputs: tuple

    def to_scipy(self):
        """A ``scipy.signal.StateSpace`` (discrete when ``dt`` is set)."""
        from scipy.signal import StateSpace as ScipyStateSpace

        args = (self.A, self.B, self.C, self.D)
        return ScipyStateSpace(*args) if self.dt is None else ScipyStateSpace(*args, dt=self.dt)

    def as_dict(self) -> dict:
        """Plain lists (JSON)."""
        return {"A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
                "D": self.D.tolist(), "dt": self.dt, "inputs": list(self.inputs),
                "outputs": list(self.outputs)}


def linear_models(cfg: LoopConfig = LoopConfig(), trim_deg: float = 0.0,
                  sensor: SensorModel | None = None, friction: str = "none") -> dict:
    """The loop of ``cfg`` (its actuator, flight condition and controller) linearised at the
    trim ``trim_deg``: ``plant`` (continuous), ``plant_zoh`` (discrete at the control
    period), ``controller``, ``open_loop`` (broken at the plant input: the servo current in,
    minus the current the controller returns) and ``closed_loop`` (surface command to surface
    angle). ``sensor``: the ideal sensor when None (``SensorModel``).

    Parameters
    ----------
    cfg : LoopConfig
        The loop configuration (its actuator, flight condition and controller).
    trim_deg : float
        The trim's surface angle, deg, -30..30.
    sensor : SensorModel | None
        The sensor model; None for the ideal sensor.
    friction : str
        The friction treatment of the linearisation, one of ``linearize.FRICTION_TREATMENTS``.
    """
    check_range("trim_deg", trim_deg, -30.0, 30.0, "deg")
    sensor = SensorModel("ideal") if sensor is None else sensor
    plant = linearize_actuator(cfg.actuator, trim_deg, friction)
    loop = build_sampled_loop(plant, cfg.controller, sensor)
    dt = loop.period_s
    current = ("servo_current_ma",)
    outputs = OUTPUT_NAMES
    law = controller_law(cfg.controller.at_condition(cfg.actuator.condition))
    return {
        "plant": StateSpace(plant.A, plant.B, plant.C, plant.D, None, current, outputs),
        "plant_zoh": StateSpace(*loop.plant_zoh, dt, current, outputs),
        "controller": StateSpace(*law, dt, ("rod_position_command_in", "measured_rod_in",
                                            "load_pressure_psi"), current),
        "open_loop": StateSpace(*loop.open_loop, dt, ("servo_current_ma (injected)",),
                                ("minus the controller's servo_current_ma",)),
        "closed_loop": StateSpace(*loop.closed_loop, dt, ("surface_command_deg",),
                                  ("surface_angle_deg",)),
    }
