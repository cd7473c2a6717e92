"""The monitor's decision tests on its residuals, and their critical values.

Each test is a per-frame statistic compared with a threshold, written once as a step function
the Drake monitor calls every frame (``ofc_step``, ``persistence_step``) and as the critical
value of a whole record, the largest threshold at which the test would have fired
(``ofc_critical``, ``persistence_critical``): the healthy campaign derives the thresholds from
the critical values' distribution, and a run raises a false alarm at a threshold below its
critical value.

The model's velocity gain is known only within the actuators' spread (the servovalve's rated
flow alone is +-10 %), so while the surface manoeuvres the residual carries a fraction of the
model's own motion. The thresholds grow with that motion, theta + kappa |m| (an adaptive
threshold; Ball et al., "The development of an adaptive threshold for model-based fault
detection of a nonlinear electro-hydraulic system", 2005): m is the
model's predicted reading through the same high-pass as the residual (and the same band-pass
for the OFC test), kappa (``Thresholds.motion_ratio``) the relative uncertainty the healthy
runs show. A test compares the *excess* residual, sign(r) max(|r| - kappa |m|, 0), with theta.

* OFC (Goupil, the A380's decision test, Control Engineering Practice, 2010): the position
  residual band-passed to the OFC's band (``band_hz``, 0.4-12 Hz: a second-order Butterworth
  band-pass, fourth order in all; below the band the manoeuvres and the model's drift, above
  it the sensor's noise) has its overshoots of +-theta counted when their sign alternates (an
  oscillation's successive half-waves); the count restarts after ``ofc_timeout_frames``
  without a counted overshoot; ``ofc_count`` overshoots confirm the OFC. Four alternating
  overshoots are 1.5 periods after the first, so a large OFC is confirmed within 2 periods of
  its onset.
* position residual (runaway, jam, sensor failures): |mean of the last
  ``position_average_frames`` residuals| above theta for ``position_frames`` consecutive
  frames (the mean divides the sensor's frame-to-frame noise by the root of its length for
  an extra half-length of delay, 7 ms for 8 frames); classified as a jam when the measured
  rod moved less far than the model, and not against it, over the last
  ``JAM_WINDOW_FRAMES`` (the response did not follow the command), else a runaway.
* current: |commanded - delivered current| above theta for ``frames`` consecutive frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.signal import butter

from drake_lvdt.validation import check_int_at_least, check_positive, check_range

OFC, RUNAWAY, JAM, CURRENT = 1, 2, 4, 8
TEST_NAMES = {OFC: "ofc", RUNAWAY: "runaway", JAM: "jam", CURRENT: "current"}
#: The window over which the jam classification compares the model's and the rod's travel.
JAM_WINDOW_FRAMES = 10


def fired_tests(bits: int) -> list[str]:
    """The names (``TEST_NAMES``) of the tests whose bits are set in ``bits``.

    Parameters
    ----------
    bits : int
        The status's bit field (``OFC | RUNAWAY | JAM | CURRENT``).
    """
    return [name for bit, name in TEST_NAMES.items() if int(bits) & bit]


@dataclass(frozen=True)
class DecisionParams:
    """The tests' structure (their thresholds come from the healthy campaign): the OFC
    test's band, confirmation count and time-out, the position test's mean and
    persistence, the current test's persistence.

    Parameters
    ----------
    band_hz : tuple
        (low, high) of the OFC test's band-pass, Hz: low > 0, low <= high <= 250.
    ofc_count : int
        Alternating overshoots that confirm an OFC, >= 2.
    ofc_timeout_frames : int
        Frames without a counted overshoot after which the count restarts, >= 1.
    position_average_frames : int
        Length of the position test's mean of residuals, frames, >= 1 (at most
        ``monitor.AVERAGE_HISTORY`` in the monitor).
    position_frames : int
        Consecutive frames the position statistic must exceed its threshold, >= 1.
    current_frames : int
        Consecutive frames the current statistic must exceed its threshold, >= 1.
    """

    band_hz: tuple = (0.4, 12.0)
    ofc_count: int = 4
    ofc_timeout_frames: int = 600
    position_average_frames: int = 8
    position_frames: int = 2
    current_frames: int = 2

    def __post_init__(self):
        lo, hi = self.band_hz
        check_positive("band_hz low", lo, "Hz")
        check_range("band_hz high", hi, lo, 250.0, "Hz")
        check_int_at_least("position_average_frames", self.position_average_frames, 1)
        check_int_at_least("ofc_count", self.ofc_count, 2)
        check_int_at_least("ofc_timeout_frames", self.ofc_timeout_frames, 1)
        check_int_at_least("position_frames", self.position_frames, 1)
        check_int_at_least("current_frames", self.current_frames, 1)


def bandpass(params: DecisionParams, period_s: float) -> np.ndarray:
    """The OFC band's Butterworth band-pass as second-order sections (bilinear, scipy's
    ``butter(2, band, "bandpass", output="sos")``), shape (2, 6).

    Parameters
    ----------
    params : DecisionParams
        The tests' structure (its ``band_hz``).
    period_s : float
        The frame (control) period, s.
    """
    return butter(2, params.band_hz, btype="bandpass", fs=1.0 / period_s, output="sos")


def sos_step(sos: np.ndarray, z, x: float) -> tuple[float, list]:
    """One sample through the sections ``sos`` in transposed direct form II (state ``z``,
    two per section): what ``scipy.signal.sosfilt`` computes.

    Parameters
    ----------
    sos : np.ndarray
        Second-order sections, one row (b0, b1, b2, a0, a1, a2) per section.
    z : sequence of float
        The filter state, two per section.
    x : float
        This sample's input.
    """
    out = []
    for k, (b0, b1, b2, _, a1, a2) in enumerate(sos):
        z0, z1 = z[2 * k], z[2 * k + 1]
        y = b0 * x + z0
        out += [b1 * x - a1 * y + z1, b2 * x - a2 * y]
        x = y
    return x, out


# ------------------------------------------------------------------------------- OFC

#: OFC counter state: [count, sign of the last counted overshoot (0 none), frames since it].
OFC_STATE = 3


def ofc_initial() -> np.ndarray:
    """The OFC counter's state before the first frame: no count, no sign, no frames since."""
    return np.array([0.0, 0.0, 0.0])


