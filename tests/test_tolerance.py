"""Tolerance model, Dask runner and stack-up methods against hand calculations and closed
forms."""

import math
from dataclasses import replace

import numpy as np
import pytest

from drake_lvdt.config import LoopConfig
from drake_lvdt.config_io import get_path, replace_path
from drake_lvdt.dask_runner import TABLE, run_samples
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.sensor.range_converter import transfer_coefficients
from drake_lvdt.studies.montecarlo import (evaluate, make_study, regression_shares, rss_of,
                                           within_probability)
from drake_lvdt.tolerance.model import Tolerance, load_tolerances, nominal_config
from drake_lvdt.validation import ParameterError


def test_value_is_the_hand_calculation():
    copper = Tolerance("acquisition.lvdt.secondary_a_resistance_ohm", 150.0, 0.05, "relative",
                       "uniform", 0.00393, 0.0, 20.0)
    assert copper.value(1.0, 0.0, 125.0) == pytest.approx(150.0 * 1.05 * (1 + 0.00393 * 105))
    offset = Tolerance("acquisition.converter.opamp.offset_voltage_v", 0.0, 50e-6, "absolute",
                       "uniform", 0.0, 0.25e-6, 25.0)
    assert offset.value(-1.0, 1.0, 125.0) == pytest.approx(-50e-6 + 0.25e-6 * 100.0)
    assert offset.value() == 0.0


def test_draws_have_the_stated_spread():
    rng = np.random.default_rng(5)
    n = 20000
    for dist, sigma in (("uniform", 1 / math.sqrt(3)), ("normal", 1 / 3)):
        row = Tolerance("p", 1.0, 0.01, "relative", dist)
        u = np.array([row.draw(rng)[0] for _ in range(n)])
        assert np.std(u) == pytest.approx(sigma, rel=0.03)
        assert row.sigma_u == pytest.approx(sigma)
        if dist == "uniform":
            assert np.all(np.abs(u) <= 1.0)
    # normal cut at 3 sigma: var = 1 - 2 a phi(a) / (Phi(a) - Phi(-a)), a = 3 (closed form)
    a = 3.0
    phi = math.exp(-a * a / 2) / math.sqrt(2 * math.pi)
    cdf = 0.5 * (1 + math.erf(a / math.sqrt(2)))
    sigma = math.sqrt(1 - 2 * a * phi / (2 * cdf - 1)) / 3.0
    row = Tolerance("p", 1.0, 0.01, "relative", "truncated")
    u = np.array([row.draw(rng)[0] for _ in range(n)])
    assert np.all(np.abs(u) <= 1.0)
    assert row.sigma_u == pytest.approx(sigma, rel=1e-9)
    assert np.std(u) == pytest.approx(sigma, rel=0.03)


def test_default_table_is_the_default_design():
    rows = load_tolerances()
    cfg = LoopConfig()
    assert len(rows) >= 20
    for r in rows:
        assert r.source, r.path
        for path in () if r.demod_fields else r.paths:
            assert float(get_path(cfg, path)) == pytest.approx(r.nominal, rel=1e-12, abs=1e-15)
        for field in r.demod_fields:        # every demodulator that has it, at its default
            owners = [n for n in DEMODULATORS.names()
                      if hasattr(DEMODULATORS.default(n), field)]
            assert owners, field
            for n in owners:
                assert getattr(DEMODULATORS.default(n), field) == r.nominal
    # the firmware keeps the nominal design's constants
    nominal = nominal_config(cfg, rows)
    assert nominal.acquisition.frame_spec() == cfg.acquisition.frame_spec()


