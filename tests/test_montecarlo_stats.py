"""The tolerance study's statistics (studies/montecarlo.py) against independent routes: the
contributor regression on columns of different scales, Monte Carlo rows recomputed by hand
(the documented draws and formulas, the Drake Simulator's chain) and pinned, worker
independence with a random task, and RSS and worst case against Monte Carlo on one model."""

import math

import numpy as np
import pytest
from scipy.stats import chi2, truncnorm

from drake_lvdt.config_io import update
from drake_lvdt.demod import DEMODULATORS
from drake_lvdt.demod.frame import demodulate_frames
from drake_lvdt.studies.montecarlo import (OPEN_LOOP_FRAMES, OPEN_LOOP_POSITIONS_IN, corner_tasks,
                                           evaluate, make_study, mc_tasks, noise_tasks,
                                           regression_shares, sensitivities, sensitivity_tasks,
                                           summarise)
from drake_lvdt.open_loop import chain_codes
from drake_lvdt.tolerance.model import DEFAULT_FILE, nominal_config


def test_regression_standardises_columns_of_different_scales():
    """Two parts that each explain half of the spread, one drawn in units of its tolerance
    (+-1) and one in degC (25 +- 50, like the temperature column): equal shares. Without
    standardisation the first would take 99.9 % (its coefficient is 1, the other's 0.02)."""
    rng = np.random.default_rng(5)
    u = rng.uniform(-1.0, 1.0, 3000)
    temp = 25.0 + 50.0 * rng.uniform(-1.0, 1.0, 3000)
    y = u + (temp - 25.0) / 50.0 + 0.01 * rng.standard_normal(3000)
    shares = regression_shares(np.column_stack([u, temp]), y)
    np.testing.assert_allclose(shares, [0.5, 0.5], atol=0.03)
    # and a share that should be a tenth stays a tenth whatever the column's unit
    y2 = 3.0 * u + (temp - 25.0) / 50.0
    for scale in (1e-3, 1.0, 1e3):
        np.testing.assert_allclose(regression_shares(np.column_stack([u, scale * temp]), y2),
                                   [0.9, 0.1], atol=0.02)


# --------------------------------------------------------------------------- pinned rows

def hand_parts(study, sample):
    """(values {path: value}, temperature, noise seed) of Monte Carlo sample ``sample`` from
    the module docstrings' recipe, written out here: SeedSequence(seed, spawn_key=(i,))
    spawns (parts, temperature, noise); per row u from its distribution then w uniform
    +-1; T uniform over the range; the noise seed the first 32-bit word, 31 bits;
    relative: nominal (1 + u tol) (1 + (tc + w tc_tol) (T - t_ref))."""
    parts, temp, noise = np.random.SeedSequence(study.seed, spawn_key=(sample,)).spawn(3)
    rng = np.random.default_rng(parts)
    lo, hi = study.temperature_range_c
    t = float(np.random.default_rng(temp).uniform(lo, hi))
    values = {}
    for r in study.rows:
        if r.distribution == "uniform":
            u = rng.uniform(-1.0, 1.0)
        elif r.distribution == "normal":
            u = rng.normal(0.0, 1.0 / 3.0)
        else:
            u = truncnorm.rvs(-3.0, 3.0, random_state=rng) / 3.0
        w = rng.uniform(-1.0, 1.0)
        alpha = r.tc_per_k + w * r.tc_tolerance_per_k
        if r.kind == "relative":
            v = r.nominal * (1.0 + u * r.tolerance) * (1.0 + alpha * (t - r.t_ref_c))
        else:
            v = r.nominal + u * r.tolerance + alpha * (t - r.t_ref_c)
        for p in r.paths:
            values[p] = v
    seed = int(noise.generate_state(1)[0] & 0x7FFFFFFF)
    return values, t, seed


def hand_errors(study, sample, name):
    """Open-loop errors [% FS] of sample ``sample`` through the Drake Simulator's chain
    (``chain_codes``: the acquisition chain as a Drake diagram, not the batch front end),
    position k with the sample's noise seed + k, the mean of the frames minus the rod."""
    values, t, seed = hand_parts(study, sample)
    nominal = nominal_config(study.base, study.rows)
    cfg = update(nominal, {p: v for p, v in values.items()
                           if not p.startswith("acquisition.demod.")})
    acq = cfg.acquisition
    out = []
    for k, x in enumerate(OPEN_LOOP_POSITIONS_IN):
        codes, _ = chain_codes(acq, x, OPEN_LOOP_FRAMES, seed + k)
        est = demodulate_frames(codes, acq.frame_spec(), DEMODULATORS.default(name),
                                acq.frame_period_s, x)
        out.append(100.0 * (float(np.mean(est)) - x) / acq.lvdt.stroke_in)
    return out, t, seed