@njit(cache=True)
def ofc_update(count: float, sign: float, since: float, residual: float, threshold: float,
               ofc_count: int, timeout_frames: int) -> tuple[float, float, float]:
    """One frame of the counter on plain floats: (count, sign, frames since). Compiled
    (numba): the Drake monitor calls it every frame, ``ofc_first`` over a record.

    Parameters
    ----------
    count : float
        Overshoots counted so far.
    sign : float
        Sign of the last counted overshoot (0: none).
    since : float
        Frames since the last counted overshoot.
    residual : float
        This frame's band-passed excess residual, in.
    threshold : float
        The OFC threshold theta, in.
    ofc_count : int
        Overshoots that confirm an OFC (``DecisionParams.ofc_count``).
    timeout_frames : int
        Frames after which the count restarts (``DecisionParams.ofc_timeout_frames``).
    """
    since += 1.0
    if since > timeout_frames:
        count, sign = 0.0, 0.0
    s = 1.0 if residual > threshold else (-1.0 if residual < -threshold else 0.0)
    if s != 0.0 and s != sign:
        count, sign, since = count + 1.0, s, 0.0
    return count, sign, since


def ofc_step(state: np.ndarray, residual: float, threshold: float,
             params: DecisionParams) -> tuple[np.ndarray, bool]:
    """(new counter state, confirmed) after one frame of the band-passed residual.

    Parameters
    ----------
    state : np.ndarray
        The counter's state [count, sign, frames since] (``OFC_STATE``).
    residual : float
        This frame's band-passed excess residual, in.
    threshold : float
        The OFC threshold theta, in.
    params : DecisionParams
        The tests' structure (confirmation count, time-out).
    """
    count, sign, since = ofc_update(float(state[0]), float(state[1]), float(state[2]),
                                    residual, threshold, params.ofc_count,
                                    params.ofc_timeout_frames)
    return np.array([count, sign, since]), count >= params.ofc_count


@njit(cache=True)
def _ofc_scan(residual, threshold, ofc_count, timeout_frames) -> int:
    count = sign = since = 0.0
    for k in range(residual.size):
        count, sign, since = ofc_update(count, sign, since, residual[k], threshold, ofc_count,
                                        timeout_frames)
        if count >= ofc_count:
            return k
    return -1