def test_each_channel_draws_its_own_converter_and_both_share_the_reference():
    """The default table: channel B's resistors and op-amp are rows of their own, drawn
    apart from channel A's; the one reference is one row setting both converters. A path
    into ``converter_b`` starts from channel A's converter, also when A's is the filter's
    derived design (the complete filter's)."""
    from drake_lvdt.config_io import update
    from drake_lvdt.tolerance.model import apply, draw_sample

    rows = load_tolerances()
    paths = [p for r in rows for p in r.paths]
    for part in ("r1_ohm", "r2_ohm", "rf_ohm", "rg_ohm", "opamp.offset_voltage_v",
                 "opamp.bias_current_a", "reference_v"):
        assert f"acquisition.converter.{part}" in paths
        assert f"acquisition.converter_b.{part}" in paths
    nominal = nominal_config(LoopConfig(), rows)
    u, w = draw_sample(rows, np.random.SeedSequence(3))
    a, b = apply(nominal, rows, u, w, 80.0).acquisition.range_converters
    assert a.r1_ohm != b.r1_ohm and a.opamp.offset_voltage_v != b.opamp.offset_voltage_v
    assert a.reference_v == b.reference_v != 5.0
    ref = next(r for r in rows if "acquisition.converter.reference_v" in r.paths)
    assert a.reference_v == ref.value(u[rows.index(ref)], w[rows.index(ref)], 80.0)
    complete = update(LoopConfig(), {"acquisition.transient_filter": "complete"})
    design = complete.acquisition.range_converter
    started = update(complete, {"acquisition.converter_b.r1_ohm": 1.0e5}).acquisition
    assert started.converter is None
    assert started.converter_b == replace(design, r1_ohm=1.0e5)


def test_a_demodulator_row_sets_the_analog_stages_and_leaves_the_digital_ones():
    """``acquisition.demod.channel_b_gain_ratio`` of the default table: the analog
    demodulators take the sample's value, the digital ones (no such part) are unchanged;
    and the stage multiplies channel B's output by it, channel A's not at all (a linear
    stage: the same state and input with ratio r give r times channel B's output)."""
    from drake_lvdt.demod.analog import stage
    from drake_lvdt.studies.montecarlo import _params
    from drake_lvdt.tolerance.model import demodulator_parts, draw_sample, with_parts

    rows = load_tolerances()
    row = next(r for r in rows if r.demod_fields == ("channel_b_gain_ratio",))
    u, w = draw_sample(rows, np.random.SeedSequence(4))
    parts = demodulator_parts(rows, u, w, 100.0)
    k = rows.index(row)
    expected = 1.0 * (1 + u[k] * row.tolerance) * (1 + w[k] * row.tc_tolerance_per_k * 75.0)
    assert expected != 1.0
    cfg = LoopConfig()
    for name in DEMODULATORS.names():
        got, default = _params(cfg, name, parts), DEMODULATORS.default(name)
        if hasattr(default, "channel_b_gain_ratio"):
            assert got.channel_b_gain_ratio == pytest.approx(expected, rel=1e-14)
            assert got == replace(default, channel_b_gain_ratio=got.channel_b_gain_ratio)
            # a stage whose own ratio is another value varies about that value
            own = with_parts(replace(default, channel_b_gain_ratio=1.01), parts)
            assert own.channel_b_gain_ratio == pytest.approx(1.01 * expected, rel=1e-14)
        else:
            assert got == default
    p = replace(DEMODULATORS.default("full_wave"), channel_b_gain_ratio=1.0013)
    v = np.random.default_rng(2).normal(0.0, 3.0, (2, 300))
    state = np.full(4, 0.7)
    ones, _ = stage(replace(p, channel_b_gain_ratio=1.0), v, 0.0, 1e-6, 3000.0, state)
    got, _ = stage(p, v, 0.0, 1e-6, 3000.0, state)
    np.testing.assert_array_equal(got[0], ones[0])
    np.testing.assert_allclose(got[1], 1.0013 * ones[1], rtol=1e-15)


def test_a_demodulator_row_no_demodulator_has_is_refused(tmp_path):
    f = tmp_path / "t.csv"
    f.write_text("path,nominal,tolerance,kind,distribution,tc_per_k,tc_tolerance_per_k,"
                 "t_ref_c,source\nacquisition.demod.nope,1,0.1,relative,uniform,0,0,25,x\n")
    with pytest.raises(ParameterError, match="acquisition.demod.nope"):
        make_study(tolerances=f, algorithms=["oversampling_averaging"])


