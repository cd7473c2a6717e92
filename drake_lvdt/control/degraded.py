"""The fallback law: position feedback only, low-passed, stable over the whole set without
the pressure transducers (the degraded mode of ``pid_dpf_analog`` and ``pid_dpf_digital``).

    u = PD(z) LP(z) e + I(z) LP(z) e,    e = r_lim - y      (``servo_law``)

Without pressure feedback the load resonance keeps only the valve's and the leakage's
damping (2 zeta w_h ~ 3-6 1/s on the ground), so Merritt's bound K_v < 2 zeta_h w_h allows a
velocity constant of a few 1/s without roll-off; the second-order low-pass on the error lowers
the loop's gain at the resonance (37 to 90 Hz over the set) so that a K_v of ~10 1/s keeps
the failure-state margins (``docs/controllers.md``: 3 dB / 30 deg). Design and numbers:
``studies.robust_design``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from drake_lvdt.control.pid import RATED_CURRENT_MA, PidParams
from drake_lvdt.control.servo_law import PositionPath, compose_law
from drake_lvdt.control.supervised import BlockDesign, SupervisedLaw
from drake_lvdt.validation import check_instance, check_range


def fallback_position() -> PositionPath:
    """The fallback law's position path (``studies.robust_design``'s result)."""
    return PositionPath(pid=PidParams(kp_ma_per_in=15.0, ki=8.0, kd=0.0,
                                      back_calculation_gain_per_s=0.0),
                        error_lowpass_hz=12.0, error_lowpass_damping=0.7,
                        integrator_band_in=0.02, command_rate_limit_in_per_s=None)


@dataclass(frozen=True)
class DegradedParams(SupervisedLaw, name="pid_lowpass", label="PID + low-pass (fallback)",
                     color="tab:red", doc="position-only law with a low-pass, stable "
                     "without pressure feedback"):
    """The fallback law on its own (a controller of its own, so it can be run and analysed).

    Parameters
    ----------
    position : PositionPath
        The position path (PID, error low-pass, integrator band, rate limit).
    computation_delay_s : float
        Delay from the sampling of the inputs to the change of the current, s, below the period.
    """

    position: PositionPath = field(default_factory=fallback_position)
    computation_delay_s: float = 0.5e-3

    def __post_init__(self):
        check_instance("position", self.position, PositionPath)
        check_range("computation_delay_s", self.computation_delay_s, 0.0,
                    0.999 * self.position.pid.period_s, "s")

    @property
    def period_s(self) -> float:
        return self.position.pid.period_s

    def linear_model(self, current_limit_ma: float = RATED_CURRENT_MA):
        return compose_law(self.position, current_limit_ma)

    def io(self, rod_in: float = 0.0):
        from drake_lvdt.analysis.sampled_data import LoopIo
        return LoopIo(computation_delay_s=self.computation_delay_s)

    def design(self) -> BlockDesign:
        return BlockDesign(position=self.position, computation_delay_s=self.computation_delay_s)
