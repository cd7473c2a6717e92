"""Sampling intervals of the studies' statistics, from independent seeds.

* A standard deviation pooled over seeds x frames: the chi-square interval of a normal
  sample's variance, with the number of degrees of freedom the frames' autocorrelation
  leaves. For a stationary Gaussian series the sample variance has variance
  (2 sigma^4 / N) (1 + 2 sum_k rho_k^2) (Priestley, *Spectral Analysis and Time Series*,
  1981, eq. 5.3.23; Bartlett 1946), so its effective sample size is
  N / (1 + 2 sum_k rho_k^2), rho_k the lag-k autocorrelation of the frames, estimated within
  each seed and pooled, summed over lags 1 .. ``MAX_LAG`` (an estimator carrying its state
  from frame to frame, such as the tracking loop, has rho_1 = 0.36 and rho_3 = 0.05).
* A mean over seeds: Student's t interval of the seeds' means (each seed one independent
  value, whatever the memory within it).
* A standard deviation from a few long, strongly autocorrelated runs (the closed loop's tail):
  the t interval of the mean of the seeds' variances, its square root (``seed_std_interval``).
* A count of events in independent trials (runs that settled, frames that tripped a
  monitor): the exact (Clopper-Pearson) interval of the proportion (``proportion_interval``);
  at 0 of n its upper end is 1 - (alpha / 2)^(1/n).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import binomtest, chi2, t as student_t

from drake_lvdt.validation import ParameterError

MAX_LAG = 5
CONFIDENCE = 0.95


def _by_seed(x) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] < 2 or not np.isfinite(a).all():
        raise ParameterError("samples", f"shape {a.shape}", "is invalid: must be finite, "
                             "(seeds, frames) with at least 2 frames")
    return a


def lag_autocorrelation(x, max_lag: int = MAX_LAG) -> np.ndarray:
    """rho_1 .. rho_max_lag of the frames (seeds, frames), about each seed's mean, pooled.

    Parameters
    ----------
    x : array_like
        Samples (seeds, frames), or one seed's frames (frames); finite, at least 2 frames.
    max_lag : int
        The largest lag, frames (at most frames - 1 are returned).
    """
    a = _by_seed(x)
    d = a - a.mean(axis=1, keepdims=True)
    var = np.mean(d * d)
    lags = min(max_lag, a.shape[1] - 1)
    if var == 0.0:
        return np.zeros(lags)
    return np.array([np.mean(d[:, k:] * d[:, :-k]) / var for k in range(1, lags + 1)])


def effective_size(x, max_lag: int = MAX_LAG) -> float:
    """N / (1 + 2 sum rho_k^2): the independent samples a variance of ``x`` (seeds, frames)
    is worth (module docstring).

    Parameters
    ----------
    x : array_like
        Samples (seeds, frames), or one seed's frames (frames); finite, at least 2 frames.
    max_lag : int
        The largest lag of the autocorrelation summed, frames.
    """
    a = _by_seed(x)
    rho = lag_autocorrelation(a, max_lag)
    return a.size / (1.0 + 2.0 * float(np.sum(rho ** 2)))


def std_interval(x, confidence: float = CONFIDENCE, max_lag: int = MAX_LAG) -> dict:
    """The standard deviation of ``x`` (seeds, frames) about its mean, pooled, with its
    chi-square interval on ``effective_size - 1`` degrees of freedom: {"std", "ci",
    "samples", "effective_samples"}.

    Parameters
    ----------
    x : array_like
        Samples (seeds, frames), or one seed's frames (frames); finite, at least 2 frames.
    confidence : float
        The interval's confidence level, between 0 and 1 (0.95: 95 %).
    max_lag : int
        The largest lag of the autocorrelation summed, frames.
    """
    a = _by_seed(x)
    s = float(np.std(a, ddof=1))
    n_eff = effective_size(a, max_lag)
    nu = max(n_eff - 1.0, 1.0)
    alpha = 1.0 - confidence
    lo = s * math.sqrt(nu / chi2.ppf(1.0 - alpha / 2.0, nu))
    hi = s * math.sqrt(nu / chi2.ppf(alpha / 2.0, nu))
    return {"std": s, "ci": [lo, hi], "samples": int(a.size), "effective_samples": n_eff}


def mean_interval(values, confidence: float = CONFIDENCE) -> dict:
    """Mean of independent ``values`` (one per seed) with Student's t interval: {"mean",
    "ci", "seeds"} (ci None for a single value).

    Parameters
    ----------
    values : array_like
        One value per independent seed; finite, at least one.
    confidence : float
        The interval's confidence level, between 0 and 1 (0.95: 95 %).
    """
    v = np.asarray(values, dtype=float).ravel()
    if v.size < 1 or not np.isfinite(v).all():
        raise ParameterError("values", f"{v.size} values", "is invalid: must be finite and "
                             "at least one")
    m = float(v.mean())
    if v.size < 2:
        return {"mean": m, "ci": None, "seeds": 1}
    half = student_t.ppf(0.5 + confidence / 2.0, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size)
    return {"mean": m, "ci": [m - half, m + half], "seeds": int(v.size)}


def seed_std_interval(variances, confidence: float = CONFIDENCE) -> dict:
    """A standard deviation from one variance per seed: the square root of their mean, with
    the t interval of that mean (its lower end clipped at 0): {"std", "ci", "seeds"}.

    Parameters
    ----------
    variances : array_like
        One variance per independent seed (in the unit squared); finite, at least one.
    confidence : float
        The interval's confidence level, between 0 and 1 (0.95: 95 %).
    """
    m = mean_interval(variances, confidence)
    std = math.sqrt(max(m["mean"], 0.0))
    ci = None if m["ci"] is None else [math.sqrt(max(m["ci"][0], 0.0)),
                                       math.sqrt(max(m["ci"][1], 0.0))]
    return {"std": std, "ci": ci, "seeds": m["seeds"]}


def proportion_interval(count: int, trials: int, confidence: float = CONFIDENCE) -> dict:
    """``count`` events in ``trials`` independent trials: the fraction with its exact
    (Clopper-Pearson) two-sided interval, {"fraction", "ci", "count", "trials"}.

    Parameters
    ----------
    count : int
        Events observed, 0 .. ``trials``.
    trials : int
        Independent trials, >= 1.
    confidence : float
        The interval's confidence level, between 0 and 1 (0.95: 95 %).
    """
    if not (0 <= int(count) <= int(trials)) or int(trials) < 1:
        raise ParameterError("count", f"{count} of {trials}", "is invalid: must be 0 .. "
                             "trials, with at least one trial")
    ci = binomtest(int(count), int(trials)).proportion_ci(confidence, method="exact")
    return {"fraction": int(count) / int(trials), "ci": [float(ci.low), float(ci.high)],
            "count": int(count), "trials": int(trials)}


def disjoint(intervals) -> bool:
    """Whether two intervals [lo, hi] do not overlap: the comparison a report may state.

    Parameters
    ----------
    intervals : sequence
        Two intervals ``[lo, hi]``.
    """
    (a0, a1), (b0, b1) = intervals
    return a1 < b0 or b1 < a0
