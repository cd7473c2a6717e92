"""The studies' sampling intervals (numerics/sampling.py) against closed forms and their
coverage on data of known spread."""

import math

import numpy as np
import pytest
from scipy.stats import chi2, t as student_t

from drake_lvdt.numerics.sampling import (disjoint, effective_size, lag_autocorrelation,
                                          mean_interval, proportion_interval,
                                          seed_std_interval, std_interval)
from drake_lvdt.validation import ParameterError


def ar1(rng, shape, rho):
    """Stationary unit-variance AR(1) rows."""
    x = np.empty(shape)
    x[:, 0] = rng.standard_normal(shape[0])
    scale = math.sqrt(1.0 - rho * rho)
    for k in range(1, shape[1]):
        x[:, k] = rho * x[:, k - 1] + scale * rng.standard_normal(shape[0])
    return x


def test_white_frames_interval_is_the_chi_square_of_the_sample_size():
    # No memory: the effective size is the sample size (within the bias of the estimated
    # rho_k^2, ~5 / N here) and the interval is the textbook chi-square one.
    x = np.random.default_rng(1).standard_normal((8, 150))
    s = std_interval(x)
    assert s["effective_samples"] == pytest.approx(1200, rel=0.02)
    nu = s["effective_samples"] - 1
    sd = np.std(x, ddof=1)
    assert s["ci"][0] == pytest.approx(sd * math.sqrt(nu / chi2.ppf(0.975, nu)), rel=1e-12)
    assert s["ci"][1] == pytest.approx(sd * math.sqrt(nu / chi2.ppf(0.025, nu)), rel=1e-12)


def test_effective_size_of_an_ar1_series_is_bartletts():
    # AR(1): rho_k = rho^k, 1 + 2 sum rho^(2k) = (1 + rho^2) / (1 - rho^2) over all lags;
    # the study sums lags 1..5: 1 + 2 (rho^2 + ... + rho^10).
    rho = 0.6
    x = ar1(np.random.default_rng(2), (40, 500), rho)
    np.testing.assert_allclose(lag_autocorrelation(x)[:3], [rho, rho ** 2, rho ** 3], atol=0.02)
    factor = 1 + 2 * sum(rho ** (2 * k) for k in range(1, 6))
    assert effective_size(x) == pytest.approx(x.size / factor, rel=0.05)


@pytest.mark.parametrize("rho", [0.0, 0.6])
def test_interval_covers_the_true_spread_95_percent_of_the_time(rho):
    # 600 replications of 8 seeds x 60 frames of unit variance: the interval holds 1 in
    # 95 % of them (binomial sd 0.9 %: 92-98 %), also with memory, which the uncorrected
    # chi-square interval (right below) would miss far more often.
    rng = np.random.default_rng(3)
    hits = naive = 0
    for _ in range(600):
        x = ar1(rng, (8, 60), rho)
        lo, hi = std_interval(x)["ci"]
        hits += lo <= 1.0 <= hi
        n = x.size - 1
        s = np.std(x, ddof=1)
        naive += s * math.sqrt(n / chi2.ppf(0.975, n)) <= 1.0 <= s * math.sqrt(
            n / chi2.ppf(0.025, n))
    assert 0.92 <= hits / 600 <= 0.98
    if rho:
        assert naive / 600 < 0.85


def test_mean_interval_is_students():
    v = [1.0, 2.0, 4.0, 7.0]
    m = mean_interval(v)
    half = student_t.ppf(0.975, 3) * np.std(v, ddof=1) / 2.0
    assert m["mean"] == 3.5
    assert m["ci"] == pytest.approx([3.5 - half, 3.5 + half])
    assert mean_interval([2.0])["ci"] is None


def test_seed_std_interval_is_the_root_of_the_mean_variance_interval():
    var = [4.0, 9.0, 1.0, 16.0]
    s = seed_std_interval(var)
    half = student_t.ppf(0.975, 3) * np.std(var, ddof=1) / 2.0
    assert s["std"] == pytest.approx(math.sqrt(7.5))
    assert s["ci"] == pytest.approx([math.sqrt(max(7.5 - half, 0.0)), math.sqrt(7.5 + half)])


def test_disjoint():
    assert disjoint([[0.0, 1.0], [1.5, 2.0]]) and disjoint([[1.5, 2.0], [0.0, 1.0]])
    assert not disjoint([[0.0, 1.6], [1.5, 2.0]])


def test_t_interval_of_a_small_sample_by_hand():
    # 1, 2, 3, 4: mean 2.5, s = sqrt(5/3) = 1.290994; t(0.975, 3) = 3.182446 (printed
    # tables); half width 3.182446 x 1.290994 / 2 = 2.054260
    m = mean_interval([1.0, 2.0, 3.0, 4.0])
    assert m["mean"] == 2.5 and m["seeds"] == 4
    assert m["ci"] == pytest.approx([0.445740, 4.554260], abs=2e-6)


@pytest.mark.parametrize("n", [1, 8, 40, 400_000])
def test_clopper_pearson_of_none_and_of_all(n):
    # 0 of n: the upper end solves (1 - p)^n = 0.025; n of n, the mirror image
    assert proportion_interval(0, n)["ci"] == pytest.approx([0.0, 1.0 - 0.025 ** (1.0 / n)],
                                                            rel=1e-9, abs=1e-15)
    assert proportion_interval(n, n)["ci"] == pytest.approx([0.025 ** (1.0 / n), 1.0],
                                                            rel=1e-9)


def test_clopper_pearson_of_one_in_two_by_hand():
    # 1 of 2: P(X >= 1 | p) = 1 - (1 - p)^2 = 0.025 gives the lower end 1 - sqrt(0.975)
    c = proportion_interval(1, 2)
    lo = 1.0 - math.sqrt(0.975)
    assert c["fraction"] == 0.5 and c["ci"] == pytest.approx([lo, 1.0 - lo], rel=1e-9)
    for bad in ((3, 2), (-1, 2), (0, 0)):
        with pytest.raises(ParameterError, match="count"):
            proportion_interval(*bad)
