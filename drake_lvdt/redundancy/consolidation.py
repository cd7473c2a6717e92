"""Consolidation of redundant channels as a Drake system at the control rate.

:class:`Consolidator` holds the state of ``redundancy.cross_channel_monitor`` (the cross-channel monitor
and the reconfiguration) and, once per control frame, advances it with the channels' values
and their own monitors' status. Its outputs feed through from the inputs: the controller,
which reads the consolidated value at the frame instant t_k, sees the frame its channels
delivered then (the same data a simplex loop's controller would see), so redundancy adds no
frame of latency. The update at t_{k+1} commits the same step (Drake's simultaneous events
read the pre-update values: the update and the controller see the same inputs).

Inputs: ``channel_values`` [N], ``channel_status`` [N x STATUS_SIZE] (each channel's
``demod.monitors`` status; constant healthy status for a channel without monitors),
``flight_phase`` [0 ground, 1 flight] and ``arbiter_verdict`` [N + 1: valid, trust of each
channel] (the port an analytical-redundancy monitor connects to; the loop feeds a constant
"no verdict" until one exists). Outputs: ``consolidated_value`` (feed-through),
``servo_enable`` [0/1] (feed-through) and ``redundancy_status`` (the committed state,
``monitor.STATE_FIELDS`` + per channel ``monitor.CHANNEL_FIELDS``; its times are those of the
frame data that set them).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem

from drake_lvdt.demod.monitors import STATUS_SIZE, initial_status
from drake_lvdt.redundancy.cross_channel_monitor import MonitorStep, initial_state, state_size

#: The verdict the loop feeds while no arbiter is connected: not valid.
NO_VERDICT = 0.0


def no_verdict(channels: int) -> np.ndarray:
    """The ``arbiter_verdict`` of no arbiter: [valid = 0, trust 1 for every channel].

    Parameters
    ----------
    channels : int
        Number of channels, N.
    """
    return np.concatenate([[NO_VERDICT], np.ones(channels)])


def healthy_statuses(channels: int) -> np.ndarray:
    """The ``channel_status`` of channels without monitors: each the initial status.

    Parameters
    ----------
    channels : int
        Number of channels, N.
    """
    return np.tile(initial_status(), channels)


class Consolidator(LeafSystem):
    """The consolidation of ``channels`` values every ``period_s`` (module docstring) with the
    rules of ``monitor.monitor_step`` (``step``: a ``monitor.MonitorStep``);
    ``initial_value``: the consolidated value before the first frame.

    Parameters
    ----------
    channels : int
        Number of channels, N (``monitor.consolidate`` takes 1 to 3).
    step : MonitorStep
        The rules' fixed arguments (threshold, confirmation, fade, hold, equalization).
    period_s : float
        The control (frame) period, s.
    initial_value : float
        The consolidated value before the first frame, in the value's unit.
    """

    def __init__(self, channels: int, step: MonitorStep, period_s: float,
                 initial_value: float = 0.0):
        super().__init__()
        self.channels, self.step, self.period_s = channels, step, period_s
        self._values = self.DeclareVectorInputPort("channel_values", channels)
        self._status = self.DeclareVectorInputPort("channel_status", channels * STATUS_SIZE)
        self._phase = self.DeclareVectorInputPort("flight_phase", 1)
        self._verdict = self.DeclareVectorInputPort("arbiter_verdict", channels + 1)
        self._state = self.DeclareDiscreteState(initial_state(channels, initial_value))
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        depends = {self.xd_ticket(), self._values.ticket(), self._status.ticket(),
                   self._phase.ticket(), self._verdict.ticket()}
        self.DeclareVectorOutputPort("consolidated_value", 1, self._value, depends)
        self.DeclareVectorOutputPort("servo_enable", 1, self._enable, depends)
        self.DeclareStateOutputPort("redundancy_status", self._state)
        self._size = state_size(channels)
        # a pure function of its key, so one memo serves every context
        self._memo = (None, None)

    def _advance(self, context, t: float):
        state = context.get_discrete_state(self._state).get_value()
        inputs = (self._values.Eval(context), self._status.Eval(context),
                  self._phase.Eval(context), self._verdict.Eval(context))
        return self.step(state, inputs[0], inputs[1], t, float(inputs[2][0]), inputs[3])

    def _tentative(self, context):
        """The step's (value, enable) for the present inputs, memoised on them: Drake
        re-evaluates the output at every integrator stage (its sources, the multiplexers and
        constant sources, are declared time-dependent), while it changes at frame instants."""
        state = context.get_discrete_state(self._state).get_value()
        inputs = (self._values.Eval(context), self._status.Eval(context),
                  self._phase.Eval(context), self._verdict.Eval(context))
        key = b"".join(np.asarray(a, dtype=float).tobytes() for a in (state, *inputs))
        if key != self._memo[0]:
            _, value, enable = self.step(state, inputs[0], inputs[1], -1.0,
                                         float(inputs[2][0]), inputs[3])
            self._memo = (key, (value, enable))
        return self._memo[1]

    def _update(self, context, discrete_state):
        if context.get_time() < 0.5 * self.period_s:
            return                      # no frame delivered yet
        # the inputs are the frame the channels delivered at the previous instant
        new, _, _ = self._advance(context, context.get_time() - self.period_s)
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)

    def _value(self, context, output):
        # the time stamps of a tentative step are not kept: only the value is output
        output.SetAtIndex(0, self._tentative(context)[0])

    def _enable(self, context, output):
        output.SetAtIndex(0, self._tentative(context)[1])
