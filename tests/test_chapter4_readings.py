"""The chapter-4 readings: each choice reaches the configuration, seeds aggregate
as they should, and the readings study runs."""

import math

import numpy as np
import pytest

from drake_lvdt.studies.chapter4 import READINGS, Reading, aggregate, planned_runs
from drake_lvdt.studies.chapter4_readings import (CHOICES, open_loop_markdown, run_sensitivity,
                                                  sensitivity_markdown, sensitivity_readings)
from drake_lvdt.validation import ParameterError


def test_the_text_reading_sets_each_choice_in_the_configuration():
    runs = {(r.table, r.column): r for r in planned_runs(["4.10"], seeds=(0,))}
    cfg = runs[("4.10", "0.595")].config
    assert cfg.acquisition.noise.injection == "node_current"
    assert cfg.acquisition.noise.channels == "common"
    assert cfg.acquisition.noise.rms_v == 0.595
    assert cfg.acquisition.noise.update_period_s == 2e-7
    assert cfg.acquisition.demod.peak_rule == "running_max"
    assert cfg.acquisition.demod.merge_crossings is False
    assert cfg.acquisition.demod.zero_cross_threshold_codes == 100.0
    assert cfg.acquisition.full_scale_ratio == pytest.approx(0.50070, abs=1e-5)
    assert cfg.acquisition.adc[0].gain_error_lsb == -2.0
    assert cfg.acquisition.adc[1].offset_error_lsb == -0.8
    assert cfg.actuator.hinge_stiffness_inlb_per_rad > 0.0
    assert runs[("4.10", "0.595")].final_value == "tail_mean"
    off = Reading(hinge_stiffness=False)
    no_spring = planned_runs(["4.10"], seeds=(0,), reading=off)[0].config
    assert no_spring.actuator.hinge_stiffness_inlb_per_rad == 0.0
    assert no_spring.actuator.hinge_damping_inlb_s_per_rad == pytest.approx(10_000.0)
    model = planned_runs(["4.10"], seeds=(0,), reading=READINGS["model"])[0].config
    assert model.acquisition.noise.injection == "series_voltage"
    assert model.acquisition.full_scale_ratio == 0.5
    assert READINGS["text"].departures() == [] and len(READINGS["model"].departures()) == 7


def test_bad_readings_are_refused():
    with pytest.raises(ParameterError, match="peak_rule"):
        Reading(peak_rule="median")
    with pytest.raises(ParameterError, match="final_value"):
        Reading(final_value="mean")


def test_aggregate_is_mean_sample_sd_and_range():
    cells = [{"steady_state_error_pct": x, "settling_time_s": s, "hardover": h}
             for x, s, h in ((1.0, 0.5, True), (2.0, None, True), (4.0, 0.7, False))]
    a = aggregate(cells)
    assert a["seeds"] == 3
    assert a["steady_state_error_pct"] == pytest.approx(7 / 3)
    assert a["steady_state_error_pct_std"] == pytest.approx(math.sqrt(((1 - 7 / 3) ** 2 + (
        2 - 7 / 3) ** 2 + (4 - 7 / 3) ** 2) / 2))
    assert (a["steady_state_error_pct_min"], a["steady_state_error_pct_max"]) == (1.0, 4.0)
    assert a["settling_time_s"] == pytest.approx(0.6) and a["settled_runs"] == 2
    assert a["hardover"] is False
    assert aggregate(cells[:1]) == cells[0]


def test_sensitivity_switches_one_choice_at_a_time():
    readings = sensitivity_readings()
    model, text = READINGS["model"], READINGS["text"]
    for choice in CHOICES:
        r = readings[f"model, text's {choice}"]
        switched = [choice] if getattr(text, choice) != getattr(model, choice) else []
        assert [f for f in r.__dataclass_fields__ if getattr(r, f) != getattr(model, f)] == \
            switched
    assert readings["text"] == text and readings["text, noise held 1 us"].noise_hold_s == 1e-6


def test_sensitivity_study_runs_and_shares_the_final_value_runs():
    from drake_lvdt.studies.chapter4 import run_readings

    shared = run_readings({"tail": Reading(), "last": Reading(final_value="last_sample")},
                          ("4.9",), seeds=(0,), jobs=1, progress=False, duration_s=0.3,
                          algorithms=("peak_detector",))
    a, b = shared["tail"]["4.9"]["peak_detector"], shared["last"]["4.9"]["peak_detector"]
    # same simulation, two readings of its final value: the last sample is one of the tail's
    assert a != b and np.isfinite(b["steady_state_error_pct"])
    res = run_sensitivity(("4.9",), seeds=(0,), jobs=2, progress=False, duration_s=0.3)
    assert set(res) == set(sensitivity_readings())
    md = sensitivity_markdown(res)
    assert "| 4.9 | peak_detector |" in md and "text, noise held 1 us" in md


def test_open_loop_rows_come_from_independent_seeds_with_intervals():
    """Each (noise reading, level) has its own seeds; a detector's mean error carries its t
    interval over the seeds, its spread the chi-square one, each containing the estimate."""
    from drake_lvdt.studies.chapter4_readings import run_open_loop

    rows = run_open_loop(levels=("0.238",), frames=4, jobs=1, progress=False, seeds=3)
    assert [set(r["seeds"]) for r in rows] == [{0, 1, 2}, {3, 4, 5}]
    for r in rows:
        c = r["synchronous"]
        lo, hi = c["mean_error_pct_ci95"]
        assert lo < c["mean_error_pct"] < hi
        lo, hi = c["std_error_pct_ci95"]
        assert lo < c["std_error_pct"] < hi
    assert "[" in open_loop_markdown(rows)


def test_a_cell_carries_the_t_interval_of_its_seeds():
    res = run_sensitivity(("4.9",), seeds=(0, 1), jobs=2, progress=False, duration_s=0.3,
                          algorithms=("peak_detector",))
    cell = res["text"]["4.9"]["peak_detector"]
    lo, hi = cell["steady_state_error_pct_ci95"]
    from scipy.stats import t
    half = t.ppf(0.975, 1) * cell["steady_state_error_pct_std"] / np.sqrt(2)
    assert (lo, hi) == pytest.approx((cell["steady_state_error_pct"] - half,
                                      cell["steady_state_error_pct"] + half))