@pytest.mark.parametrize("line, message", [
    ("acquisition.lvdt.nope,1,0.1,relative,uniform,0,0,25,x", "acquisition.lvdt.nope"),
    ("acquisition.lvdt.stroke_in,5,0.1,relative,gaussian,0,0,25,x", "distribution"),
    ("acquisition.lvdt.stroke_in,5,-0.1,relative,uniform,0,0,25,x", "tolerance"),
    ("acquisition.lvdt.stroke_in,five,0.1,relative,uniform,0,0,25,x", "nominal"),
    ("acquisition.lvdt.stroke_in + acquisition.lvdt.nope,5,0.1,relative,uniform,0,0,25,x",
     "acquisition.lvdt.nope"),
    ("acquisition.lvdt.stroke_in,5,0.1,relative,uniform,0,0,25,x\n"
     "acquisition.lvdt.excitation_hz + acquisition.lvdt.stroke_in,5,0.1,relative,uniform,0,0,"
     "25,x", "repeated"),
])
def test_bad_rows_are_refused_before_any_simulation(tmp_path, line, message):
    f = tmp_path / "t.csv"
    f.write_text("path,nominal,tolerance,kind,distribution,tc_per_k,tc_tolerance_per_k,"
                 "t_ref_c,source\n" + line + "\n")
    with pytest.raises(ParameterError, match=message):
        make_study(tolerances=f, algorithms=["oversampling_averaging"])


def test_opamp_offset_and_bias_current_closed_form():
    """Near-ideal op-amp: V_os appears times the noise gain 1 + Rf/Rg; a bias current I_b
    into both inputs gives I_b (Rf - (R1 || R2)(1 + Rf/Rg)) at the output."""
    base = replace_path(LoopConfig(), "acquisition.converter.opamp.open_loop_gain", 1e9)
    base = replace_path(base, "acquisition.converter.opamp.input_resistance_ohm", 1e15)
    p0 = base.acquisition.range_converter
    _, b0, _, _ = transfer_coefficients(p0)
    noise_gain = 1 + p0.rf_ohm / p0.rg_ohm
    vos = replace_path(base, "acquisition.converter.opamp.offset_voltage_v", 1e-3)
    _, b1, _, _ = transfer_coefficients(vos.acquisition.range_converter)
    assert b1 - b0 == pytest.approx(1e-3 * noise_gain, rel=1e-4)
    ib = replace_path(base, "acquisition.converter.opamp.bias_current_a", 1e-8)
    _, b2, _, _ = transfer_coefficients(ib.acquisition.range_converter)
    r12 = p0.r1_ohm * p0.r2_ohm / (p0.r1_ohm + p0.r2_ohm)
    assert b2 - b0 == pytest.approx(1e-8 * (p0.rf_ohm - r12 * noise_gain), rel=1e-3)


def test_clopper_pearson_interval():
    p, (lo, hi) = within_probability(np.zeros(59))
    assert p == 1.0 and hi == 1.0
    assert lo == pytest.approx(0.025 ** (1 / 59), rel=1e-9)   # exact, all successes
    p, (lo, hi) = within_probability(np.array([0.5, 2.0, -3.0, 0.1]))
    assert p == 0.5 and lo < 0.5 < hi


def test_regression_shares_and_rss():
    rng = np.random.default_rng(2)
    x = rng.uniform(-1, 1, (4000, 2))
    shares = regression_shares(x, 3.0 * x[:, 0] + 1.0 * x[:, 1])
    np.testing.assert_allclose(shares, [0.9, 0.1], atol=0.01)
    rows = (Tolerance("a", 1.0, 0.1, "relative", "uniform"),
            Tolerance("b", 1.0, 0.1, "relative", "normal"))
    s = {"su": [0.6, 0.3], "sw": [0.0, 0.2]}
    expected = math.sqrt((0.6 / math.sqrt(3)) ** 2 + (0.3 / 3) ** 2 + (0.2 / math.sqrt(3)) ** 2)
    assert rss_of(s, rows) == pytest.approx(expected)


