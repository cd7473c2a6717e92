"""PID with integral action and an analog dynamic pressure feedback in the servo amplifier.

    digital (every T, sampled at t_k - d):  u_d = PD LP e + I LP e      (``servo_law``)
    analog (continuous, in the amplifier):  u_a = -K s(y) F(s) (r1 - r2)
    to the valve:                           sat(u_d + u_a)

r1, r2 the chamber-pressure transducers' readings (no anti-alias filter: nothing is
sampled), s(y) the stroke schedule set by the digital part every period, F = HP LP. The
pressure loop, whose crossover reaches ~100 Hz at the stiff corners of the set, sees
neither the 2 ms hold nor the computation delay (a digital feedback loses ~60 deg there:
``docs/controllers.md``). When the transducers' monitor fails the digital part zeroes the
analog gain and switches to the fallback law (``degraded``). The current authority is
shared: the sum is saturated at the amplifier's limit, the digital part's back-calculation
sees its own saturation. Needs the continuous first stage (the current changes between
samples).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from drake_lvdt.control.degraded import fallback_position
from drake_lvdt.control.pid import RATED_CURRENT_MA, PidParams
from drake_lvdt.control.servo_law import (DpfLawFields, PositionPath,
                                          PressureFeedbackPath, analog_law, compose_law)
from drake_lvdt.control.supervised import BlockDesign, SupervisedLaw
from drake_lvdt.sensor.pressure_transducer import PressureTransducerParams, analog_model


#: The structured tuning's result (``studies.robust_design.tune("analog", 0.45)``: the
#: normalised margin 1.23 over its 1152 design points, the stiffness ratio 0.55), to 4
#: figures; the large-error gain brings the 30 deg step's approach back to Kp ~ 60.
TUNED = {"kp_ma_per_in": 34.93, "kd": 0.05108, "ki": 112.0, "gain_ma_per_kpsi": 3.256,
         "highpass_hz": 22.12, "lowpass_hz": 21.00, "error_lowpass_hz": 57.20}


def _position() -> PositionPath:
    return PositionPath(pid=PidParams(kp_ma_per_in=TUNED["kp_ma_per_in"], ki=TUNED["ki"],
                                      kd=TUNED["kd"], back_calculation_gain_per_s=0.0),
                        error_lowpass_hz=TUNED["error_lowpass_hz"], integrator_band_in=0.02,
                        command_rate_limit_in_per_s=None, large_error_gain_ma_per_in=25.0,
                        large_error_in=0.05)


def _pressure() -> PressureFeedbackPath:
    return PressureFeedbackPath(gain_ma_per_psi=TUNED["gain_ma_per_kpsi"] * 1e-3,
                                highpass_hz=TUNED["highpass_hz"], highpass_order=2,
                                lowpass_hz=TUNED["lowpass_hz"])


@dataclass(frozen=True)
class AnalogDpfParams(DpfLawFields, SupervisedLaw, name="pid_dpf_analog",
                      label="PID + analog pressure feedback", color="tab:orange",
                      doc="digital PID with integral action, analog DPF in the servo "
                          "amplifier, fallback law on a transducer failure"):
    """``DpfLawFields`` with the tuned law and transducers without an anti-alias filter
    (nothing of the pressure is sampled for the feedback)."""

    position: PositionPath = field(default_factory=_position)
    pressure: PressureFeedbackPath = field(default_factory=_pressure)
    transducer: PressureTransducerParams = field(
        default_factory=lambda: PressureTransducerParams(anti_alias_hz=None))
    fallback: PositionPath = field(default_factory=fallback_position)

    held_output = False

    def linear_model(self, current_limit_ma: float = RATED_CURRENT_MA):
        """The digital part's law (the analog part is in ``io``)."""
        return compose_law(self.position, current_limit_ma)

    def io(self, rod_in: float = 0.0):
        from drake_lvdt.analysis.sampled_data import LoopIo
        return LoopIo(computation_delay_s=self.computation_delay_s,
                      pressure_analog=analog_model(self.transducer),
                      analog_law=analog_law(self.pressure, rod_in))

    def design(self) -> BlockDesign:
        return BlockDesign(position=self.position, fallback=self.fallback,
                           schedule=self.pressure, transducer=self.transducer,
                           computation_delay_s=self.computation_delay_s)

    def analog_feedback(self) -> PressureFeedbackPath:
        return self.pressure
