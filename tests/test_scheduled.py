"""``pid_dpf_scheduled``: the interpolation against a hand calculation, the law at a schedule
point against that point's fixed law built field by field, the air data taken from the
flight condition wherever the law meets a plant, refusals, and the merge of the robustness
summaries the documentation is written from (``test_robustness``: the documentation is the
merged summaries')."""

import dataclasses

import numpy as np
import pytest

from drake_lvdt.actuator.aero import CONDITIONS
from drake_lvdt.actuator.params import ActuatorParams
from drake_lvdt.analysis.linearize import linearize_actuator
from drake_lvdt.analysis.sampled_data import SensorModel, build_sampled_loop, controller_law
from drake_lvdt.control import CONTROLLERS
from drake_lvdt.control.dpf_analog import TUNED, AnalogDpfParams
from drake_lvdt.control.dpf_scheduled import (CLIMB, NUMBERS, SIZING, SchedulePoint,
                                              ScheduledDpfParams)
from drake_lvdt.control.pid import PidParams
from drake_lvdt.numerics.lti import frequency_response
from drake_lvdt.studies import robustness_report
from drake_lvdt.validation import ParameterError

T = 0.002
FREQS = np.array([0.5, 4.0, 30.0, 90.0])


def two_points() -> tuple:
    # Round numbers so the interpolation is checked by hand.
    return (SchedulePoint(1000.0, (30.0, 0.05, 100.0, 3.0, 20.0, 20.0, 50.0)),
            SchedulePoint(5000.0, (50.0, 0.09, 140.0, 1.0, 10.0, 40.0, 70.0)))


def test_numbers_are_linear_in_q_between_points_and_constant_outside():
    p = ScheduledDpfParams(schedule=two_points())
    # q = 2000 Pa is a quarter of the way from 1000 to 5000: x = x0 + (x1 - x0) / 4.
    quarter = p.numbers_at(2000.0)
    assert quarter == pytest.approx({"kp_ma_per_in": 35.0, "kd": 0.06, "ki": 110.0,
                                     "gain_ma_per_kpsi": 2.5, "highpass_hz": 17.5,
                                     "lowpass_hz": 25.0, "error_lowpass_hz": 55.0}, rel=1e-12)
    assert p.numbers_at(0.0)["kp_ma_per_in"] == 30.0             # below the first point
    assert p.numbers_at(4e4)["kp_ma_per_in"] == 50.0             # beyond the last
    law = dataclasses.replace(p, dynamic_pressure_pa=2000.0).law()
    assert law.position.pid.kp_ma_per_in == pytest.approx(35.0, rel=1e-12)
    assert law.pressure.gain_ma_per_psi == pytest.approx(2.5e-3, rel=1e-12)
    assert law.position.error_lowpass_hz == pytest.approx(55.0, rel=1e-12)


def fixed_law(numbers: dict) -> AnalogDpfParams:
    """``pid_dpf_analog`` with ``numbers``, built field by field (not by ``with_numbers``)."""
    base = AnalogDpfParams()
    pid = PidParams(kp_ma_per_in=numbers["kp_ma_per_in"], kd=numbers["kd"], ki=numbers["ki"],
                    back_calculation_gain_per_s=0.0)
    position = dataclasses.replace(base.position, pid=pid,
                                   error_lowpass_hz=numbers["error_lowpass_hz"])
    pressure = dataclasses.replace(base.pressure,
                                   gain_ma_per_psi=numbers["gain_ma_per_kpsi"] / 1000.0,
                                   highpass_hz=numbers["highpass_hz"],
                                   lowpass_hz=numbers["lowpass_hz"])
    return dataclasses.replace(base, position=position, pressure=pressure)


def _law_response(law):
    a, b, c, d = law
    return frequency_response(a, b[:, 1:2], c, d[:, 1:2], FREQS, T)


@pytest.mark.parametrize("condition, numbers", [("climb", CLIMB), ("sizing", SIZING)])
def test_at_a_schedule_point_the_law_is_that_point_s_fixed_law(condition, numbers):
    scheduled = CONTROLLERS.default("pid_dpf_scheduled").at_condition(CONDITIONS[condition])
    assert scheduled.dynamic_pressure_pa == CONDITIONS[condition].q_pa
    want = fixed_law(numbers)
    np.testing.assert_allclose(_law_response(controller_law(scheduled)),
                               _law_response(controller_law(want)), rtol=1e-12)
    # The analog part too: the whole sampled loop at that condition, built from the unbound
    # scheduled law (the loop reads the plant's condition), is the fixed law's.
    plant = linearize_actuator(dataclasses.replace(ActuatorParams(),
                                                   condition=CONDITIONS[condition]), 15.0)
    got = build_sampled_loop(plant, CONTROLLERS.default("pid_dpf_scheduled"), SensorModel())
    ref = build_sampled_loop(plant, want, SensorModel())
    np.testing.assert_allclose(got.L(FREQS), ref.L(FREQS), rtol=1e-9)


