"""The digital demodulator as a Drake system: once per 2 ms frame (Section 3.4.1, Fig. 3.34).

On the frame's data-ready instant it takes the channel-0 window of both converters' codes,
runs the selected estimator (pure numpy, a ``frame.Demodulator``, through
``frame.demodulate``) and holds the rod position in inches until the next frame. A frame the
estimator rejects (too few half-waves) keeps the last valid position and clears
``frame_valid``. With the default ``missing_crossings="whole_window"`` of the zero-crossing
estimators a dead (shorted) channel is *not* rejected:
as in the dissertation's Appendix A it yields |r| ~ 1, i.e. ~+-10 in, and the loop drives the
surface hard over; ``"invalid"`` rejects it instead.

Event order at a frame boundary t_k (all simultaneous events read the pre-update state): the
demodulator converts and demodulates frame k-1 (samples in [t_{k-1}, t_k)); the PID, at the
same instant, still reads the position of the frame before. So the controller sees the rod
one frame (2 ms) plus the window (1.2 ms) late, as a real frame-synchronous FCC would.

Monitors (``monitors=MonitorParams(...)``, off by default). In the same update, after the
algorithm, the frame goes through the checks of ``drake_lvdt.demod.monitors`` (sum, ratio,
loss of signal, ADC clipping, frame validity) and the hold / passivate logic: a faulty frame's
position is never used (the last valid one is held), a fault that persists for more than
``hold_frames`` frames (or recurs more than ``max_episodes`` times) latches the passivation.
Outputs ``fault_status`` (the logic's state: mode, bits, latched bits, first detection time,
...; see ``monitors.STATUS_FIELDS``) and ``servo_enable`` (1, or 0 once passivated: the loop
multiplies the servo current by it, :class:`ServoCurrentGate`). Without monitors these two
ports hold their initial values and nothing else changes.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import LeafSystem
from scipy.signal import lfilter_zi

from drake_lvdt.adc.adc_controller import AdcSchedule
from drake_lvdt.demod.frame import FrameSpec, demodulate, track_frame, tracks
from drake_lvdt.demod.monitors import (PASSIVATED, MonitorParams, frame_monitors,
                                       initial_status, passivation_step)
from drake_lvdt.validation import ParameterError


class Demodulator(LeafSystem):
    """Input ``window_codes`` [2 x W] (channel 0's window of each converter,
    ``AdcFrameConverter``); outputs ``rod_position`` [in], ``channel_amplitudes`` [codes, 2],
    ``frame_valid`` [0/1], ``fault_status`` and ``servo_enable`` [0/1].

    ``params`` selects the estimator (a ``frame.Demodulator``), ``spec`` describes the
    frame (carrier, sample rate, digital offset, full-scale ratio, stroke).

    Parameters
    ----------
    params : frame.Demodulator
        The estimator.
    spec : FrameSpec
        The frame (carrier, sample rate, digital offset, full-scale ratio, stroke).
    schedule : AdcSchedule
        The ADC schedule (its channel-0 window and frame period).
    initial_position_in : float
        Position held before the first valid frame, in.
    monitors : MonitorParams | None
        The frame monitors and passivation; None: no monitors.
    nominal_sum_codes : float | None
        The healthy Va + Vb, codes, for the monitors; None: ``monitors.nominal_sum_codes``.
    post_filter : tuple or None
        (b, a) of a digital low-pass on the position, once per frame (``demod.post_filter``); None:
        no filter.
    """

    def __init__(self, params, spec: FrameSpec, schedule: AdcSchedule,
                 initial_position_in: float = 0.0,
                 monitors: MonitorParams | None = None,
                 nominal_sum_codes: float | None = None, post_filter=None):
        super().__init__()
        # post_filter: (b, a) of a low-pass on the position (``post_filter``), or None. It
        # filters the position the demodulator holds, once per frame, in this update.
        self._filter = None
        if post_filter is not None:
            b, a = (np.asarray(c, dtype=float) for c in post_filter)
            self._filter = (b / a[0], a / a[0])
        self.params, self.spec, self.schedule = params, spec, schedule
        self.monitors = monitors
        if monitors is not None:
            nominal = monitors.nominal_sum_codes if nominal_sum_codes is None \
                else nominal_sum_codes
            if nominal is None:
                raise ParameterError("monitors.nominal_sum_codes", None,
                                     "is missing: the monitors need the healthy Va + Vb in "
                                     "codes (give it here or in MonitorParams)")
            self.nominal_sum_codes = float(nominal)
        window = schedule.window_slice(0)
        self._input = self.DeclareVectorInputPort("window_codes",
                                                  2 * (window.stop - window.start))
        position = self.DeclareDiscreteState([initial_position_in])
        self._tracker = None
        if tracks(params):                 # the estimator's own state (e.g. a tracking loop)
            self._tracker = self.DeclareDiscreteState(params.initial_state(
                initial_position_in / spec.stroke_in * spec.r_max))
        if self._filter is not None:
            b, a = self._filter
            # direct form II transposed, at rest at the initial position
            self._raw = self.DeclareDiscreteState([initial_position_in])
            self._taps = self.DeclareDiscreteState(lfilter_zi(b, a) * initial_position_in)
        amplitudes = self.DeclareDiscreteState(2)
        valid = self.DeclareDiscreteState([0.0])
        status = self.DeclareDiscreteState(initial_status())
        enable = self.DeclareDiscreteState([1.0])
        self._groups = (position, amplitudes, valid)
        self._status, self._enable = status, enable
        self.DeclarePeriodicDiscreteUpdateEvent(schedule.frame_period_s, 0.0, self._update)
        self.DeclareStateOutputPort("rod_position", position)
        self.DeclareStateOutputPort("channel_amplitudes", amplitudes)
        self.DeclareStateOutputPort("frame_valid", valid)
        self.DeclareStateOutputPort("fault_status", status)
        self.DeclareStateOutputPort("servo_enable", enable)

    def _update(self, context, discrete_state):
        if context.get_time() < 0.5 * self.schedule.frame_period_s:
            return  # no complete frame yet
        codes = self._input.Eval(context).reshape(2, -1)
        if self._tracker is None:
            x, va, vb, ok = demodulate(codes[0], codes[1], self.spec, self.params)
        else:
            state = context.get_discrete_state(self._tracker).get_value()
            state, (x, va, vb, ok) = track_frame(state, codes[0], codes[1], self.spec,
                                                 self.params, self.schedule.frame_period_s)
            discrete_state.get_mutable_vector(self._tracker).SetFromVector(state)
        position, amplitudes, valid = self._groups
        discrete_state.get_mutable_vector(amplitudes).SetFromVector([va, vb])
        discrete_state.get_mutable_vector(valid).SetAtIndex(0, 1.0 if ok else 0.0)
        if self.monitors is None:
            if self._filter is not None:
                self._filtered(context, discrete_state, x if ok else None)
            elif ok:
                discrete_state.get_mutable_vector(position).SetAtIndex(0, x)
            return
        result = frame_monitors(codes[0], codes[1], self.spec, va, vb, ok,
                                self.nominal_sum_codes, self.monitors)
        status = context.get_discrete_state(self._status).get_value()
        new_status, use = passivation_step(status, result.bits, context.get_time(),
                                           self.monitors)
        discrete_state.get_mutable_vector(self._status).SetFromVector(new_status)
        if self._filter is not None:
            self._filtered(context, discrete_state, x if use else None)
        elif use:
            discrete_state.get_mutable_vector(position).SetAtIndex(0, x)
        if new_status[0] == PASSIVATED:
            discrete_state.get_mutable_vector(self._enable).SetAtIndex(0, 0.0)


    def _filtered(self, context, discrete_state, x):
        """One filter step on the held position (``x``, or the last one if None)."""
        raw = context.get_discrete_state(self._raw).get_value()[0] if x is None else x
        z = context.get_discrete_state(self._taps).get_value()
        b, a = self._filter
        y = b[0] * raw + z[0]
        new = np.append(z[1:], 0.0) + b[1:] * raw - a[1:] * y
        discrete_state.get_mutable_vector(self._raw).SetAtIndex(0, raw)
        discrete_state.get_mutable_vector(self._taps).SetFromVector(new)
        discrete_state.get_mutable_vector(self._groups[0]).SetAtIndex(0, y)


class ServoCurrentGate(LeafSystem):
    """``servo_current`` [mA] times ``servo_enable`` [0/1]: the passivation switch between the
    PID and the servo amplifier (zero current once the demodulator passivates)."""

    def __init__(self):
        super().__init__()
        self._current = self.DeclareVectorInputPort("servo_current", 1)
        self._enable = self.DeclareVectorInputPort("servo_enable", 1)
        self.DeclareVectorOutputPort("gated_current", 1, self._calc)

    def _calc(self, context, output):
        output.SetAtIndex(0, self._current.Eval(context)[0] * self._enable.Eval(context)[0])
