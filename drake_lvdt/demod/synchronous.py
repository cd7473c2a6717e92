"""Synchronous demodulator (not in the dissertation): least-squares fit of
``c + a cos(w t) + b sin(w t)`` at the known carrier frequency over the whole window.

It needs no zero crossings, is linear in the data (hence unbiased under zero-mean noise),
estimates the offset jointly by default (so an error in the digital offset does not bias it)
and reaches the Cramer-Rao bound ``sqrt(2 sigma^2 / N)`` for white noise. The window need not
hold whole periods (1200 samples = 3.6 periods): the fit's full Gram matrix accounts for it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_lvdt.demod.frame import RATIO_FLOPS, Demodulator, FrameSpec, as_codes
from drake_lvdt.numerics.carrier import common_phase_amplitudes, fit_operator
from drake_lvdt.validation import check_bool, check_choice

SYNCHRONOUS_PHASES = ("common", "per_channel")


@dataclass(frozen=True)
class Synchronous(Demodulator, name="synchronous", label="Synchronous (least squares)",
                  color="tab:green",
                  doc="least-squares I/Q at the carrier (not in the dissertation)"):
    """``phase``: ``"common"`` (default) projects both channels on the carrier phase of
    Va + Vb (linear, unbiased, signed); ``"per_channel"`` uses sqrt(a^2 + b^2) per channel.
    ``estimate_offset``: fit the offset jointly (default) instead of subtracting the digital
    offset. See :func:`synchronous_iq`.

    Parameters
    ----------
    phase : str
        "common" or "per_channel" (above).
    estimate_offset : bool
        Fit the offset jointly (True) or subtract the digital offset (False).
    """

    table_suffix = "s"

    phase: str = "common"
    estimate_offset: bool = True

    def __post_init__(self):
        super().__post_init__()
        check_choice("phase", self.phase, SYNCHRONOUS_PHASES)
        check_bool("estimate_offset", self.estimate_offset)

    def amplitudes(self, codes_a, codes_b, spec: FrameSpec):
        if self.phase == "per_channel":
            return (synchronous_amplitude(codes_a, spec, self),
                    synchronous_amplitude(codes_b, spec, self))
        return common_phase_amplitudes(*synchronous_iq(codes_a, spec, self),
                                       *synchronous_iq(codes_b, spec, self))

    def position_weights(self, carrier_hz: float, window_s: float, points: int = 120):
        """The small-signal sensor model (``analysis.sampled_data``): the least-squares fit at the
        carrier projects the window on sin and cos, so the position at each sample is weighed by
        the carrier's sin^2 there (its in-phase part) over the whole window; a midpoint grid.

        Parameters
        ----------
        carrier_hz : float
            Carrier frequency, Hz.
        window_s : float
            Length of the window, s.
        points : int
            Points of the midpoint grid over the window.
        """
        taus = (np.arange(points) + 0.5) * window_s / points
        w = np.sin(2.0 * math.pi * carrier_hz * taus) ** 2
        return taus, w / w.sum()

    def operations_per_frame(self, spec: FrameSpec, n: int) -> dict:
        """Float operations per frame of ``n`` samples per channel: per channel the fit's rows
        (3 with the offset, else 2 after subtracting it) times the window, a multiply-add (2
        operations) per sample and row; the common phase (atan2, cos, sin and the two
        projections) or the two magnitudes (hypot); then eqs. 4.1 and 4.9."""
        rows = 3 if self.estimate_offset else 2
        per_channel = 2 * rows * n + (0 if self.estimate_offset else n)
        if self.phase == "common":
            return {"flops": 2 * per_channel + 2 + 6 + RATIO_FLOPS, "transcendental": 3}
        return {"flops": 2 * per_channel + 6 + RATIO_FLOPS, "transcendental": 2}


def synchronous_iq(codes, spec: FrameSpec, params: Synchronous) -> tuple[float, float]:
    """Least-squares in-phase / quadrature components (a, b) of the carrier [codes].

    Fits ``c + a cos(w t_k) + b sin(w t_k)`` with ``t_k = k D / fs`` (first sample of the
    window at t = 0), w = 2 pi carrier_hz. With ``params.estimate_offset`` the
    offset c is a free parameter, otherwise ``spec.offset_code`` is subtracted and only (a, b) are
    fitted. (a, b) are linear in the data, so zero-mean noise leaves them unbiased; their
    variance is ~2 sigma^2 / N each.

    Choice of amplitude (``params.phase``):

    * ``"common"`` (default): the two secondaries share the carrier and lead the excitation by
      the same angle (7.55 deg, Table 2.4), so the phase is estimated once from the sum
      (a_a + a_b, b_a + b_b) and each channel is projected on it: ``V = a cos(phi) + b sin(phi)``.
      Given the phase this is linear in the data, hence unbiased; the phase itself comes from
      the strongest signal (Va + Vb ~ constant over the stroke), and its error enters only to
      second order. The amplitude is signed: a dead channel gives ~0 +- noise, not a positive
      bias (Appendix A). A phase difference d between the channels costs 1 - cos(d/2) per
      channel (4e-6 for 0.33 deg).
    * ``"per_channel"``: ``sqrt(a^2 + b^2)`` per channel, which is biased upward by about
      sigma^2 / (N A) (Rice statistics), i.e. 2e-5 relative at sigma = 100 codes, A = 600,
      N = 1200 -- negligible too, but not linear.

    Parameters
    ----------
    codes : array_like
        One channel's window at the effective rate (decimated), codes.
    spec : FrameSpec
        The frame.
    params : Synchronous
        The synchronous estimator (its decimation and ``estimate_offset``).
    """
    codes = as_codes("codes", codes)
    op = fit_operator(codes.size,
                      spec.carrier_hz / spec.effective_sample_rate_hz(params.decimation),
                      params.estimate_offset)
    y = codes if params.estimate_offset else codes - spec.offset_code
    coef = op @ y
    return float(coef[-2]), float(coef[-1])


def synchronous_amplitude(codes, spec: FrameSpec, params: Synchronous,
                          phase_rad: float | None = None) -> float:
    """Carrier amplitude [codes, peak]: ``sqrt(a^2 + b^2)`` (``phase_rad=None``), or the
    signed projection ``a cos(phase) + b sin(phase)`` on the given phase reference.
    ``codes`` are at the effective rate.

    Parameters
    ----------
    codes : array_like
        One channel's window at the effective rate (decimated), codes.
    spec : FrameSpec
        The frame.
    params : Synchronous
        The synchronous estimator.
    phase_rad : float | None
        Phase reference of the projection, rad; None: the magnitude.
    """
    a, b = synchronous_iq(codes, spec, params)
    if phase_rad is None:
        return math.hypot(a, b)
    return a * math.cos(phase_rad) + b * math.sin(phase_rad)
