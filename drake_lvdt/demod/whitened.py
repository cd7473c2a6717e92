"""Noise-whitened demodulator (not in the dissertation): generalised least squares of both
channels' carriers at once, weighted by the chain's own noise covariance.

Under the text's reading of Fig. 4.14 one noise current drives both channel nodes, so the
noise that reaches the two ADCs is 97 % common (lag-0 correlation 0.972 at 2 in) and coloured
by the LVDT-filter resonance near 8 kHz (lag-20 correlation 0.35). The synchronous fit weighs
every sample alike and each channel on its own; it is then 1.15x the Cramer-Rao bound. GLS
(``numerics.gls``) uses the covariance of the stacked window [y_a; y_b], so it subtracts what
the two channels share and weighs the rest by its spectrum: to first order it meets the bound.

The covariance is the model's, not an estimate: the noise path is linear, so
``ChainNoise.covariance`` follows from the noise's spectrum (a zero-order-held white sequence)
through the circuit with the core at the rod position (``frontends.frame_front_end.adc_noise_covariance``:
a discrete Lyapunov equation), plus the converters' own white noise (quantisation, 1/12 LSB^2,
and internal noise). The chain hands it to the estimator in its ``FrameSpec``
(``FrameSpec.noise_model``, None without injected noise: the noise is then white and
independent per channel, where GLS is the synchronous fit). The covariance depends on the
rod position (the two channels' paths differ with the core's coupling), and a whitening
designed 2 in away costs 6 % (6 in: 27 %), so the operator is tabulated every
``grid_step_in`` over the stroke and interpolated linearly at the position of a first,
ordinary least-squares pass; on the default 0.5 in grid the interpolation costs under 0.1 %.
What a wrong covariance costs in general is measured by ``drake-lvdt demod-study``
(``covariance_mismatch``).

Per frame: the first pass (2 x 2 x n multiply-adds, the in-phase and quadrature rows of the
synchronous fit), two (4, 2n) operators applied to [y_a; y_b] (2 x 4 x 2n), the
interpolation, and the common phase of the synchronous demodulator (``numerics.carrier``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from drake_lvdt.demod.frame import RATIO_FLOPS, Demodulator, FrameSpec
from drake_lvdt.numerics.carrier import common_phase_amplitudes, fit_operator
from drake_lvdt.numerics.gls import MarkovNoise, gls_operator
from drake_lvdt.validation import ParameterError, check_range


@dataclass(frozen=True)
class WhitenedLeastSquares(Demodulator, name="whitened", label="Whitened least squares (GLS)",
                           color="tab:pink",
                           doc="generalised least squares of both channels under the chain's "
                               "noise covariance (not in the dissertation)"):
    """``grid_step_in``: spacing of the rod positions [in] at which the whitening operator is
    computed (and between which it is interpolated).

    Parameters
    ----------
    grid_step_in : float
        Spacing of the rod positions at which the whitening operator is computed, in.
    """

    table_suffix = "w"

    grid_step_in: float = 0.5

    def __post_init__(self):
        super().__post_init__()
        check_range("grid_step_in", self.grid_step_in, 0.01, 10.0, "in")

    def amplitudes(self, codes_a, codes_b, spec: FrameSpec):
        """Both channels projected on the carrier phase of their sum (as ``synchronous``)."""
        return common_phase_amplitudes(*whitened_iq(codes_a, codes_b, spec, self))

    def operations_per_frame(self, spec: FrameSpec, n: int) -> dict:
        """Float operations per frame of ``n`` samples per channel: the first pass (the
        in-phase and quadrature rows of the ordinary fit, a multiply-add per sample and row: 8 n)
        and its position (the common phase, eqs. 4.1 and 4.9: 11 and 3 transcendental), the two
        (4, 2n) operators (32 n), their interpolation (12), the common phase again (8 and 3
        transcendental) and eqs. 4.1 and 4.9."""
        return {"flops": 40 * n + 11 + RATIO_FLOPS + 4 + 12 + 8 + RATIO_FLOPS,
                "transcendental": 6}

    def check(self, acq) -> None:
        """The chain's noise model needs the injected noise stationary at the sample instants:
        a hold of at most one ADC sample period (``frontends.frame_front_end.adc_noise_state_space``)."""
        period = 1.0 / acq.adc[0].sample_rate_hz
        if acq.noise.rms_v > 0.0 and acq.noise.update_period_s > period * (1 + 1e-9):
            raise ParameterError("noise.update_period_s", acq.noise.update_period_s,
                                 f"is invalid with the whitened demodulator: its noise model needs "
                                 f"a hold of at most the ADC sample period {period:g} s (a longer "
                                 "hold makes the noise at the sample instants cyclostationary)",
                                 "s")

    def position_weights(self, carrier_hz: float, window_s: float, points: int = 120):
        """The small-signal sensor model (``analysis.sampled_data``): see the module docstring of
        ``demod.whitened`` and ``docs/demodulators.md``: within the sensor model's resolution the
        whitened fit weighs the rod over the window as the synchronous fit does (the carrier's
        sin^2), so it shares that model.

        Parameters
        ----------
        carrier_hz : float
            Carrier frequency, Hz.
        window_s : float
            Length of the window, s.
        points : int
            Points of the midpoint grid over the window.
        """
        from drake_lvdt.demod.synchronous import Synchronous

        return Synchronous().position_weights(carrier_hz, window_s, points)


@dataclass(frozen=True)
class ChainNoise:
    """The noise of an acquisition chain at its two converters, as a function of the rod
    position: the parts of an ``AcquisitionConfig`` its noise path has (the LVDT, the
    transient filter, both range converters, both ADCs, the schedule and the noise), and a
    cache of the operators computed from it (one instance per distinct chain: ``of``).

    Parameters
    ----------
    acq : AcquisitionConfig
        The chain's noise path: LVDT, transient filter, both range converters, both ADCs, schedule
        and noise.
    """

    acq: object
    _operators: dict = field(default_factory=dict, compare=False, hash=False, repr=False)

    @staticmethod
    def of(acq):
        """The noise model of the chain ``acq`` (an ``AcquisitionConfig``), or None without
        injected noise (white and independent per channel: GLS is then ordinary least
        squares).

        Parameters
        ----------
        acq : AcquisitionConfig
            The acquisition chain.
        """
        if acq.noise.rms_v == 0.0:
            return None
        from drake_lvdt.config import AcquisitionConfig

        a, b = acq.range_converters
        return _shared(AcquisitionConfig(lvdt=acq.lvdt, transient_filter=acq.transient_filter,
                                         converter=a, converter_b=b, adc=acq.adc,
                                         frame_windows=acq.frame_windows, noise=acq.noise))

    def white_codes2(self) -> list:
        """Each converter's white noise [codes^2]: quantisation (1/12 LSB^2) and internal."""
        return [1.0 / 12.0 + adc.internal_noise_lsb_rms ** 2 for adc in self.acq.adc]

    def covariance(self, position_in: float, lags: int) -> np.ndarray:
        """r[p][q][k] = E[e_p(i + k) e_q(i)] [codes^2], k = 0 .. lags - 1 at the ADC's sample
        rate, with the rod at ``position_in``: the injected noise through the circuit plus
        each converter's quantisation and internal noise (white).

        Parameters
        ----------
        position_in : float
            Rod position, in.
        lags : int
            Number of lags, at the ADC's sample period.
        """
        from drake_lvdt.frontends.frame_front_end import adc_noise_covariance

        acq = self.acq
        r = adc_noise_covariance(acq, position_in / acq.lvdt.stroke_in, lags)
        for c, white in enumerate(self.white_codes2()):
            r[c, c, 0] += white
        return r

    def markov(self, position_in: float, n: int, decimation: int = 1) -> MarkovNoise:
        """The same noise in its state-space form over ``n`` samples kept 1 in
        ``decimation`` (``numerics.gls.MarkovNoise``).

        Parameters
        ----------
        position_in : float
            Rod position, in.
        n : int
            Samples kept in the window.
        decimation : int
            Keep one sample every ``decimation``.
        """
        from drake_lvdt.frontends.frame_front_end import adc_noise_state_space

        acq = self.acq
        phi, p, c = adc_noise_state_space(acq, position_in / acq.lvdt.stroke_in)
        return MarkovNoise(np.linalg.matrix_power(phi, decimation), p, c,
                           self.white_codes2(), n)

    def operator(self, position_in: float, n: int, decimation: int, cycles_per_sample: float):
        """``numerics.gls.gls_operator`` of a window of ``n`` samples kept 1 in
        ``decimation``, with the rod at ``position_in`` (cached).

        Parameters
        ----------
        position_in : float
            Rod position, in.
        n : int
            Samples kept in the window.
        decimation : int
            Keep one sample every ``decimation``.
        cycles_per_sample : float
            Carrier cycles per kept sample.
        """
        key = (position_in, n, decimation, cycles_per_sample)
        op = self._operators.get(key)
        if op is None:
            op = self._operators[key] = gls_operator(
                self.markov(position_in, n, decimation), cycles_per_sample)
        return op