def test_the_ground_point_is_the_robust_law_and_flight_points_differ():
    ground = CONTROLLERS.default("pid_dpf_scheduled").at_condition(CONDITIONS["ground"])
    assert ground.law() == CONTROLLERS.default("pid_dpf_analog")
    # Unbound (no air data): the ground point's gains, which hold over the whole set.
    assert CONTROLLERS.default("pid_dpf_scheduled").law() == ground.law()
    held = ground.at_condition(CONDITIONS["sizing"])       # q held: a reading of its own
    assert held.dynamic_pressure_pa == 0.0
    # Up to cruise's q the ground point's gains; beyond, climb's and sizing's.
    cruise = CONTROLLERS.default("pid_dpf_scheduled").at_condition(CONDITIONS["cruise"])
    assert cruise.law() == ground.law()
    climb = CONTROLLERS.default("pid_dpf_scheduled").at_condition(CONDITIONS["climb"])
    assert climb.law().position.pid.kp_ma_per_in == CLIMB["kp_ma_per_in"] != TUNED[
        "kp_ma_per_in"]


def test_the_loop_s_controller_reads_the_flight_condition():
    from pydrake.systems.framework import DiagramBuilder

    from drake_lvdt.config_io import configure
    from drake_lvdt.control import add_controller
    from drake_lvdt.control.supervised import SupervisedController

    cfg = configure(controller="pid_dpf_scheduled", first_stage="continuous",
                    actuator__condition="climb")
    builder = DiagramBuilder()
    add_controller(builder, cfg, "c")
    block = next(s for s in builder.GetSystems() if isinstance(s, SupervisedController))
    assert block._d.position.pid.kp_ma_per_in == pytest.approx(CLIMB["kp_ma_per_in"],
                                                               rel=1e-12)


def test_bad_schedules_are_refused():
    a, b = two_points()
    with pytest.raises(ParameterError, match="schedule"):
        ScheduledDpfParams(schedule=(b, a))                    # q decreasing
    with pytest.raises(ParameterError, match="schedule"):
        ScheduledDpfParams(schedule=())
    with pytest.raises(ParameterError, match="numbers"):
        SchedulePoint(0.0, (1.0, 2.0))
    with pytest.raises(ParameterError, match="dynamic_pressure_pa"):
        ScheduledDpfParams(dynamic_pressure_pa=-1.0)
    assert len(NUMBERS) == 7


def _summary(controllers, value, grid_sensors=("ideal",)):
    return {"controllers": [{"controller": c, "gm": value} for c in controllers],
            "hybrid": [{"controller": c, "kind": "step_30deg", "v": value} for c in controllers],
            "stiffness_ratios": [{"controller": c, "condition": "sizing", "v": value}
                                 for c in ("pid_tuned",) + tuple(controllers)],
            "requirements": {"normal": [6, 45, 0.5]}, "uncertainty_set": [],
            "grid": {"conditions": ["sizing"], "trims_deg": [0.0], "sensors": list(grid_sensors),
                     "optimiser_evaluations": 40, "controllers": list(controllers)}}


def test_merged_summaries_replace_only_the_later_run_s_controllers():
    old = _summary(("pid_tuned", "a", "b"), 1.0)
    new = _summary(("b", "c"), 2.0)
    m = robustness_report.merge([old, new])
    assert [e["controller"] for e in m["controllers"]] == ["pid_tuned", "a", "b", "c"]
    assert {e["controller"]: e["gm"] for e in m["controllers"]} == {
        "pid_tuned": 1.0, "a": 1.0, "b": 2.0, "c": 2.0}
    assert {e["controller"]: e["v"] for e in m["hybrid"]} == {"pid_tuned": 1.0, "a": 1.0,
                                                             "b": 2.0, "c": 2.0}
    assert sorted((e["controller"], e["v"]) for e in m["stiffness_ratios"]) == [
        ("a", 1.0), ("b", 2.0), ("c", 2.0), ("pid_tuned", 2.0)]
    assert old["controllers"][2]["gm"] == 1.0                   # the inputs are not changed
    with pytest.raises(ParameterError, match="sensors"):
        robustness_report.merge([old, _summary(("c",), 2.0, ("ideal", "x"))])