def test_runner_resumes_and_does_not_depend_on_workers(tmp_path):
    tasks = [{"sample": i, "x": float(i) ** 2} for i in range(8)]
    rows, computed = run_samples(dict, tasks[:3], tmp_path, workers=1, progress=False)
    assert computed == 3 and [r["sample"] for r in rows] == [0, 1, 2]
    rows, computed = run_samples(dict, tasks, tmp_path, workers=2, progress=False,
                                 flush_rows=2)
    assert computed == 5                          # the first three were not recomputed
    assert rows == tasks and (tmp_path / TABLE).is_file()
    assert not list((tmp_path / "parts").glob("*.parquet"))


def test_copper_temperature_cancels_in_the_ratio():
    """Both secondaries' copper changes alike (+41 % at 125 degC): the ratio
    (Va - Vb) / (Va + Vb) does not move (eq. 4.1), only the amplitudes do."""
    study = make_study(algorithms=["oversampling_averaging", "synchronous"], noise_rms_v=0.0)
    nominal = nominal_config(study.base, study.rows)
    zeros = [0.0] * len(study.rows)
    rows = [evaluate(dict(sample=0, label="t", u=zeros, w=zeros, temperature_c=t, seed=0,
                          algorithms=list(study.algorithms), study=study, nominal=nominal))
            for t in (25.0, 125.0)]
    assert rows[1]["acquisition.lvdt.primary_resistance_ohm"] == pytest.approx(
        200.0 * (1 + 0.00393 * 105))
    for name in study.algorithms:
        for x in ("-4", "+0", "+4"):
            key = f"error_pct:{name}@{x}in"
            assert abs(rows[1][key] - rows[0][key]) < 0.05, key


def test_temperature_of_a_single_run_applies_the_coefficients(capsys):
    from drake_lvdt.cli import main
    from drake_lvdt.config_io import load_toml
    from drake_lvdt.tolerance.model import at_temperature

    cfg = replace_path(LoopConfig(), "acquisition.lvdt.secondary_b_resistance_ohm", 160.0)
    hot = at_temperature(cfg, 125.0)
    lvdt = hot.acquisition.lvdt
    assert lvdt.primary_resistance_ohm == pytest.approx(200.0 * (1 + 0.00393 * 105))
    assert lvdt.secondary_b_resistance_ohm == pytest.approx(160.0 * (1 + 0.00393 * 105))
    assert hot.acquisition.frame_spec().offset_code == cfg.acquisition.frame_spec().offset_code
    assert at_temperature(replace_path(cfg, "acquisition", "none"), 125.0).acquisition is None
    assert main(["step", "--temperature-c", "-55", "--dump-config"]) == 0
    cold = load_toml(capsys.readouterr().out)
    assert cold.acquisition.lvdt.primary_resistance_ohm == pytest.approx(
        200.0 * (1 - 0.00393 * 75))
    assert main(["step", "--temperature-c", "400"]) == 2
    assert "--temperature-c = 400" in capsys.readouterr().err


def test_open_loop_errors_give_an_analog_demodulator_its_own_chain():
    """Noise-free nominal chain: every estimator within 0.2 % FS of the rod at every position
    (the LVDT's r_max of 0.50070 against eq. 4.9's 0.5 alone is +0.14 % at 5 in); an analog
    entry evaluated on the carrier codes would read ~0 (the mean of a carrier) instead."""
    from drake_lvdt.studies.montecarlo import OPEN_LOOP_POSITIONS_IN, open_loop_errors_pct

    errs = open_loop_errors_pct(LoopConfig(), ["oversampling_averaging", "full_wave"], 0)
    for name, e in errs.items():
        assert len(e) == len(OPEN_LOOP_POSITIONS_IN)
        assert max(abs(v) for v in e) < 0.2, name


def test_a_folder_holding_other_settings_is_refused(tmp_path):
    from drake_lvdt.studies.montecarlo import _check_resume

    study = make_study(algorithms=["oversampling_averaging"], samples=10)
    _check_resume(tmp_path, study)
    _check_resume(tmp_path, make_study(algorithms=["oversampling_averaging"], samples=50))
    with pytest.raises(ParameterError, match="seed"):
        _check_resume(tmp_path, make_study(algorithms=["oversampling_averaging"], seed=3))