#: Samples 0-2 of ``make_study(seed=11, algorithms=["synchronous"], noise 0.238 Vrms)``,
#: open loop, from ``hand_errors`` (the Drake Simulator's chain and the hand-drawn parts):
#: (temperature [degC], noise seed, errors [% FS] at -4, -2, 0, 2, 4 in).
PINNED = {
    0: (32.51082894156491, 323047869, [-0.15832790293680787, -0.3036427418949117,
                                       -0.212553081227615, -0.19330877956923231,
                                       -0.1265964977767986]),
    1: (-11.32077778345841, 1559075654, [-0.5292688917892363, -0.24743779564724733,
                                         -0.25934393810506146, -0.08696180839422585,
                                         0.13285374903917457]),
    2: (-26.955935713438638, 430240017, [0.43868767126939545, 0.25889138445097437,
                                         0.6073570232967388, 0.47721880968596864,
                                         0.40798962086704194]),
}


@pytest.fixture(scope="module")
def pinned_study():
    return make_study(seed=11, algorithms=["synchronous"], samples=3)


def test_a_monte_carlo_row_is_its_hand_computation(pinned_study):
    """Sample 1's row from ``evaluate`` against the hand route, to 1e-9 % FS."""
    study = pinned_study
    nominal = nominal_config(study.base, study.rows)
    task = list(mc_tasks(study))[1]
    row = evaluate(dict(task, study=study, nominal=nominal))
    errors, t, seed = hand_errors(study, 1, "synchronous")
    assert row["temperature_c"] == pytest.approx(t, abs=1e-12) and row["seed"] == seed
    values, _, _ = hand_parts(study, 1)
    for r in study.rows:
        assert row[r.path] == pytest.approx(values[r.paths[0]], rel=1e-12), r.path
    for x, e in zip(OPEN_LOOP_POSITIONS_IN, errors):
        assert row[f"error_pct:synchronous@{x:+g}in"] == pytest.approx(e, abs=1e-9)


def test_monte_carlo_rows_are_pinned(pinned_study):
    """Samples 0-2 against the stored hand-route values (``PINNED``)."""
    study = pinned_study
    nominal = nominal_config(study.base, study.rows)
    for task in mc_tasks(study):
        row = evaluate(dict(task, study=study, nominal=nominal))
        t, seed, errors = PINNED[task["sample"]]
        assert row["temperature_c"] == pytest.approx(t, abs=1e-9)
        assert row["seed"] == seed
        got = [row[f"error_pct:synchronous@{x:+g}in"] for x in OPEN_LOOP_POSITIONS_IN]
        np.testing.assert_allclose(got, errors, rtol=0, atol=1e-9)


# --------------------------------------------------------------------------- workers

def test_workers_do_not_change_a_random_task(tmp_path):
    """Real samples with noise (their parts, temperature and noise drawn from their seeds):
    the rows computed on two Dask workers, in whatever order they take them, are those
    computed one after the other in this process, and differ from sample to sample."""
    from drake_lvdt.dask_runner import run_samples

    study = make_study(seed=3, algorithms=["synchronous"], samples=4)
    nominal = nominal_config(study.base, study.rows)
    tasks = [dict(t, study=study, nominal=nominal) for t in mc_tasks(study)]
    here = [evaluate(t) for t in reversed(tasks)][::-1]
    two, _ = run_samples(evaluate, tasks, tmp_path / "two", workers=2, progress=False)
    keys = [k for k in here[0] if k not in ("wall_s", "process_time_s")]
    assert [[r[k] for k in keys] for r in here] == [[r[k] for k in keys] for r in two]
    errors = [r["error_pct:synchronous"] for r in here]
    assert len(set(errors)) == len(errors)


# --------------------------------------------------------------------------- RSS, WC, MC

SUBSET = ("acquisition.lvdt.secondary_a_inductance_h", "acquisition.lvdt.secondary_b_inductance_h",
          "acquisition.lvdt.coupling_min", "acquisition.lvdt.coupling_max",
          "acquisition.converter.rf_ohm", "acquisition.converter_b.rf_ohm",
          "acquisition.adc.0.gain_error_lsb", "acquisition.adc.1.gain_error_lsb")


