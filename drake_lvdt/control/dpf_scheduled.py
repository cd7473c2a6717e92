"""``pid_dpf_analog``'s law with its seven numbers scheduled on the air data's dynamic pressure.

    x(q)   = the schedule's numbers, linear in q between its points, constant outside them
    law(q) = ``pid_dpf_analog``'s law (``dpf_analog``) with x(q)

x = (Kp, Kd, Ki, K, f_hp, f_lp, f_e), the numbers ``studies.robust_design`` tunes. q is a
parameter of the law (``dynamic_pressure_pa``), the air data it reads: where the law meets a
plant it is set from that plant's flight condition (``Controller.at_condition``: the loop's
``cfg.actuator.condition``, as the monitor's air data is; the sampled-data analysis's
linearised plant's condition). A run has one flight condition, so the law is the fixed law of
its q: a schedule's transitions (q changing during a flight) are not simulated.

The ground point is ``pid_dpf_analog``'s ``TUNED`` (its design binds on the ground corners,
where the valve's flow gain is +30 % and there is no aerodynamic damping); the flight points
are tuned on their own condition's design points with the stiffness floor where ``pid_tuned``
is stable (``studies.robust_design.tune_point``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from drake_lvdt.actuator.aero import CONDITIONS
from drake_lvdt.control.degraded import fallback_position
from drake_lvdt.control import dpf_analog
from drake_lvdt.control.controller import Controller
from drake_lvdt.control.dpf_analog import TUNED, AnalogDpfParams
from drake_lvdt.control.pid import RATED_CURRENT_MA
from drake_lvdt.control.servo_law import (DpfLawFields, PositionPath,
                                          PressureFeedbackPath, with_numbers)
from drake_lvdt.sensor.pressure_transducer import PressureTransducerParams
from drake_lvdt.validation import ParameterError, check_nonnegative

#: The seven numbers' names, in ``studies.robust_design.VARIABLES``'s order.
NUMBERS = ("kp_ma_per_in", "kd", "ki", "gain_ma_per_kpsi", "highpass_hz", "lowpass_hz",
           "error_lowpass_hz")

#: Climb's point, to 4 figures: ``python -m drake_lvdt.studies.robust_design schedule climb
#: 0.68`` (normalised margin 1.037 over its 384 design points, stiffness ratio 0.705; with
#: the floor at 0.8 the max-min ended at 0.944 / 0.750, short of the margins).
CLIMB = {"kp_ma_per_in": 43.88, "kd": 0.02143, "ki": 112.1, "gain_ma_per_kpsi": 1.971,
         "highpass_hz": 24.36, "lowpass_hz": 19.88, "error_lowpass_hz": 192.1}
#: Sizing's point, to 4 figures: ``python -m drake_lvdt.studies.robust_design schedule sizing
#: 0.72`` (normalised margin 1.068, stiffness ratio 0.768; the floor at 0.8 ended at 0.824 /
#: 0.654: the max-min from ``TUNED`` is local).
SIZING = {"kp_ma_per_in": 47.88, "kd": 0.1324, "ki": 127.9, "gain_ma_per_kpsi": 2.15,
          "highpass_hz": 50.18, "lowpass_hz": 17.95, "error_lowpass_hz": 224.9}


@dataclass(frozen=True)
class SchedulePoint:
    """The seven numbers (``NUMBERS``) at one dynamic pressure.

    Parameters
    ----------
    dynamic_pressure_pa : float
        The dynamic pressure q of the point, Pa.
    numbers : tuple of float
        The seven numbers, in ``NUMBERS``' order (units as in ``servo_law.with_numbers``).
    """

    dynamic_pressure_pa: float
    numbers: tuple

    def __post_init__(self):
        check_nonnegative("dynamic_pressure_pa", self.dynamic_pressure_pa, "Pa")
        if len(self.numbers) != len(NUMBERS):
            raise ParameterError("numbers", self.numbers,
                                 f"is invalid: needs {len(NUMBERS)} values ({', '.join(NUMBERS)})")

    @classmethod
    def at(cls, condition: str, numbers: dict) -> "SchedulePoint":
        """The point at a flight condition's dynamic pressure (``actuator.aero.CONDITIONS``).

        Parameters
        ----------
        condition : str
            Name of the flight condition.
        numbers : dict
            The seven numbers by name (``NUMBERS``).
        """
        return cls(CONDITIONS[condition].q_pa, tuple(float(numbers[n]) for n in NUMBERS))


def default_schedule() -> tuple:
    """``TUNED`` up to cruise's q (cruise, at 11 km, has the aerodynamic damping of approach:
    climb's gains interpolated to its q, 0.88 of the way, leave a normalised margin of 0.95
    over its design points), then climb's and sizing's points."""
    return (SchedulePoint.at("ground", TUNED), SchedulePoint.at("cruise", TUNED),
            SchedulePoint.at("climb", CLIMB), SchedulePoint.at("sizing", SIZING))


@dataclass(frozen=True)
class ScheduledDpfParams(DpfLawFields, Controller, name="pid_dpf_scheduled",
                         label="PID + analog DPF, scheduled on q", color="tab:brown",
                         doc="pid_dpf_analog with its gains scheduled on the air data's "
                             "dynamic pressure (linear between points, constant outside)"):
    """``pid_dpf_analog``'s fields (``position`` and ``pressure`` give the law's structure;
    the schedule its seven numbers), the schedule, and the air data's dynamic pressure.

    ``dynamic_pressure_pa``: None takes the flight condition of the loop or plant the law is
    built for (``at_condition``); read with none (no plant), the ground point, whose gains
    hold over the whole set. A number is an air-data reading held whatever the condition
    (e.g. a wrong air data).

    Parameters
    ----------
    schedule : tuple of SchedulePoint
        The schedule's points, in increasing dynamic pressure.
    dynamic_pressure_pa : float | None
        The air data's dynamic pressure, Pa; None: the flight condition's of the loop or plant.
    """

    position: PositionPath = field(default_factory=dpf_analog._position)
    pressure: PressureFeedbackPath = field(default_factory=dpf_analog._pressure)
    transducer: PressureTransducerParams = field(
        default_factory=lambda: PressureTransducerParams(anti_alias_hz=None))
    fallback: PositionPath = field(default_factory=fallback_position)
    schedule: tuple = field(default_factory=default_schedule)
    dynamic_pressure_pa: float | None = None

    held_output = False

    def __post_init__(self):
        super().__post_init__()
        if not self.schedule or not all(isinstance(p, SchedulePoint) for p in self.schedule):
            raise ParameterError("schedule", self.schedule,
                                 "is invalid: needs one or more SchedulePoint")
        q = [p.dynamic_pressure_pa for p in self.schedule]
        if any(b <= a for a, b in zip(q, q[1:])):
            raise ParameterError("schedule", q, "is invalid: dynamic pressures must increase",
                                 "Pa")
        if self.dynamic_pressure_pa is not None:
            check_nonnegative("dynamic_pressure_pa", self.dynamic_pressure_pa, "Pa")

    @property
    def number_names(self) -> tuple:
        return NUMBERS

    def numbers_at(self, dynamic_pressure_pa: float) -> dict:
        """x(q): each number linear in q between the points, constant outside.

        Parameters
        ----------
        dynamic_pressure_pa : float
            Dynamic pressure q, Pa.
        """
        q = [p.dynamic_pressure_pa for p in self.schedule]
        return {n: float(np.interp(dynamic_pressure_pa, q, [p.numbers[i] for p in self.schedule]))
                for i, n in enumerate(NUMBERS)}

    def law(self) -> AnalogDpfParams:
        """The fixed analog law at this law's q (None: the ground point, q = 0)."""
        q = 0.0 if self.dynamic_pressure_pa is None else self.dynamic_pressure_pa
        return with_numbers(AnalogDpfParams(
            position=self.position, pressure=self.pressure, transducer=self.transducer,
            computation_delay_s=self.computation_delay_s, fallback=self.fallback),
            self.numbers_at(q))

    def at_condition(self, condition) -> "ScheduledDpfParams":
        """The law reading the air data of ``condition`` (unless it holds a q of its own)."""
        if self.dynamic_pressure_pa is not None:
            return self
        return replace(self, dynamic_pressure_pa=float(condition.q_pa))

    def linear_model(self, current_limit_ma: float = RATED_CURRENT_MA):
        return self.law().linear_model(current_limit_ma)

    def io(self, rod_in: float = 0.0):
        return self.law().io(rod_in)

    def add(self, builder, prefix: str, current_limit_ma: float) -> dict:
        return self.law().add(builder, prefix, current_limit_ma)

    def add_in_loop(self, builder, prefix: str, current_limit_ma: float, actuator,
                    seed: int) -> dict:
        return self.at_condition(actuator.condition).law().add_in_loop(
            builder, prefix, current_limit_ma, actuator, seed)