def ofc_first(residual: np.ndarray, threshold: float, params: DecisionParams) -> int | None:
    """The first frame at which the OFC test confirms at ``threshold`` (None: never).

    Parameters
    ----------
    residual : np.ndarray
        The band-passed excess residual of a record, one per frame, in.
    threshold : float
        The OFC threshold theta, in.
    params : DecisionParams
        The tests' structure (confirmation count, time-out).
    """
    k = _ofc_scan(np.ascontiguousarray(residual, dtype=float), float(threshold),
                  params.ofc_count, params.ofc_timeout_frames)
    return None if k < 0 else int(k)


def ofc_critical(residual: np.ndarray, params: DecisionParams, rel_tol: float = 1e-3) -> float:
    """The largest threshold at which the OFC test confirms somewhere in ``residual``, by
    bisection between 0 and max |residual| (0: never, even at threshold 0). The count at a
    threshold is not strictly monotone in it (a counted overshoot restarts the time-out), so
    the bisection finds one threshold of the boundary; ``tests/test_monitoring.py`` checks
    it against the step function on either side.

    Parameters
    ----------
    residual : np.ndarray
        The band-passed excess residual of a record, one per frame, in.
    params : DecisionParams
        The tests' structure (confirmation count, time-out).
    rel_tol : float
        Relative tolerance of the bisection.
    """
    r = np.asarray(residual, dtype=float)
    hi = float(np.max(np.abs(r))) if r.size else 0.0
    if hi == 0.0 or ofc_first(r, 0.0, params) is None:
        return 0.0
    lo = 0.0
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        if ofc_first(r, mid, params) is None:
            hi = mid
        else:
            lo = mid
    return lo


# ----------------------------------------------------------------------- persistence

def persistence_step(run: float, statistic: float, threshold: float,
                     frames: int) -> tuple[float, bool]:
    """(new run length, fired): ``statistic`` above ``threshold`` for ``frames`` frames.

    Parameters
    ----------
    run : float
        Consecutive frames above the threshold so far.
    statistic : float
        This frame's statistic (in or mA).
    threshold : float
        The threshold, in the statistic's unit.
    frames : int
        Consecutive frames above the threshold that fire the test.
    """
    run = run + 1.0 if statistic > threshold else 0.0
    return run, run >= frames


def persistence_critical(statistic: np.ndarray, frames: int) -> float:
    """The largest threshold at which ``statistic`` stays above it for ``frames`` consecutive
    frames: max over k of the minimum over frames k - frames + 1 .. k (0 if too short).

    Parameters
    ----------
    statistic : np.ndarray
        The statistic of a record, one per frame (in or mA).
    frames : int
        Consecutive frames above the threshold that fire the test.
    """
    s = np.asarray(statistic, dtype=float)
    if s.size < frames:
        return 0.0
    windows = np.lib.stride_tricks.sliding_window_view(s, frames)
    return float(np.max(np.min(windows, axis=1)))


def position_statistic(residual: np.ndarray, average_frames: int,
                       motion: np.ndarray | None = None, motion_ratio: float = 0.0) -> np.ndarray:
    """|mean of the last ``average_frames`` residuals| - kappa |m| per frame (the first
    frames: the mean of those there are, as the monitor's zero-filled history gives at rest,
    the record's start being its power-up).

    Parameters
    ----------
    residual : np.ndarray
        The position residual of a record, one per frame, in.
    average_frames : int
        Length of the mean of residuals, frames.
    motion : np.ndarray | None
        The model's high-passed motion m, one per frame, in; None: no adaptive part.
    motion_ratio : float
        The adaptive part's kappa (used with ``motion``).
    """
    r = np.asarray(residual, dtype=float)
    csum = np.concatenate([[0.0], np.cumsum(r)])
    k = np.arange(1, r.size + 1)
    lo = np.maximum(k - average_frames, 0)
    out = np.abs((csum[k] - csum[lo]) / average_frames)
    return out if motion is None else out - motion_ratio * np.abs(np.asarray(motion, float))


def excess(residual, motion, motion_ratio: float):
    """sign(r) max(|r| - kappa |m|, 0): the residual beyond what the model's motion explains
    (floats or arrays).

    Parameters
    ----------
    residual : float or numpy.ndarray
        The residual r, in.
    motion : float or numpy.ndarray
        The model's motion m through the same filter, in.
    motion_ratio : float
        The adaptive part's kappa.
    """
    if isinstance(residual, float):
        e = max(abs(residual) - motion_ratio * abs(motion), 0.0)
        return math.copysign(e, residual) if e > 0.0 else 0.0
    r = np.asarray(residual, dtype=float)
    e = np.sign(r) * np.maximum(np.abs(r) - motion_ratio * np.abs(np.asarray(motion, float)),
                                0.0)
    return float(e) if e.ndim == 0 else e


