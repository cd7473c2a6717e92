"""The two ADS8638-like converters as Drake systems (Section 3.3).

Sampling and conversion are split the way the physics allows:

* ``AdcPairSampler`` is the sample-and-hold + mux of both converters: one discrete update per
  sample instant (1 MSPS) stores, for ADC A (secondary A) and ADC B (secondary B), the
  voltage of the channel the schedule selects, with the crosstalk of the other seven
  channels (eqs. 3.29-3.31), into a frame buffer (discrete state).
* ``AdcFrameConverter`` turns a complete frame of held voltages into output codes: harmonic
  distortion, gain/offset error, internal noise and the quantizer are memoryless per sample
  (Sections 3.3.3-3.3.5), so they are applied to the whole frame at once, in one compiled
  call for both converters, when the demodulator reads the frame. The internal noise of frame k comes from a generator
  seeded by (seed, converter, k): same seed, same codes.

Channel 0 of each converter is the range-converter output of its LVDT channel; channels 1-7
are the schedule's dummy tasks, tied to ``dummy_channel_v`` (0 V: grounded inputs).
"""

from __future__ import annotations

import functools

import numba
import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_lvdt.adc.adc_controller import AdcSchedule
from drake_lvdt.adc.converter import AdcParams, convert, crosstalk_matrix, lut_code, lut_plan
from drake_lvdt.numerics.streams import frame_key, frame_normals, key_normals, seed_keys
from drake_lvdt.validation import check_int_at_least


def mux_weights(schedule: AdcSchedule, adc, dummy_channel_v: float = 0.0):
    """What the mux passes at each sample instant of the frame, per converter (eq. 3.31):
    held = w0 * v_channel0 + dummy, the selected row of CT_M split into the channel-0 weight
    and the constant contribution of the dummy channels. Returns (w0, dummy), each (2, N).

    Parameters
    ----------
    schedule : AdcSchedule
        The channel schedule.
    adc : tuple of AdcParams
        The two converters (A, B): their crosstalk.
    dummy_channel_v : float
        Voltage of the dummy channels 1..7, V.
    """
    selected = schedule.channel_of_sample()
    w0 = np.empty((2, selected.size))
    dummy = np.empty((2, selected.size))
    for k, p in enumerate(adc):
        ct = crosstalk_matrix(p)[selected]
        w0[k] = ct[:, 0]
        dummy[k] = ct[:, 1:].sum(axis=1) * dummy_channel_v
    return w0, dummy


