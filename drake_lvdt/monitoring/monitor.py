"""The model-based servo-loop monitor as a Drake system, at the control rate.

``ActuatorMonitor`` runs ``actuator_model.ReducedActuatorModel`` on the commanded current,
compares its predicted sensor reading with the measured rod position and evaluates the tests
of ``decision`` every control period (offset 0; like the controller it reads the pre-update
values at t_k: the current commanded and delivered over [t_{k-1}, t_k], the position the
controller reads):

    inputs   commanded_current [mA]   the controller's output
             coil_current [mA]        the current measured in the torque motor's coil
             measured_rod_position [in]
             dynamic_pressure [Pa], airspeed [m/s]   the flight condition (air data)
    outputs  servo_enable [0/1]       opens the servo driver's passivation switch
             fdi_status               ``FDI_STATUS_FIELDS``: the verdict, for a consolidation
                                      or arbitration stage (a duplex lane's own monitor)
             residuals                ``RESIDUAL_FIELDS``, for logs and the campaigns

All outputs are state (no feedthrough). During the model's alignment after power-up
(``ModelParams.alignment_s``) the tests run but are disarmed. The first test that fires
latches its bit, the time and, unless ``FdiParams.passivate`` is False (the campaigns' observing runs), the
passivation: the driver's output is cut, the critically centred valve closes and the
actuator holds the surface.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_lvdt.analysis.sampled_data import SensorModel
from drake_lvdt.monitoring.actuator_model import (MODEL_SIZE, ModelParams,
                                                  ReducedActuatorModel, model_state_at_rest)
from drake_lvdt.monitoring.decision import (CURRENT, JAM, JAM_WINDOW_FRAMES, OFC, OFC_STATE,
                                            RUNAWAY, DecisionParams, Thresholds, bandpass,
                                            excess, ofc_initial, ofc_step, persistence_step,
                                            sos_step)
from drake_lvdt.validation import check_bool, check_instance, check_positive

#: The packaged thresholds, written by ``drake-lvdt fdi`` (``studies.fdi``).
THRESHOLDS_FILE = Path(__file__).with_name("thresholds.json")

NORMAL, PASSIVATED = 0, 2
FDI_STATUS_FIELDS = ("mode", "bits", "first_detection_s", "passivation_s", "ofc_count")
RESIDUAL_FIELDS = ("residual_in", "filtered_residual_in", "predicted_rod_in",
                   "motion_in", "filtered_motion_in", "current_statistic_ma",
                   "ofc_threshold_in", "position_threshold_in")


def load_thresholds(path=None) -> Thresholds:
    """The thresholds of ``path`` (default the packaged file; none there: never fire).

    Parameters
    ----------
    path : str or Path or None
        The JSON file; None: ``THRESHOLDS_FILE``.
    """
    path = THRESHOLDS_FILE if path is None else Path(path)
    if not path.is_file():
        return Thresholds()
    return Thresholds.from_dict(json.loads(path.read_text()))


@dataclass(frozen=True)
class FdiParams:
    """The monitor: its model, its tests, their thresholds, and whether a detection
    passivates.

    Parameters
    ----------
    model : ModelParams
        The monitor's actuator model.
    decision : DecisionParams
        The tests' structure.
    thresholds : Thresholds
        The tests' thresholds (default: the packaged file's, ``load_thresholds``).
    passivate : bool
        Whether a detection opens the servo driver's passivation switch (False: the campaigns'
        observing runs).
    """

    model: ModelParams = ModelParams()
    decision: DecisionParams = DecisionParams()
    thresholds: Thresholds = field(default_factory=load_thresholds)
    passivate: bool = True

    def __post_init__(self):
        check_instance("model", self.model, ModelParams)
        check_instance("decision", self.decision, DecisionParams)
        check_instance("thresholds", self.thresholds, Thresholds)
        check_bool("passivate", self.passivate)


# State layout: model | band-passes of r and m (4 + 4), the prediction's slow tracker
# (position, velocity) | OFC counter | position run, current run | verdict (4) | residuals |
# measured and predicted histories (JAM_WINDOW_FRAMES + 1 each) | the last residuals
# (AVERAGE_HISTORY, for the position test's mean)
_M = 0
_F = _M + MODEL_SIZE
_FM = _F + 4
_MEAN = _FM + 4
_O = _MEAN + 2
_RUNS = _O + OFC_STATE
_V = _RUNS + 2
_R = _V + 4
_HY = _R + len(RESIDUAL_FIELDS)
_HP = _HY + JAM_WINDOW_FRAMES + 1
_PREV_R = _HP + JAM_WINDOW_FRAMES + 1
#: The longest mean of residuals the position test can take [frames].
AVERAGE_HISTORY = 32
STATE_SIZE = _PREV_R + AVERAGE_HISTORY


def initial_state() -> np.ndarray:
    """The monitor's state at power-up: the model at rest, the tests reset, no detection."""
    s = np.zeros(STATE_SIZE)
    s[_M:_F] = model_state_at_rest()
    s[_O:_RUNS] = ofc_initial()
    s[_V + 2] = s[_V + 3] = -1.0        # no detection, no passivation
    return s