def gain_error(residual, motion) -> float:
    """The least-squares ratio of the residual to the model's motion over a record (the
    run's effective velocity-gain error): sum r m / sum m^2 (0 without motion).

    Parameters
    ----------
    residual : array_like
        The residual of a record, in.
    motion : array_like
        The model's high-passed motion over the record, in.
    """
    r, m = np.asarray(residual, float), np.asarray(motion, float)
    den = float(m @ m)
    return float(r @ m) / den if den > 0.0 else 0.0


# ------------------------------------------------------------------------- thresholds

@dataclass(frozen=True)
class Thresholds:
    """Thresholds that follow the flight condition: ``ofc_in`` and ``position_in`` at each
    dynamic pressure of ``dynamic_pressure_pa`` (increasing; linear between, held beyond),
    ``current_ma`` everywhere, ``motion_ratio`` the kappa of the adaptive part. Generated by ``drake-lvdt fdi`` from the healthy campaign
    (``studies.fdi.derive_thresholds``): a file, never typed in.

    Parameters
    ----------
    dynamic_pressure_pa : tuple
        The dynamic pressures the thresholds are given at, Pa, increasing.
    ofc_in : tuple
        The OFC threshold at each dynamic pressure, in.
    position_in : tuple
        The position threshold at each dynamic pressure, in.
    current_ma : float
        The current threshold, mA, at every condition.
    motion_ratio : float
        The adaptive part's kappa (the thresholds grow by kappa |m|).
    budget_per_fh : float | None
        The false-alarm budget per flight hour the thresholds were derived for (a record; not used
        by the tests); None: not stated.
    source : str
        How the thresholds were derived (a record).
    """

    dynamic_pressure_pa: tuple = (0.0,)
    ofc_in: tuple = (math.inf,)
    position_in: tuple = (math.inf,)
    current_ma: float = math.inf
    motion_ratio: float = 0.0
    budget_per_fh: float | None = None
    source: str = ""

    def __post_init__(self):
        n = len(self.dynamic_pressure_pa)
        if not (n >= 1 and len(self.ofc_in) == n and len(self.position_in) == n):
            from drake_lvdt.validation import ParameterError
            raise ParameterError("thresholds", (n, len(self.ofc_in), len(self.position_in)),
                                 "is invalid: one ofc_in and one position_in per "
                                 "dynamic_pressure_pa")
        if any(b <= a for a, b in zip(self.dynamic_pressure_pa, self.dynamic_pressure_pa[1:])):
            from drake_lvdt.validation import ParameterError
            raise ParameterError("thresholds.dynamic_pressure_pa", self.dynamic_pressure_pa,
                                 "is invalid: must increase")

    def at(self, dynamic_pressure_pa: float) -> tuple[float, float]:
        """(OFC threshold [in], position threshold [in]) at the dynamic pressure.

        Parameters
        ----------
        dynamic_pressure_pa : float
            Dynamic pressure, Pa (linear between the given ones, held beyond).
        """
        q = self.dynamic_pressure_pa
        return (float(np.interp(dynamic_pressure_pa, q, self.ofc_in)),
                float(np.interp(dynamic_pressure_pa, q, self.position_in)))

    def as_dict(self) -> dict:
        """The fields as a JSON-ready dict (``from_dict``'s input)."""
        return {"dynamic_pressure_pa": list(self.dynamic_pressure_pa),
                "ofc_in": list(self.ofc_in), "position_in": list(self.position_in),
                "current_ma": self.current_ma, "motion_ratio": self.motion_ratio,
                "budget_per_fh": self.budget_per_fh, "source": self.source}

    @classmethod
    def from_dict(cls, d: dict) -> "Thresholds":
        """The thresholds of a dict written by ``as_dict`` (``motion_ratio``, ``budget_per_fh`` and
        ``source`` optional).

        Parameters
        ----------
        d : dict
            The dict.
        """
        return cls(tuple(d["dynamic_pressure_pa"]), tuple(d["ofc_in"]),
                   tuple(d["position_in"]), float(d["current_ma"]),
                   float(d.get("motion_ratio", 0.0)), d.get("budget_per_fh"),
                   d.get("source", ""))