class AdcPairSampler(LeafSystem):
    """Input ``channel0_voltages`` [V, 2]; output ``frame_voltages`` [V, 2 x N]: the held
    (muxed, crosstalk-mixed) voltage of ADC A then ADC B at every sample of the frame.

    Double-buffered by frame parity: the samples of frame k go to slot k mod 2, and
    ``frame_voltages`` at time t is the last *completed* frame, floor(t / T_frame) - 1 (zeros
    before the first frame completes). Why not one buffer: Drake times the 1 us events as
    j * 1e-6 and the 2 ms events as k * 2e-3, and these differ by one ulp for some k
    (k = 7, 9, 13, 14, 17, 18, ...: 14000 * 1e-6 < 7 * 2e-3). Then sample 0 of frame k is
    taken strictly *before* the frame event that reads frame k - 1, and with a single buffer it
    overwrote that frame's sample 0 (invisible at constant x without noise, where whole
    carrier periods repeat, but one wrong sample per such frame with noise).

    Parameters
    ----------
    schedule : AdcSchedule
        The channel schedule.
    adc : tuple[AdcParams, AdcParams]
        The two converters (A, B).
    dummy_channel_v : float
        Voltage of the dummy channels 1..7, V.
    """

    def __init__(self, schedule: AdcSchedule = AdcSchedule(),
                 adc: tuple[AdcParams, AdcParams] = (AdcParams(), AdcParams()),
                 dummy_channel_v: float = 0.0):
        super().__init__()
        self.schedule = schedule
        n = schedule.samples_per_frame
        self._n = n
        self._w0, self._dummy = mux_weights(schedule, adc, dummy_channel_v)
        self._input = self.DeclareVectorInputPort("channel0_voltages", 2)
        self._state = self.DeclareDiscreteState(4 * n)  # slot 0 (even frames), slot 1 (odd)
        self.DeclarePeriodicDiscreteUpdateEvent(schedule.sample_period_s, 0.0, self._sample)
        self.DeclareVectorOutputPort("frame_voltages", 2 * n, self._calc_frame,
                                     {self.time_ticket(),
                                      self.discrete_state_ticket(self._state)})

    def completed_frame_index(self, t: float) -> int:
        """Index of the last frame whose samples are all taken by time t (-1: none yet).

        Parameters
        ----------
        t : float
            Time, s.
        """
        return int(np.floor(t / self.schedule.frame_period_s + 1e-6)) - 1

    def _sample(self, context, discrete_state):
        g = int(round(context.get_time() / self.schedule.sample_period_s))
        frame, j = divmod(g, self._n)
        base = 2 * self._n * (frame % 2)
        v = self._input.Eval(context)
        buf = discrete_state.get_mutable_vector(self._state)
        buf.SetAtIndex(base + j, self._w0[0, j] * v[0] + self._dummy[0, j])
        buf.SetAtIndex(base + self._n + j, self._w0[1, j] * v[1] + self._dummy[1, j])

    def _calc_frame(self, context, output: BasicVector):
        k = self.completed_frame_index(context.get_time())
        if k < 0:
            output.SetFromVector(np.zeros(2 * self._n))
            return
        base = 2 * self._n * (k % 2)
        value = context.get_discrete_state(self._state).get_value()
        output.SetFromVector(value[base:base + 2 * self._n])


#: Converter k's internal noise is the random stream 10 + k (``numerics.streams``).
NOISE_STREAMS = (10, 11)


def frame_codes(frame_voltages: np.ndarray, adc, seed: int, frame_index: int,
                stop: int | None = None, start: int = 0) -> np.ndarray:
    """Codes (2 (stop - start)) of samples start .. stop - 1 of one frame of held voltages
    (ADC A then B, 2 N; all N by default): converter k's internal noise is the generator
    (seed, 10 + k, frame)'s first draws, which numpy takes one after the other, so a frame's
    first samples get the same codes whether or not the rest are converted. With
    transition-level quantizers the pair is one compiled call (:func:`_pair_codes`).

    Parameters
    ----------
    frame_voltages : np.ndarray
        One frame of held voltages, V, ADC A then B (2 N).
    adc : tuple of AdcParams
        The two converters (A, B).
    seed : int
        The run's seed.
    frame_index : int
        Index of the frame (of the noise's generator).
    stop : int | None
        One past the last sample converted; None: all N.
    start : int
        The first sample converted (the draws before it are still taken, so the codes do
        not depend on it).
    """
    return _codes(frame_voltages, adc, pair_plan(tuple(adc)), seed, frame_index, stop, start)


def _codes(frame_voltages, adc, plan, seed, frame_index, stop, start):
    """:func:`frame_codes` with the converters' :func:`pair_plan`."""
    v = np.asarray(frame_voltages, dtype=float).reshape(2, -1)
    stop = v.shape[1] if stop is None else stop
    if plan is not None:
        return _pair_codes(v, start, stop, seed if seed < 2**63 else 0, frame_index,
                           seed_keys(seed, NOISE_STREAMS, frame_index), *plan).reshape(-1)
    draws = [frame_normals(seed, NOISE_STREAMS[k], frame_index, (stop,))
             if adc[k].internal_noise_lsb_rms > 0.0 else None for k in range(2)]
    return np.concatenate([convert(v[k, :stop], adc[k], standard_normal=draws[k])[start:]
                           for k in range(2)]).astype(float)