@functools.lru_cache(maxsize=16)
def _shared(acq) -> ChainNoise:
    return ChainNoise(acq)


def grid(params: WhitenedLeastSquares, stroke_in: float) -> np.ndarray:
    """The rod positions [in] of the operator table: every ``grid_step_in`` from -stroke
    to +stroke (both ends included).

    Parameters
    ----------
    params : WhitenedLeastSquares
        The whitened estimator (its ``grid_step_in``).
    stroke_in : float
        The LVDT's half stroke, in.
    """
    m = max(1, int(math.ceil(2.0 * stroke_in / params.grid_step_in - 1e-9)))
    return np.linspace(-stroke_in, stroke_in, m + 1)


def _bracket(x: float, positions: np.ndarray):
    """(i, lam): x = (1 - lam) positions[i] + lam positions[i + 1], clamped to the table."""
    j = int(np.searchsorted(positions, x, side="right")) - 1
    i = min(max(j, 0), positions.size - 2)
    lam = (x - positions[i]) / (positions[i + 1] - positions[i])
    return i, min(max(lam, 0.0), 1.0)


def whitened_iq(codes_a, codes_b, spec: FrameSpec, params: WhitenedLeastSquares):
    """(i_a, q_a, i_b, q_b) [codes]: each channel's carrier as i cos wk + q sin wk, by GLS
    under ``spec.noise_model`` (module docstring), or by ordinary least squares per channel
    when the spec has none.

    Parameters
    ----------
    codes_a : numpy.ndarray
        Channel A's window, decimated, codes.
    codes_b : numpy.ndarray
        Channel B's window, same length, codes.
    spec : FrameSpec
        The frame (its ``noise_model``).
    params : WhitenedLeastSquares
        The whitened estimator.
    """
    n = codes_a.size
    cps = spec.carrier_hz / spec.effective_sample_rate_hz(params.decimation)
    ols = fit_operator(n, cps, True)[1:]
    ia, qa = ols @ codes_a
    ib, qb = ols @ codes_b
    if spec.noise_model is None:
        return ia, qa, ib, qb
    va, vb = common_phase_amplitudes(ia, qa, ib, qb)
    total = va + vb
    if not (math.isfinite(total) and total > 0.0):
        return ia, qa, ib, qb
    x = (va - vb) / total / spec.r_max * spec.stroke_in
    positions = grid(params, spec.stroke_in)
    i, lam = _bracket(x, positions)
    y = np.concatenate([codes_a, codes_b])
    low = spec.noise_model.operator(float(positions[i]), n, params.decimation, cps) @ y
    high = spec.noise_model.operator(float(positions[i + 1]), n, params.decimation, cps) @ y
    return tuple(float(v) for v in (1.0 - lam) * low + lam * high)
