"""A cheap stand-in for the acquisition chain in the healthy campaign: its timing, its static
error and its noise, without the LVDT circuit and the ADC samples.

The healthy campaign needs thousands of 10 s runs; through the chain (LVDT, filter, range
converter, two ADCs at 1 MSPS, demodulator) one costs 5-11 s of CPU here, with the ideal
sensor about 0.5 s. What the monitor's residual sees of the chain is (a) its timing, the
window average of channel 0 read a frame late (``analysis.sampled_data.SensorModel``),
(b) its static error, a gain and an offset per part set and temperature, and (c) its noise,
per frame nearly white and Gaussian (measured open loop at 0.238 Vrms, synchronous
demodulator: lag-1 correlation -0.04, excess kurtosis 0.12). ``SensorSurrogate`` gives the
loop exactly that: every control period (offset 0) it holds

    y_k = (1 + gain_error) x_w + offset_in + noise_sd_in n_k,   x_w = x(t_k) - v(t_k) (T - T_w / 2)

the rod's mean over the window that started a period earlier (x and v at t_k, extrapolated
back to the window's centre), n_k standard normal from the run's seed. The controller reads it
at t_(k+1), as it reads the chain's demodulated position. ``chain_characteristics`` measures
(b) and (c) on the real chain of a configuration, open loop at rest
(``open_loop.estimates_at_rest``), so each healthy run takes its own part set's.
``studies.fdi`` checks the surrogate against the chain (paired runs, the residuals'
distributions side by side) before the campaign relies on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_lvdt.validation import check_finite, check_int_at_least, check_nonnegative, \
    check_positive

#: Positions [in] and frames of the open-loop measurement of a chain's static error and noise.
CHARACTERISATION_POSITIONS_IN = (-3.0, 0.0, 3.0)
CHARACTERISATION_FRAMES = 60


@dataclass(frozen=True)
class SurrogateParams:
    """A chain's static error and noise (``chain_characteristics``) and its window.

    Parameters
    ----------
    gain_error : float
        The chain's relative gain error (finite).
    offset_in : float
        The chain's offset (finite).
    noise_sd_in : float
        Standard deviation of the per-frame noise, >= 0.
    window_s : float
        The window over which the reading averages the rod, s, > 0.
    seed : int
        Seed of the noise sequence, >= 0.
    """

    gain_error: float = 0.0
    offset_in: float = 0.0
    noise_sd_in: float = 0.0
    window_s: float = 1.2e-3
    seed: int = 0

    def __post_init__(self):
        check_finite("gain_error", self.gain_error)
        check_finite("offset_in", self.offset_in, "in")
        check_nonnegative("noise_sd_in", self.noise_sd_in, "in")
        check_positive("window_s", self.window_s, "s")
        check_int_at_least("seed", self.seed, 0)


def chain_characteristics(acq, seed: int = 0, window_s: float | None = None) -> SurrogateParams:
    """The chain ``acq``'s gain error and offset (a line through its mean estimates at
    ``CHARACTERISATION_POSITIONS_IN``) and its noise (the frames' standard deviation about
    each position's mean, pooled), with its own demodulator and noise.

    Parameters
    ----------
    acq : AcquisitionConfig
        The acquisition chain (its demodulator and noise).
    seed : int
        Seed of the first position's run (one more per position) and the surrogate's seed.
    window_s : float | None
        The surrogate's window, s; None: the chain's own (``acquisition_sensor``).
    """
    from drake_lvdt.analysis.sampled_data import acquisition_sensor
    from drake_lvdt.demod import DEMODULATORS
    from drake_lvdt.open_loop import estimates_at_rest

    name = DEMODULATORS.name_of(acq.demod)
    x = np.array(CHARACTERISATION_POSITIONS_IN)
    est = estimates_at_rest(acq, x, CHARACTERISATION_FRAMES,
                            [seed + k for k in range(x.size)], {name: acq.demod})[name]
    slope, intercept = np.polyfit(x, est.mean(axis=1), 1)
    noise = float(np.sqrt(np.mean(est.var(axis=1, ddof=1))))
    window = acquisition_sensor(acq).window_s if window_s is None else window_s
    return SurrogateParams(float(slope - 1.0), float(intercept), noise, window, seed)


class SensorSurrogate(LeafSystem):
    """Inputs ``rod_position`` [in], ``rod_velocity`` [in/s]; output
    ``measured_rod_position`` [in] (state: the reading held since the last update).

    Parameters
    ----------
    params : SurrogateParams
        The chain's static error, noise, window and seed.
    period_s : float
        The control period, s, > 0.
    """

    def __init__(self, params: SurrogateParams, period_s: float):
        super().__init__()
        check_positive("period_s", period_s, "s")
        self._p, self._period = params, period_s
        self._x = self.DeclareVectorInputPort("rod_position", 1)
        self._v = self.DeclareVectorInputPort("rod_velocity", 1)
        state = self.DeclareDiscreteState(1)
        self.DeclareStateOutputPort("measured_rod_position", state)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        self._state = state
        self._normals = np.empty(0)

    def _normal(self, k: int) -> float:
        """Frame ``k``'s standard normal: element k of the seed's sequence, a function of
        (seed, k) alone (the sequence is drawn in blocks as the run goes; a longer draw
        starts with the shorter one), so repeated or skipped updates cannot shift it."""
        if k >= self._normals.size:
            n = max(2 * self._normals.size, k + 1, 8192)
            self._normals = np.random.default_rng(self._p.seed).standard_normal(n)
        return float(self._normals[k])

    def _update(self, context, discrete_state):
        p = self._p
        k = int(round(context.get_time() / self._period))
        x = float(self._x.Eval(context)[0]) - float(self._v.Eval(context)[0]) * (
            self._period - 0.5 * p.window_s)
        noise = p.noise_sd_in * self._normal(k)
        discrete_state.get_mutable_vector(self._state).SetAtIndex(
            0, (1.0 + p.gain_error) * x + p.offset_in + noise)