_TASKS_RUN_HERE = []


def _dies_once(task):
    """A task whose worker process dies the first time a worker starts its second task
    (the marker file, created by the first, tells the others): os._exit, no exception, as
    a crash or an OOM kill. Every start leaves a file, to count how often each sample ran."""
    import os
    import time
    from pathlib import Path

    out = Path(task["dir"])
    (out / f"ran-{task['sample']}-{os.getpid()}-{time.time_ns()}").write_text("x")
    if _TASKS_RUN_HERE:
        try:                    # created exclusively: one worker dies, once
            with open(out / "died", "x") as marker:
                marker.write(str(task["sample"]))
        except FileExistsError:
            pass
        else:
            time.sleep(2.0)     # the client reads the worker's first result meanwhile
            os._exit(1)
    _TASKS_RUN_HERE.append(task["sample"])
    time.sleep(0.2)
    return {"sample": task["sample"], "x": task["x"],
            "trim": os.environ.get("MALLOC_TRIM_THRESHOLD_", "unset")}


def test_a_worker_that_dies_loses_no_sample(tmp_path):
    tasks = [{"sample": i, "x": float(i), "dir": str(tmp_path)} for i in range(6)]
    rows, computed = run_samples(_dies_once, tasks, tmp_path / "out", workers=2,
                                 progress=False)
    died = int((tmp_path / "died").read_text())      # the worker did die, in this sample
    assert computed == 6 and [r["x"] for r in rows] == [float(i) for i in range(6)]
    # Only the sample that was running when its worker died runs twice: the results the
    # dead worker had finished were read and released, not computed again.
    runs = [int(p.name.split("-")[1]) for p in tmp_path.glob("ran-*")]
    assert sorted(runs) == sorted(list(range(6)) + [died])
    # the first workers and the one restarted run without Dask's default
    # MALLOC_TRIM_THRESHOLD_=65536 (dask_runner.WORKER_CONFIG)
    assert [r["trim"] for r in rows] == ["unset"] * 6


def test_sigterm_writes_the_finished_rows_first(tmp_path):
    """A run stopped by SIGTERM (nothing flushed yet: 1000 rows / 1000 s per part) keeps
    the rows it finished (without the handler it keeps none); running again computes only
    the rest."""
    import signal
    import subprocess
    import sys
    import time

    script = tmp_path / "run.py"
    script.write_text(
        "import sys, time\n"
        "from pathlib import Path\n"
        "from drake_lvdt.dask_runner import run_samples\n"
        "def slow(task):\n"
        "    time.sleep(0.3)\n"
        "    Path(task['dir'], f\"done{task['sample']}\").write_text('x')\n"
        "    return {'sample': task['sample']}\n"
        "if __name__ == '__main__':\n"
        "    tasks = [{'sample': i, 'dir': sys.argv[1]} for i in range(200)]\n"
        "    run_samples(slow, tasks, Path(sys.argv[1]) / 'out', workers=1, progress=False,\n"
        "                flush_rows=1000, flush_s=1000.0)\n")
    proc = subprocess.Popen([sys.executable, str(script), str(tmp_path)], cwd=tmp_path)
    deadline = time.monotonic() + 120.0
    while len(list(tmp_path.glob("done*"))) < 4 and time.monotonic() < deadline:
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) != 0
    from drake_lvdt.dask_runner import finished_rows

    # a finished task's row reaches the client a moment after its marker: at least one row
    # was back before the signal, and only finished ones are kept
    kept = finished_rows(tmp_path / "out")
    done = {int(p.name[4:]) for p in tmp_path.glob("done*")}
    assert len(kept) >= 1 and {r["sample"] for r in kept} <= done
    rows, computed = run_samples(dict, [{"sample": i} for i in range(200)], tmp_path / "out",
                                 workers=1, progress=False)
    assert computed == 200 - len(kept) and [r["sample"] for r in rows] == list(range(200))


