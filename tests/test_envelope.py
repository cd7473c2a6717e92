"""``drake-lvdt envelope --quick``: the files and what they must show."""

import json

import pytest

from drake_lvdt.cli import main
from drake_lvdt.studies.envelope import ROW_KEYS


@pytest.fixture(scope="module")
def envelope(tmp_path_factory):
    out = tmp_path_factory.mktemp("envelope")
    assert main(["envelope", "--quick", "--out", str(out), "--jobs", "2"]) == 0
    return out, json.loads((out / "envelope.json").read_text()), json.loads(
        (out / "envelope_hybrid.json").read_text())["runs"]


def test_rows_have_exactly_the_issue_keys(envelope):
    out, data, _ = envelope
    assert set(data) == {"rows"}
    # quick grid: 2 conditions x 2 trims x 2 sensors x 4 controllers
    assert len(data["rows"]) == 32
    for row in data["rows"]:
        assert tuple(row) == ROW_KEYS
    for name in ("envelope.md", "envelope_gain_margin.png", "envelope_phase_margin.png",
                 "envelope_small_steps.png"):
        assert (out / name).stat().st_size > 0
    # 4 controllers: the 0.5 deg step at both conditions and the 30 deg step at sizing
    assert len(list((out / "traces").glob("*.csv"))) == 4 * (2 + 1)


def test_no_airflow_no_dynamic_pressure_and_the_dissertation_pid_is_unstable(envelope):
    # An independent check: with no airflow the hydraulic mode has almost no damping
    # and the dissertation's PID (ideal sensor) is unstable at 0 deg; at the sizing point it is
    # stable.
    _, data, runs = envelope
    rows = {(r["condition"], r["trim_deg"], r["sensor"], r["controller"]): r
            for r in data["rows"]}
    ground = rows[("ground", 0.0, "ideal", "pid")]
    assert ground["dynamic_pressure_pa"] == 0.0
    assert not ground["stable"] and ground["gain_margin_db"] < 0
    assert rows[("sizing", 0.0, "ideal", "pid")]["stable"]
    # ... and the hybrid loop shows the limit cycle near the hydraulic mode (~45 Hz).
    step = next(r for r in runs if r["kind"] == "step" and r["condition"] == "ground"
                and r["controller"] == "pid" and r["amplitude_deg"] == 0.5)
    assert step["tail_peak_to_peak_deg"] > 0.1
    assert 35.0 < step["tail_frequency_hz"] < 55.0


def test_the_pressure_feedback_controller_meets_6_db_and_45_deg(envelope):
    _, data, runs = envelope
    for r in data["rows"]:
        if r["controller"] == "pid_dpf":
            assert r["stable"] and r["gain_margin_db"] >= 6.0 and r["phase_margin_deg"] >= 45.0
    small = next(r for r in runs if r["kind"] == "step" and r["condition"] == "ground"
                 and r["controller"] == "pid_dpf" and r["amplitude_deg"] == 0.5)
    assert small["settled"] and small["tail_peak_to_peak_deg"] < 0.005
    big = next(r for r in runs if r["kind"] == "step" and r["condition"] == "sizing"
               and r["controller"] == "pid_dpf" and r["amplitude_deg"] == 30.0)
    assert big["settled"] and big["settling_time_s"] <= 0.75 and big["overshoot_pct"] < 1.0
    for r in runs:
        if r["kind"] == "sine" and r["controller"] == "pid_dpf":
            assert abs(r["gain_db"] - r["linear_gain_db"]) < 1.0
            assert abs(r["phase_deg"] - r["linear_phase_deg"]) < 10.0
