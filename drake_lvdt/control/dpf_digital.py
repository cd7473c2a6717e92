"""PID with integral action and a digital dynamic pressure feedback, at the law's sampling
instant, through the transducers' anti-alias filter.

    u = PD LP e + I LP e - K s(y) F(z) (r1 - r2),   F = HP LP by Tustin     (``servo_law``)

The same structure and numbers as ``pid_dpf_analog`` with the pressure loop sampled: it
pays the 2 ms hold, the computation delay and the anti-alias filter (the pump ripple at 562 Hz would alias
to ~62 Hz, onto the hydraulic mode). Kept to compare the two (``docs/controllers.md``). On a
transducer failure it switches to the fallback law (``degraded``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from drake_lvdt.control.degraded import fallback_position
from drake_lvdt.control.dpf_analog import _position, _pressure
from drake_lvdt.control.pid import RATED_CURRENT_MA
from drake_lvdt.control.servo_law import (DpfLawFields, PositionPath,
                                          PressureFeedbackPath, compose_law,
                                          digital_pressure_part)
from drake_lvdt.control.supervised import BlockDesign, SupervisedLaw
from drake_lvdt.sensor.pressure_transducer import PressureTransducerParams, analog_model
from drake_lvdt.validation import check_open_range


@dataclass(frozen=True)
class DigitalDpfParams(DpfLawFields, SupervisedLaw, name="pid_dpf_digital",
                       label="PID + digital pressure feedback", color="tab:cyan",
                       doc="digital PID with integral action and digital DPF through the "
                           "transducers' anti-alias filter; fallback law on a failure"):
    """``DpfLawFields`` with the tuned law and transducers with their anti-alias filter."""

    position: PositionPath = field(default_factory=_position)
    pressure: PressureFeedbackPath = field(default_factory=_pressure)
    transducer: PressureTransducerParams = field(default_factory=PressureTransducerParams)
    fallback: PositionPath = field(default_factory=fallback_position)

    def __post_init__(self):
        super().__post_init__()
        check_open_range("pressure.highpass_hz", self.pressure.highpass_hz, 0.0,
                         0.5 / self.period_s, "Hz")

    def linear_model(self, current_limit_ma: float = RATED_CURRENT_MA):
        return compose_law(self.position, current_limit_ma,
                           digital_pressure_part(self.pressure, self.period_s))

    def io(self, rod_in: float = 0.0):
        from drake_lvdt.analysis.sampled_data import LoopIo
        return LoopIo(computation_delay_s=self.computation_delay_s,
                      pressure_analog=analog_model(self.transducer),
                      pressure_gain=self.pressure.schedule(rod_in))

    def design(self) -> BlockDesign:
        return BlockDesign(position=self.position, fallback=self.fallback,
                           digital_pressure=self.pressure, transducer=self.transducer,
                           computation_delay_s=self.computation_delay_s)