def test_rows_with_other_columns_keep_them(tmp_path):
    """Rows whose columns differ (a worst-case corner evaluates one demodulator) are written
    with every column any of them has, missing ones as null, in any order of arrival."""
    tasks = [{"sample": 0, "a": 1.0}, {"sample": 1, "a": 2.0, "b": 3.0}, {"sample": 2, "b": 4.0}]
    rows, _ = run_samples(dict, tasks, tmp_path, workers=1, progress=False, flush_rows=3)
    assert rows == [{"sample": 0, "a": 1.0, "b": None}, {"sample": 1, "a": 2.0, "b": 3.0},
                    {"sample": 2, "a": None, "b": 4.0}]


def test_worst_case_noise_allowance_by_hand():
    """The noise allowance is |mean of the other seeds - e0| + 4 sd of them."""
    from drake_lvdt.studies.montecarlo import NOISE_SEEDS, noise_allowance

    values = np.linspace(-0.2, 0.4, NOISE_SEEDS)          # mean 0.1
    by_label = {f"noise{k}@25": {"e": v} for k, v in zip(range(1, NOISE_SEEDS + 1), values)}
    expected = abs(0.1 - (-0.05)) + 4.0 * np.std(values, ddof=1)
    assert noise_allowance(by_label, "e", 25.0, -0.05) == pytest.approx(expected, rel=1e-12)


def test_closed_loop_summary_reports_the_sensors_share_by_hand():
    """A closed-loop Monte Carlo summary gives each demodulator's steady-state sensor error:
    the mean and sample sd of the rows' ``sensor_error_pct``, over the rows with an error."""
    from drake_lvdt.studies.montecarlo import summarise
    from drake_lvdt.studies.montecarlo_report import report_markdown

    study = make_study(samples=4, loop="closed", algorithms=["oversampling_averaging"])
    sensor = [0.1, 0.3, -0.2, float("nan")]
    rows = []
    for k, s in enumerate(sensor):
        row = {"sample": k, "label": f"mc{k}", "temperature_c": 25.0, "seed": k, "error": "",
               "error_pct:oversampling_averaging": -1.6 * s if k < 3 else math.nan,
               "sensor_error_pct:oversampling_averaging": s}
        row.update({f"u:{r.path}": 0.1 * k for r in study.rows})
        rows.append(row)
    entry = summarise(study, rows)["per_algorithm"]["oversampling_averaging"]
    assert entry["sensor_error_pct_fs_mean"] == pytest.approx(0.2 / 3, rel=1e-12)
    assert entry["sensor_error_pct_fs_std"] == pytest.approx(np.std([0.1, 0.3, -0.2], ddof=1))
    text = report_markdown(study, dict(summarise(study, rows), computed=3, wall_s=1.0,
                                       temperature="25"))
    assert "| Oversampling/Averaging | +0.067 | 0.252 |" in text


def _linear_rows(study, n: int, seed: int = 1) -> list[dict]:
    """``n`` Monte Carlo rows whose error is 0.3 times the first part's normalised draw."""
    rng = np.random.default_rng(seed)
    rows = []
    for k in range(n):
        u = rng.standard_normal(len(study.rows))
        row = {"sample": k, "label": f"mc{k}", "temperature_c": float(rng.uniform(-55, 125)),
               "seed": k, "error": "", "error_pct:oversampling_averaging": 0.3 * u[0]}
        row.update({f"u:{r.path}": u[i] for i, r in enumerate(study.rows)})
        rows.append(row)
    return rows


def test_contributors_need_ten_samples_per_parameter():
    """The shares regress the error on every part and the temperature (P + 1 parameters
    for P rows): with fewer than 10 (P + 1) samples the report says they are not estimated
    and how many it needs; with that many, an error linear in one part gives that part all of
    the spread (the regression is then exact)."""
    from drake_lvdt.studies.montecarlo import summarise
    from drake_lvdt.studies.montecarlo_report import report_markdown

    study = make_study(samples=2, algorithms=["oversampling_averaging"])
    need = 10 * (len(study.rows) + 1)
    few = summarise(study, _linear_rows(study, need - 1))
    assert few["top_contributors"] == []
    text = report_markdown(study, dict(few, computed=need - 1, wall_s=1.0, temperature="-"))
    assert (f"needs at least {need} valid samples per demodulator (10 per parameter); this "
            f"run has {need - 1}") in text
    enough = summarise(study, _linear_rows(study, need))
    (path, share), *_ = enough["top_contributors"]
    assert path == study.rows[0].path and share == pytest.approx(1.0, abs=1e-9)


