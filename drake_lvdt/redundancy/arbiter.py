"""The model-based arbiter of a disagreement between two channels, a Drake system.

Two channels that disagree by more than the cross-channel threshold T, with neither's own
monitors flagging (a core that stops following the rod), cannot be told apart by comparing
them. The arbiter tells them apart by analytical redundancy: it runs the monitor's reduced
actuator model (``monitoring.actuator_model``) on the servo current that reaches the
actuator and trusts a channel whose reading is within ``gate_fraction`` T of the model's
predicted reading, the residual averaged over the last ``average_frames`` frames (the series
noise's frame-to-frame part averages out; the confirmation takes as many frames). With
``gate_fraction`` at most 1/2, two channels whose mean residuals are more than T apart cannot
both be within the gate; the consolidator acts on a verdict that names exactly one channel
failed, so one that trusts both or neither leaves it to its own rules.

The model is pulled towards the consolidated position by its slow correction only while the
channels agree within ``agree_fraction`` T: from there on it runs on the current alone, so
the failed channel cannot drag the prediction towards itself. With both fractions 1/2, a
core that stops leaves the healthy channel within T/4 plus the model's own drift of the
prediction at the confirmation, and the stopped one at least 3T/4 from it.

    inputs   servo_current [mA]                 the current that reaches the actuator
             channel_rod_positions [in, N]      the channels' raw values
             consolidated_rod_position [in]     what the controller reads
    outputs  arbiter_verdict [N + 1]            [valid, trust of channel 1 .. N]
                                                (``consolidation``'s input)
             gate_ratios [N]                    each channel's |mean residual| / gate
                                                (logged: the verdict's margin)

The verdict is state, computed at t_k from the values the consolidator reads at t_k and
output from then on (the consolidator uses it one frame later, within its confirmation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_lvdt.analysis.sampled_data import SensorModel
from drake_lvdt.monitoring.actuator_model import (MODEL_SIZE, ModelParams,
                                                  ReducedActuatorModel, model_state_at_rest)
from drake_lvdt.validation import check_instance, check_int_at_least, check_positive, check_range

#: Valid flag of a verdict: the arbiter has a prediction to compare with.
VALID = 1.0


@dataclass(frozen=True)
class ArbiterParams:
    """The model-based arbiter (``redundancy.arbiter``): the gate and the agreement band as
    fractions of the cross-channel threshold, and the model it runs (the nominal actuator,
    its correction and alignment).

    Parameters
    ----------
    gate_fraction : float
        The trust gate as a fraction of the cross-channel threshold, 1e-3..0.5.
    agree_fraction : float
        The band within which the channels agree (the model is corrected) as a fraction of the
        cross-channel threshold, 1e-3..1.
    average_frames : int
        Frames over which each channel's residual is averaged, >= 1.
    model : ModelParams
        The model the arbiter runs (the nominal actuator, its correction and alignment).
    """

    gate_fraction: float = 0.5
    agree_fraction: float = 0.5
    average_frames: int = 4
    model: ModelParams = ModelParams()

    def __post_init__(self):
        # above 1/2 two channels a threshold apart could both be within the gate
        check_range("gate_fraction", self.gate_fraction, 1e-3, 0.5)
        check_range("agree_fraction", self.agree_fraction, 1e-3, 1.0)
        check_int_at_least("average_frames", self.average_frames, 1)
        check_instance("model", self.model, ModelParams)


def verdict(residuals_in, gate_in: float) -> np.ndarray:
    """[valid, trust of each channel] from each channel's mean residual (value - predicted):
    trust 1 within ``gate_in``, 0 otherwise.

    Parameters
    ----------
    residuals_in : array_like
        Each channel's mean residual (value - predicted), in.
    gate_in : float
        The gate, in.
    """
    r = np.asarray(residuals_in, dtype=float)
    return np.concatenate([[VALID], (np.abs(r) <= gate_in).astype(float)])


class ModelArbiter(LeafSystem):
    """The arbiter of the module docstring for ``channels`` channels compared at
    ``threshold_in`` [in]; ``condition`` the flight condition (its dynamic pressure and
    airspeed set the model's hinge load), ``sensor`` the channels' small-signal sensor model
    (``analysis.sampled_data.acquisition_sensor``: the reading's delay).

    Parameters
    ----------
    params : ArbiterParams
        The arbiter's gate, agreement band, averaging and model.
    channels : int
        Number of channels, N.
    threshold_in : float
        The cross-channel threshold T, > 0.
    period_s : float
        The control period, s.
    condition : FlightCondition
        The flight condition (its dynamic pressure and airspeed set the model's hinge load).
    sensor : SensorModel
        The channels' small-signal sensor model (the reading's delay).
    """

    def __init__(self, params: ArbiterParams, channels: int, threshold_in: float,
                 period_s: float, condition, sensor: SensorModel):
        super().__init__()
        check_positive("threshold_in", threshold_in, "in")
        self._model = ReducedActuatorModel(params.model, period_s, sensor)
        self._actuator = self._model.at_condition(condition.q_pa, condition.airspeed_m_s)
        self._gate = params.gate_fraction * threshold_in
        self._agree = params.agree_fraction * threshold_in
        self._n, self._k = channels, params.average_frames
        self._current = self.DeclareVectorInputPort("servo_current", 1)
        self._values = self.DeclareVectorInputPort("channel_rod_positions", channels)
        self._measured = self.DeclareVectorInputPort("consolidated_rod_position", 1)
        # model | verdict | the last average_frames residuals of each channel (at power-up
        # the rod rests where the model starts: residuals 0)
        initial = np.concatenate([model_state_at_rest(), [0.0], np.ones(channels),
                                  np.zeros(channels * self._k)])
        self._state = self.DeclareDiscreteState(initial)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        ticket = {self.xd_ticket()}
        self.DeclareVectorOutputPort("arbiter_verdict", channels + 1, self._verdict,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("gate_ratios", channels, self._ratios,
                                     prerequisites_of_calc=ticket)

    def _update(self, context, discrete_state):
        s = np.array(context.get_discrete_state(self._state).get_value())
        model = self._model.step(s[:MODEL_SIZE], float(self._current.Eval(context)[0]),
                                 self._actuator)
        predicted = self._model.predicted(model)
        x = self._values.Eval(context)
        if np.ptp(x) <= self._agree:
            r = float(self._measured.Eval(context)[0]) - predicted
            model = self._model.correct(model, r, context.get_time())
        s[:MODEL_SIZE] = model
        start = MODEL_SIZE + 1 + self._n
        history = s[start:].reshape(self._k, self._n)
        history[1:] = history[:-1].copy()            # one frame older
        history[0] = x - predicted
        s[start:] = history.ravel()
        s[MODEL_SIZE:start] = verdict(history.mean(axis=0), self._gate)
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)

    def _verdict(self, context, output: BasicVector):
        s = context.get_discrete_state(self._state).get_value()
        output.SetFromVector(s[MODEL_SIZE:MODEL_SIZE + 1 + self._n])

    def _ratios(self, context, output: BasicVector):
        s = context.get_discrete_state(self._state).get_value()
        history = s[MODEL_SIZE + 1 + self._n:].reshape(self._k, self._n)
        output.SetFromVector(np.abs(history.mean(axis=0)) / self._gate)
