"""``drake-lvdt envelope --quick``: the files and what they must show."""

import json
from dataclasses import replace

import numpy as np
import pytest

from drake_lvdt.cli import main
from drake_lvdt.config import LoopConfig
from drake_lvdt.loop import simulate
from drake_lvdt.runner import spawn_seed_sets
from drake_lvdt.studies.envelope import (ROW_KEYS, EnvelopeGrid, corner_configs, over_seeds,
                                         seeded_runs)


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
    # 4 controllers x 2 sensors: the 0.5 deg step at both conditions and the 30 deg step at
    # sizing (one trace per run: its first seed's)
    assert len(list((out / "traces").glob("*.csv"))) == 4 * 2 * (2 + 1)


def test_noisy_hybrid_runs_carry_their_seeds_and_intervals(envelope):
    _, _, runs = envelope
    for r in runs:
        noisy = r["sensor"] != "ideal"
        assert r["seeds"] == (2 if noisy else 1) and len(set(r["seed_values"])) == r["seeds"]
        key = "overshoot_pct" if r["kind"] == "step" else "gain_db"
        assert (r[f"{key}_ci95"] is not None) == noisy
        if r["kind"] == "step":
            assert (r["settled_ci95"] is not None) == noisy
        assert r[key] == pytest.approx(np.mean(r["per_seed"][key]))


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


def _tiny_grid():
    return EnvelopeGrid(conditions=("ground",), trims_deg=(0.0,), controllers=("pid_dpf",),
                        sensors=("ideal",), corner_conditions=("ground",),
                        corner_trims_deg=(0.0,), sine_frequencies_hz=(2.0,), seeds=3)


def test_seeds_are_spawned_per_run_independent_and_reproducible():
    runs = corner_configs(LoopConfig(), _tiny_grid())
    items, groups = seeded_runs(runs, 0, 3)
    ideal = [g for g, (label, _) in zip(groups, runs) if label["sensor"] == "ideal"]
    noisy = [g for g, (label, _) in zip(groups, runs) if label["sensor"] != "ideal"]
    assert len(ideal) == len(noisy) == 2             # a step and a sine per sensor
    assert all(len(g) == 1 and items[g[0]][1].simulation.seed == 0 for g in ideal)
    seeds = [items[i][1].simulation.seed for g in noisy for i in g]
    assert len(seeds) == 6 and len(set(seeds)) == 6  # every run, every seed its own
    assert seeded_runs(runs, 0, 3)[0] == items       # the same root: the same seeds
    assert spawn_seed_sets(0, 0, 2, 2) == [s[:2] for s in spawn_seed_sets(0, 0, 2, 8)]
    assert not set(seeds) & {s for g in spawn_seed_sets(1, 0, 4, 3) for s in g}
    assert not set(seeds) & {s for g in spawn_seed_sets(0, 1, 4, 3) for s in g}
    # two seeds: different noise; the same seed again: the same bits
    step = [items[i][1] for i in noisy[0]]
    short = [replace(c, simulation=replace(c.simulation, duration_s=0.25)) for c in step]
    a, b, again = (simulate(c).measured_rod_in for c in (short[0], short[1], short[0]))
    assert np.array_equal(a, again) and not np.array_equal(a, b)


def test_a_run_over_seeds_is_the_mean_with_its_t_and_clopper_pearson_intervals():
    def result(settling, overshoot, frequency):
        return dict(kind="step", condition="ground", settled=settling is not None,
                    settling_time_s=settling, overshoot_pct=overshoot, final_error_pct=0.0,
                    tail_peak_to_peak_deg=1e-4, tail_frequency_hz=frequency, wall_s=1.0,
                    traces={"t_s": [0.0]})
    rows = [result(0.1, 1.0, None), result(0.2, 2.0, 40.0), result(0.3, 3.0, None),
            result(None, 4.0, None)]
    r = over_seeds(rows, [5, 6, 7, 8])
    # overshoot 1..4: mean 2.5, s = sqrt(5/3), t(0.975, 3) = 3.182446: half width 2.054260
    assert r["overshoot_pct"] == 2.5
    assert r["overshoot_pct_ci95"] == pytest.approx([0.445740, 4.554260], abs=2e-6)
    # settling over the three seeds that settled: 0.2 +- t(0.975, 2) 0.1 / sqrt(3), t = 4.302653
    assert r["settling_time_s"] == pytest.approx(0.2)
    assert r["settling_time_s_ci95"] == pytest.approx([0.2 - 0.248414, 0.2 + 0.248414],
                                                      abs=1e-6)
    assert r["tail_frequency_hz"] == 40.0 and r["tail_frequency_hz_ci95"] is None
    # 3 of 4 settled: not all; the ends solve P(X >= 3 | p) = 4 p^3 - 3 p^4 = 0.025 and
    # P(X <= 3 | p) = 1 - p^4 = 0.025
    assert not r["settled"] and r["settled_seeds"] == 3 and r["seeds"] == 4
    roots = np.roots([-3.0, 4.0, 0.0, 0.0, -0.025])
    lo = [z.real for z in roots if abs(z.imag) < 1e-12 and 0 < z.real < 1][0]
    assert r["settled_ci95"] == pytest.approx([lo, 0.975 ** 0.25], rel=1e-7)
    assert r["wall_s"] == 4.0 and r["seed_values"] == [5, 6, 7, 8] and "traces" in r


def test_seeds_below_two_are_refused(tmp_path, capsys):
    assert main(["envelope", "--seeds", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "--seeds = 1" in err and ">= 2" in err
    with pytest.raises(ValueError, match="seeds = 1"):
        EnvelopeGrid(seeds=1)
