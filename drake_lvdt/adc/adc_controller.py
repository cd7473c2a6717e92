"""ADC controller: the channel schedule of one 2 ms control frame (Section 3.4, Figs. 3.32-3.33).

A schedule is a table of (channel, window) pairs that must fill the control period exactly
(``sum T_w = 1 / CLAW_rate = 2 ms``). In each window the mux selects that channel and the ADC
converts it at every sample instant (eq. 3.38 with the sample period as the simulation step).
When the last window ends and channel 0 is selected again, the data-ready flag is raised and
the demodulator processes the frame. Both ADCs share one schedule (as in Section 3.5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_lvdt.adc.converter import AdcParams
from drake_lvdt.validation import ParameterError, check_positive

#: Default: channel 0 (the LVDT channel) for 1.2 ms, then seven dummy tasks in 0.8 ms.
DEFAULT_WINDOWS = ((0, 1.2e-3),) + tuple((k, 0.8e-3 / 7) for k in range(1, 8))


@dataclass(frozen=True)
class AdcSchedule:
    """Channel windows of one frame. ``windows`` = ((channel, duration_s), ...).

    Parameters
    ----------
    windows : tuple
        The frame's windows, ((channel, duration_s), ...) in order, channel 0..channels - 1,
        durations in s summing to ``frame_period_s``.
    frame_period_s : float
        Length of the frame (the control period), s: a whole number of sample periods.
    sample_period_s : float
        ADC sample period, s.
    channels : int
        Number of mux channels.
    """

    windows: tuple = DEFAULT_WINDOWS
    frame_period_s: float = math.fsum(d for _, d in DEFAULT_WINDOWS)
    sample_period_s: float = 1.0 / AdcParams.sample_rate_hz
    channels: int = AdcParams.channels

    def __post_init__(self):
        check_positive("frame_period_s", self.frame_period_s, "s")
        check_positive("sample_period_s", self.sample_period_s, "s")
        if not self.windows:
            raise ParameterError("windows", self.windows,
                                 "is empty: give at least one (channel, duration_s)")
        total = 0.0
        for k, (channel, duration) in enumerate(self.windows):
            if not (isinstance(channel, (int, np.integer)) and 0 <= channel < self.channels):
                raise ParameterError(f"windows.{k}.channel", channel,
                                     f"is outside [0, {self.channels - 1}]")
            if not duration > 0:
                raise ParameterError(f"windows.{k}.duration_s", duration,
                                     "is invalid: must be > 0", "s")
            total += duration
        if abs(total - self.frame_period_s) > 1e-9 * self.frame_period_s + 1e-12:
            raise ParameterError(
                "windows", self.windows,
                f"is invalid: the schedule windows sum to {total * 1e3:.6g} ms but must fill the "
                f"control period of {self.frame_period_s * 1e3:.6g} ms exactly (1 / CLAW rate)")
        n = self.frame_period_s / self.sample_period_s
        if abs(n - round(n)) > 1e-6:
            raise ParameterError("frame_period_s", self.frame_period_s,
                                 f"is invalid: must be a whole number of sample periods "
                                 f"({self.sample_period_s} s)", "s")

    @property
    def samples_per_frame(self) -> int:
        return int(round(self.frame_period_s / self.sample_period_s))

    def channel_of_sample(self) -> np.ndarray:
        """Selected channel at every sample instant of the frame (eq. 3.38: N = T_w / MST)."""
        edges = np.cumsum([0.0] + [d for _, d in self.windows]) / self.sample_period_s
        starts = np.round(edges).astype(int)
        channel = np.empty(self.samples_per_frame, dtype=int)
        for (ch, _), a, b in zip(self.windows, starts[:-1], starts[1:]):
            channel[a:b] = ch
        return channel

    def window_slice(self, channel: int = 0) -> slice:
        """Sample indices of the first window of ``channel`` (the LVDT window).

        Parameters
        ----------
        channel : int
            The channel whose first window is wanted.
        """
        sel = np.flatnonzero(self.channel_of_sample() == channel)
        if sel.size == 0:
            raise ParameterError("channel", channel, "has no window in the schedule")
        end = sel[0] + np.argmax(np.diff(np.append(sel, sel[-1] + 2)) != 1) + 1
        return slice(int(sel[0]), int(end))


class AdcController(LeafSystem):
    """Outputs the mux selection and the data-ready flag as functions of time.

    ``selected_channel``: the channel sampled at the current instant; ``data_ready``: 1.0 at
    the first sample of each frame (the previous frame is complete), else 0.0. The samplers use
    the same table directly (one lookup per sample instead of one port evaluation).

    Parameters
    ----------
    schedule : AdcSchedule
        The channel schedule.
    """

    def __init__(self, schedule: AdcSchedule = AdcSchedule()):
        super().__init__()
        self.schedule = schedule
        self._channel = schedule.channel_of_sample().astype(float)
        self.DeclareVectorOutputPort("selected_channel", 1, self._calc_channel,
                                     {self.time_ticket()})
        self.DeclareVectorOutputPort("data_ready", 1, self._calc_ready, {self.time_ticket()})

    def _sample_count(self, context) -> int:
        """Sample instants elapsed since t = 0 (robust to j * 1e-6 landing one ulp low)."""
        return int(np.floor(context.get_time() / self.schedule.sample_period_s + 1e-6))

    def _index(self, context) -> int:
        return self._sample_count(context) % self.schedule.samples_per_frame

    def _calc_channel(self, context, output: BasicVector):
        output.SetAtIndex(0, self._channel[self._index(context)])

    def _calc_ready(self, context, output: BasicVector):
        # First sample period of frames 1, 2, ...: at t = 0 no frame has completed yet (the
        # whole first sample period of frame 0, not just t = 0, reports 0).
        g = self._sample_count(context)
        ready = g % self.schedule.samples_per_frame == 0 and g >= self.schedule.samples_per_frame
        output.SetAtIndex(0, 1.0 if ready else 0.0)