def test_a_tail_quantile_needs_its_samples_else_the_maximum_is_reported():
    """p99.7 of |error| needs n with 0.997^n <= 0.05 (998): below, the summary has none and
    the report prints the largest |error|, marked; at 998 it is the sample quantile."""
    from drake_lvdt.studies.montecarlo import P99_7_SAMPLES, summarise
    from drake_lvdt.studies.montecarlo_report import report_markdown

    assert P99_7_SAMPLES == 998 and 0.997 ** 998 <= 0.05 < 0.997 ** 997
    study = make_study(samples=2, algorithms=["oversampling_averaging"])
    rows = _linear_rows(study, 40)
    entry = summarise(study, rows)["per_algorithm"]["oversampling_averaging"]
    e = np.array([r["error_pct:oversampling_averaging"] for r in rows])
    assert entry["error_pct_p99_7"] is None
    assert entry["error_pct_max_abs"] == pytest.approx(np.abs(e).max(), rel=1e-12)
    text = report_markdown(study, dict(summarise(study, rows), computed=40, wall_s=1.0,
                                       temperature="-"))
    assert f"max {np.abs(e).max():.3f} *" in text and "at least 998 samples" in text
    many = _linear_rows(study, 998)
    e = np.abs([r["error_pct:oversampling_averaging"] for r in many])
    got = summarise(study, many)["per_algorithm"]["oversampling_averaging"]["error_pct_p99_7"]
    assert got == pytest.approx(np.quantile(e, 0.997), rel=1e-12)
    one = summarise(study, _linear_rows(study, 1))["per_algorithm"]["oversampling_averaging"]
    assert one["error_pct_std"] is None


def test_rss_over_the_temperature_range_closed_forms():
    """``over_range`` against closed forms: a constant is its own mean with no spread; a
    line through (lo, e_lo) and (hi, e_hi) has the mean of its ends and variance
    (e_hi - e_lo)^2 / 12 (a uniform variable's); a quadratic through three points against
    the trapezoidal rule on 20,001 points of the range."""
    from drake_lvdt.studies.montecarlo import over_range

    assert over_range([-55.0, 25.0, 125.0], [0.3, 0.3, 0.3], -55.0, 125.0) == \
        pytest.approx((0.3, 0.0), abs=1e-12)
    mean, var = over_range([-55.0, 125.0], [0.1, 0.7], -55.0, 125.0)
    assert mean == pytest.approx(0.4, rel=1e-12)
    assert var == pytest.approx(0.6 ** 2 / 12.0, rel=1e-9)
    ts, vs = [-55.0, 25.0, 125.0], [0.28, 0.125, 0.41]
    t = np.linspace(-55.0, 125.0, 20001)
    q = np.polyval(np.polyfit(ts, vs, 2), t)
    mean_ref = np.trapezoid(q, t) / 180.0
    var_ref = np.trapezoid(q * q, t) / 180.0 - mean_ref ** 2
    mean, var = over_range(ts, vs, -55.0, 125.0)
    assert mean == pytest.approx(mean_ref, rel=1e-8)
    assert var == pytest.approx(var_ref, rel=1e-6)