@functools.lru_cache(maxsize=64)
def pair_plan(adc: tuple):
    """What :func:`_pair_codes` reads for the converters ``adc`` (both with a
    transition-level quantizer; None otherwise, for ``convert``'s rounding): which have
    internal noise, and each one's :func:`~drake_lvdt.adc.converter.lut_plan`.

    Parameters
    ----------
    adc : tuple of AdcParams
        The two converters (A, B).
    """
    if any(p.quantizer == "round" for p in adc):
        return None
    (c0, b0, p0), (c1, b1, p1) = (lut_plan(p) for p in adc)
    noisy = np.array([p.internal_noise_lsb_rms > 0.0 for p in adc])
    return noisy, c0, b0, p0, c1, b1, p1


_NO_DRAWS = np.empty(0)


@numba.njit(cache=True)
def _pair_codes(v, start, stop, seed, frame_index, keys, noisy, c0, b0, p0, c1, b1, p1):
    """Codes (2, stop - start) as floats of both converters (``lut_code``): each one's draws
    of samples 0 .. stop - 1 from its stream (``streams.frame_key``), its samples from
    ``start`` converted. One call per frame instead of some thirty numpy and Python ones."""
    out = np.empty((2, stop - start))
    for k in range(2):
        constants, before, padded = (c0, b0, p0) if k == 0 else (c1, b1, p1)
        z = key_normals(frame_key(keys, k, seed, NOISE_STREAMS[k], frame_index), stop,
                        1.0) if noisy[k] else _NO_DRAWS
        for i in range(start, stop):
            out[k, i - start] = lut_code(v[k, i], noisy[k], z[i] if noisy[k] else 0.0,
                                         constants, before, padded)
    return out


class AdcFrameConverter(LeafSystem):
    """Input ``frame_voltages`` [V, 2 x N]; outputs ``frame_codes`` [2 x N] (ADC A then B)
    and ``window_codes`` [2 x W], the codes of channel 0's window (``AdcSchedule.window_slice``)
    that the demodulator reads. The window's codes are those of ``frame_codes``, but only the
    samples up to the window's end are converted: the dummy channels' samples after it (800
    of 2000 by default) cost the demodulator nothing.

    Evaluated at the end of frame k (when the demodulator reads it) it converts the samples
    of frame k - 1 ... k, i.e. the frame that just completed.

    Parameters
    ----------
    schedule : AdcSchedule
        The channel schedule.
    adc : tuple[AdcParams, AdcParams]
        The two converters (A, B).
    seed : int
        The run's seed (0 or more).
    """

    def __init__(self, schedule: AdcSchedule = AdcSchedule(),
                 adc: tuple[AdcParams, AdcParams] = (AdcParams(), AdcParams()),
                 seed: int = 0):
        super().__init__()
        check_int_at_least("seed", seed, 0)
        self.schedule, self.adc, self.seed = schedule, adc, seed
        self._plan = pair_plan(tuple(adc))
        n = schedule.samples_per_frame
        self._window = schedule.window_slice(0)
        self._input = self.DeclareVectorInputPort("frame_voltages", 2 * n)
        depends = {self.time_ticket(), self._input.ticket()}
        self.DeclareVectorOutputPort("frame_codes", 2 * n, self._convert, depends)
        self.DeclareVectorOutputPort(
            "window_codes", 2 * (self._window.stop - self._window.start),
            self._convert_window, depends)

    def frame_codes(self, frame_voltages: np.ndarray, frame_index: int,
                    stop: int | None = None, start: int = 0) -> np.ndarray:
        """:func:`frame_codes` of this system's converters and seed.

        Parameters
        ----------
        frame_voltages : np.ndarray
            One frame of held voltages, V, ADC A then B (2 N).
        frame_index : int
            Index of the frame (of the noise's generator).
        stop : int | None
            One past the last sample converted; None: all N.
        start : int
            The first sample converted.
        """
        return _codes(frame_voltages, self.adc, self._plan, self.seed, frame_index, stop,
                      start)

    def _frame_index(self, context) -> int:
        return int(round(context.get_time() / self.schedule.frame_period_s)) - 1

    def _convert(self, context, output: BasicVector):
        output.SetFromVector(self.frame_codes(self._input.Eval(context),
                                              self._frame_index(context)))

    def _convert_window(self, context, output: BasicVector):
        output.SetFromVector(self.frame_codes(self._input.Eval(context),
                                              self._frame_index(context), self._window.stop,
                                              self._window.start))