class ActuatorMonitor(LeafSystem):
    """The monitor of the module docstring; ``sensor`` is the small-signal model of the
    position sensor (``analysis.sampled_data.acquisition_sensor`` or the ideal one).

    Parameters
    ----------
    params : FdiParams
        The monitor's model, tests and thresholds.
    period_s : float
        The control period, s, > 0.
    sensor : SensorModel
        The small-signal model of the position sensor.
    """

    def __init__(self, params: FdiParams, period_s: float, sensor: SensorModel):
        super().__init__()
        check_positive("period_s", period_s, "s")
        self._p = params
        self._model = ReducedActuatorModel(params.model, period_s, sensor)
        self._sos = bandpass(params.decision, period_s)
        if params.decision.position_average_frames > AVERAGE_HISTORY:
            from drake_lvdt.validation import ParameterError
            raise ParameterError("decision.position_average_frames",
                                 params.decision.position_average_frames,
                                 f"is invalid: the monitor keeps {AVERAGE_HISTORY} residuals")
        self._at = {}
        self._ports = {name: self.DeclareVectorInputPort(name, 1) for name in (
            "commanded_current", "coil_current", "measured_rod_position",
            "dynamic_pressure", "airspeed")}
        self._state = self.DeclareDiscreteState(initial_state())
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        ticket = {self.xd_ticket()}
        self.DeclareVectorOutputPort("servo_enable", 1, self._enable,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("fdi_status", len(FDI_STATUS_FIELDS), self._status,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("residuals", len(RESIDUAL_FIELDS), self._residuals,
                                     prerequisites_of_calc=ticket)

    def _in(self, context, name) -> float:
        return float(self._ports[name].Eval(context)[0])

    def _update(self, context, discrete_state):
        s = np.array(context.get_discrete_state(self._state).get_value())
        d = self._p.decision
        cmd, coil = self._in(context, "commanded_current"), self._in(context, "coil_current")
        y = self._in(context, "measured_rod_position")
        q = self._in(context, "dynamic_pressure")
        params = self._model.at_condition(q, self._in(context, "airspeed"))
        model = self._model.step(s[_M:_F], cmd, params)
        predicted = self._model.predicted(model)
        r = y - predicted
        t = context.get_time()
        s[_M:_F] = self._model.correct(model, r, t)
        # the model's own motion through the residual's high-pass: the same type-2 loop
        # tracking the prediction
        s[_MEAN] += self._model.period_s * s[_MEAN + 1]
        motion = predicted - s[_MEAN]
        g_position, g_bias = self._model.correction_gains(t)
        s[_MEAN] += g_position * motion
        s[_MEAN + 1] += g_bias * motion
        filtered, s[_F:_FM] = sos_step(self._sos, s[_F:_FM], r)
        filtered_motion, s[_FM:_MEAN] = sos_step(self._sos, s[_FM:_MEAN], motion)
        th = self._p.thresholds
        kappa = th.motion_ratio
        ofc_threshold, position_threshold = self._thresholds_at(q)
        s[_O:_RUNS], ofc_hit = ofc_step(s[_O:_RUNS], excess(float(filtered),
                                                            float(filtered_motion), kappa),
                                        ofc_threshold, d)
        s[_PREV_R + 1:] = s[_PREV_R:-1]              # the residuals one frame older
        s[_PREV_R] = r
        position = abs(float(np.mean(s[_PREV_R:_PREV_R + d.position_average_frames]))) \
            - kappa * abs(motion)
        s[_RUNS], pos_hit = persistence_step(s[_RUNS], position, position_threshold,
                                             d.position_frames)
        current = abs(cmd - coil)
        s[_RUNS + 1], cur_hit = persistence_step(s[_RUNS + 1], current,
                                                 self._p.thresholds.current_ma, d.current_frames)
        s[_HY + 1:_PREV_R] = s[_HY:_PREV_R - 1]      # both histories one frame older
        s[_HY], s[_HP] = y, predicted
        armed = not self._model.aligning(t)
        if not armed:                       # the tests start afresh when armed
            s[_O:_RUNS], s[_RUNS], s[_RUNS + 1] = ofc_initial(), 0.0, 0.0
            ofc_hit = pos_hit = cur_hit = False
        bits = (OFC if ofc_hit else 0) | (CURRENT if cur_hit else 0)
        if pos_hit:
            moved, expected = y - s[_HP - 1], predicted - s[_PREV_R - 1]
            # a jam: the rod followed the model less far, not against it
            bits |= JAM if abs(moved) < abs(expected) and moved * expected >= 0.0 else RUNAWAY
        self._verdict(s, bits, t)
        s[_R:_HY] = (r, filtered, predicted, motion, filtered_motion, current, ofc_threshold,
                     position_threshold)
        discrete_state.get_mutable_vector(self._state).SetFromVector(s)

    def _thresholds_at(self, q: float) -> tuple[float, float]:
        if q not in self._at:
            self._at[q] = self._p.thresholds.at(q)
        return self._at[q]

    def _verdict(self, s, bits: int, t: float) -> None:
        if not bits:
            return
        s[_V + 1] = float(int(s[_V + 1]) | bits)
        if s[_V + 2] < 0.0:
            s[_V + 2] = t
        if self._p.passivate and s[_V] != PASSIVATED:
            s[_V], s[_V + 3] = PASSIVATED, t

    def _enable(self, context, output: BasicVector):
        s = context.get_discrete_state(self._state).get_value()
        output.SetAtIndex(0, 0.0 if s[_V] == PASSIVATED else 1.0)

    def _status(self, context, output: BasicVector):
        s = context.get_discrete_state(self._state).get_value()
        output.SetFromVector([s[_V], s[_V + 1], s[_V + 2], s[_V + 3], s[_O]])

    def _residuals(self, context, output: BasicVector):
        s = context.get_discrete_state(self._state).get_value()
        output.SetFromVector(s[_R:_HY])