def test_a_set_on_a_toleranced_path_moves_the_nominal_the_parts_vary_about(tmp_path):
    """``--set acquisition.lvdt.excitation_hz=2500``: every sample's carrier is 2500 Hz
    times its relative deviation (the table's +-0.5 % and +-50 ppm/K, by hand), not the
    table's 3000 Hz; the firmware's carrier is the user's design; the summary names the
    moved nominal. Through the command line too (one sample on a LocalCluster)."""
    import json

    import pyarrow.parquet as pq

    from drake_lvdt.cli import main
    from drake_lvdt.config_io import update
    from drake_lvdt.studies.montecarlo import default_base, mc_tasks
    from drake_lvdt.tolerance.model import apply, overridden

    base = update(default_base(), {"acquisition.lvdt.excitation_hz": 2500.0})
    study = make_study(base=base, samples=3, algorithms=["synchronous"])
    nominal = nominal_config(study.base, study.rows)
    assert nominal.acquisition.frame_spec().carrier_hz == 2500.0
    k = next(i for i, r in enumerate(study.rows) if r.path == "acquisition.lvdt.excitation_hz")
    for task in mc_tasks(study):
        u, w, t = task["u"][k], task["w"][k], task["temperature_c"]
        got = apply(nominal, study.rows, task["u"], task["w"], t).acquisition.lvdt.excitation_hz
        assert got == pytest.approx(2500.0 * (1 + 0.005 * u) * (1 + 50e-6 * w * (t - 25.0)),
                                    rel=1e-12)
        assert abs(got - 2500.0) < 2500.0 * 0.0151
    assert overridden(study.rows, base) == {
        "acquisition.lvdt.excitation_hz": {"design": 3000.0, "configuration": 2500.0}}
    out = tmp_path / "mc"
    assert main(["montecarlo", "--samples", "1", "--algorithm", "synchronous", "--workers",
                 "1", "--out", str(out), "--set", "acquisition.lvdt.excitation_hz=2500"]) == 0
    row = pq.read_table(out / "samples.parquet").to_pylist()[0]
    assert abs(row["acquisition.lvdt.excitation_hz"] - 2500.0) < 2500.0 * 0.0151
    assert "acquisition.lvdt.excitation_hz" in json.loads((out / "summary.json").read_text())[
        "varied_about_configuration"]


@pytest.mark.parametrize("table, message", [
    ("acquisition.lvdt.stroke_in,5,0.1\n", "t.csv:2 = 'acquisition.lvdt.stroke_in,5,0.1' has "
     "3 fields: the header has 9"),
    ("acquisition.lvdt.stroke_in,5,0.1,relative,uniform,0,0,25,x,extra\n", "has 10 fields"),
    ("acquisition.lvdt.stroke_in,6,0.1,relative,uniform,0,0,25,x\n",
     "t.csv:2: nominal = 6.0 in differs from the default design's acquisition.lvdt.stroke_in "
     "= 5.0"),
    ("acquisition.lvdt.nope,1,0.1,relative,uniform,0,0,25,x\n", "t.csv:2: acquisition.lvdt.nope"),
    ("acquisition.lvdt.stroke_in,5,0.1,relative,uniform,abc,0,25,x\n",
     "t.csv:2: tc_per_k = 'abc' is not a number"),
])
def test_a_malformed_table_names_the_file_and_line(tmp_path, table, message):
    f = tmp_path / "t.csv"
    f.write_text(",".join(("path", "nominal", "tolerance", "kind", "distribution", "tc_per_k",
                           "tc_tolerance_per_k", "t_ref_c", "source")) + "\n" + table)
    with pytest.raises(ParameterError) as err:
        make_study(tolerances=f, algorithms=["oversampling_averaging"])
    assert message in str(err.value)


def test_a_table_with_a_byte_order_mark_reads_and_one_not_utf8_is_refused(tmp_path):
    default = _default_table()
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + default.read_bytes())
    assert load_tolerances(bom) == tuple(replace(r, where=r.where.replace(
        "tolerances.csv", "bom.csv")) for r in load_tolerances())
    latin = tmp_path / "latin.csv"
    latin.write_bytes(default.read_bytes().replace(b"degC", b"\xb0C"))
    with pytest.raises(ParameterError, match=r"--tolerances = '.*latin.csv' is not UTF-8 text"):
        load_tolerances(latin)


def _default_table():
    from drake_lvdt.tolerance.model import DEFAULT_FILE
    return DEFAULT_FILE