@pytest.fixture(scope="module")
def three_methods(tmp_path_factory):
    """One model (8 rows of the default table, 25 degC, no injected noise, open loop, the
    synchronous demodulator) by each method, evaluated in this process."""
    lines = DEFAULT_FILE.read_text().splitlines()
    path = tmp_path_factory.mktemp("tol") / "subset.csv"
    path.write_text("\n".join([lines[0]] + [ln for ln in lines[1:]
                                             if ln.split(",")[0] in SUBSET]) + "\n")
    out = {}
    for method, samples in (("mc", 80), ("rss", 1), ("wc", 1)):
        study = make_study(method=method, samples=samples, seed=2, algorithms=["synchronous"],
                           temperature_c=25.0, tolerances=str(path), noise_rms_v=0.0)
        nominal = nominal_config(study.base, study.rows)
        extra = dict(study=study, nominal=nominal)
        if method == "mc":
            tasks = list(mc_tasks(study))
        else:
            tasks = sensitivity_tasks(study)
            if method == "wc":
                tasks += noise_tasks(study, len(tasks))
        rows = [evaluate(dict(t, **extra)) for t in tasks]
        if method == "wc":
            rows += [evaluate(dict(t, **extra)) for t in
                     corner_tasks(study, sensitivities(rows, study), len(rows))]
        out[method] = (study, rows, summarise(study, rows))
    assert len(out["mc"][0].rows) == len(SUBSET)
    return out


def test_rss_sigma_is_within_the_monte_carlo_interval(three_methods):
    """At each position: the RSS sigma lies in the 95 % chi-square interval of the 80 Monte
    Carlo samples' standard deviation, and the nominal error in the t interval of their
    mean (the error is nearly linear in these parts, so both must agree)."""
    from drake_lvdt.numerics.sampling import mean_interval

    study, rows, _ = three_methods["mc"]
    rss_study, rss_rows, _ = three_methods["rss"]
    sens = sensitivities(rss_rows, rss_study)
    from drake_lvdt.studies.montecarlo import rss_of
    n = len(rows)
    for x in OPEN_LOOP_POSITIONS_IN:
        key = f"error_pct:synchronous@{x:+g}in"
        e = np.array([r[key] for r in rows])
        s = sens[("synchronous", 25.0, key)]
        sigma = rss_of(s, rss_study.rows)
        sd = e.std(ddof=1)
        lo = sd * math.sqrt((n - 1) / chi2.ppf(0.975, n - 1))
        hi = sd * math.sqrt((n - 1) / chi2.ppf(0.025, n - 1))
        assert lo <= sigma <= hi, (x, lo, sigma, hi)
        m = mean_interval(e)["ci"]
        assert m[0] <= s["e0"] <= m[1], (x, m, s["e0"])


def test_worst_case_bounds_every_monte_carlo_sample(three_methods):
    """The worst-case bound at each position is at least every Monte Carlo sample's |error|
    (the corners bound the box the samples are drawn in), and at most |e0| + sqrt(3 P)
    times the upper end of the samples' sd (Cauchy-Schwarz: sum |s_j| <= sqrt(3 P) sigma
    for P uniform parts)."""
    study, rows, _ = three_methods["mc"]
    wc_study, wc_rows, wc = three_methods["wc"]
    by_label = {r["label"]: r for r in wc_rows}
    n, parts = len(rows), len(study.rows)
    for x in OPEN_LOOP_POSITIONS_IN:
        key = f"error_pct:synchronous@{x:+g}in"
        e = np.array([r[key] for r in rows])
        up, down = by_label[f"corner_up:{key}@25"][key], by_label[f"corner_down:{key}@25"][key]
        bound = max(abs(up), abs(down))
        assert np.max(np.abs(e)) <= bound * (1 + 1e-3), x
        sd_hi = e.std(ddof=1) * math.sqrt((n - 1) / chi2.ppf(0.025, n - 1))
        e0 = by_label["nominal@25"][key]
        assert bound - abs(e0) <= math.sqrt(3 * parts) * sd_hi, x
    assert wc["per_algorithm"]["synchronous"]["error_pct_p99_7"] >= max(
        abs(r["error_pct:synchronous"]) for r in rows)


def test_normal_rows_are_not_truncated_and_the_worst_of_nothing_is_nan():
    """A ``normal`` row's u (sigma 1/3) passes +-1 (probability 0.27 % a draw), a
    ``truncated`` one never does; the worst error of a sample with none finite is NaN."""
    from drake_lvdt.studies.montecarlo import _worst
    from drake_lvdt.tolerance.model import Tolerance

    rng = np.random.default_rng(0)
    normal = [Tolerance("x", 1.0, 0.1, "relative", "normal").draw(rng)[0] for _ in range(20000)]
    cut = [Tolerance("x", 1.0, 0.1, "relative", "truncated").draw(rng)[0] for _ in range(4000)]
    assert max(abs(u) for u in normal) > 1.0 >= max(abs(u) for u in cut)
    assert np.std(normal) == pytest.approx(1.0 / 3.0, rel=0.03)
    assert math.isnan(_worst([math.nan, math.nan]))
