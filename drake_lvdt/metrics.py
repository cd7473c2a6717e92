"""Step-response metrics as the dissertation computed them (Section 4.4, MATLAB stepinfo), and
whether the response settled at all."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from drake_lvdt.validation import ParameterError, check_choice


@dataclass(frozen=True)
class StepMetrics:
    """``final_deg``: the mean over the final window (the dissertation's "steady state
    value", which it reports whether or not the response settled); ``settled``: the response
    stays within the band of it over the final window; ``steady_state_deg`` and
    ``steady_state_error_pct``: the final value and its error *if* settled, else None (a
    slewing or oscillating tail is not a steady state).

    Parameters
    ----------
    final_deg : float
        The final value: the mean over the final window (or the last sample).
    final_error_pct : float
        (final - command) / command x 100.
    settled : bool
        The response stays within the band of the final value over the final window.
    settling_time_s : float | None
        From the step until the response stays within the band; None: never settled within the run.
    overshoot_pct : float
        How far the peak passes the final value, in % of it (>= 0).
    peak_deg : float
        The response's peak in the step's direction.
    sensor_error_mean_in : float | None
        The sensor's mean error over the final window (measured minus true rod position); None: not
        measured.
    sensor_error_std_in : float | None
        Its standard deviation over the final window; None: not measured.
    final_window_s : float
        The final window the values were read over.
    """

    final_deg: float
    final_error_pct: float
    settled: bool
    settling_time_s: float | None   # None: never settled within the run
    overshoot_pct: float
    peak_deg: float
    # The sensor's own error over the final window, measured minus true rod position [in]
    # (set by ``loop.LoopResult.step_metrics``; zero with the ideal sensor).
    sensor_error_mean_in: float | None = None
    sensor_error_std_in: float | None = None
    # The final window the values were read over [s]: ``FINAL_WINDOW_S``, or half of what
    # follows the step where the run is shorter (``final_window_for``).
    final_window_s: float = 0.3

    @property
    def steady_state_deg(self) -> float | None:
        return self.final_deg if self.settled else None

    @property
    def steady_state_error_pct(self) -> float | None:
        return self.final_error_pct if self.settled else None

    def as_dict(self) -> dict:
        """The fields and the two steady-state properties, by name."""
        d = asdict(self)
        d.update(steady_state_deg=self.steady_state_deg,
                 steady_state_error_pct=self.steady_state_error_pct)
        return d


#: How the final value is read: the mean over the final window, or the last sample (what
#: MATLAB's ``stepinfo(y, t)`` takes when not given a final value).
FINAL_VALUES = ("tail_mean", "last_sample")


#: The final window of a run [s]: the steady-state value and the sensor's error are read
#: over it.
FINAL_WINDOW_S = 0.3


def step_metrics(t: np.ndarray, y: np.ndarray, command_deg: float, step_time_s: float,
                 final_window_s: float = FINAL_WINDOW_S, band: float = 0.01,
                 final_value: str = "tail_mean") -> StepMetrics:
    """Metrics of a step response y(t) to a step of ``command_deg`` at ``step_time_s``.

    * final value: mean of y over the last ``final_window_s`` (0.3 s of a 2 s run), or with
      ``final_value="last_sample"`` the last sample, as ``stepinfo`` does (the dissertation's
      tables were "extracted using the command stepinfo in MATLAB", Section 4.4);
    * error: (final - command) / command x 100;
    * settling time: from the step instant until |y - y_final| stays below ``band`` (1 %) of
      the peak |y|; None when it is still outside the band inside the final window (then the
      response has not settled);
    * overshoot: how far the peak passes y_final, in % of y_final.

    Parameters
    ----------
    t : np.ndarray
        The sample times, s.
    y : np.ndarray
        The response, deg.
    command_deg : float
        The step's size, non-zero.
    step_time_s : float
        The step's instant, before the last sample.
    final_window_s : float
        The final window asked for (cut to half of what follows the step where the run is
        shorter, ``final_window_for``).
    band : float
        The settling band, as a fraction of the peak |y| (0.01: 1 %).
    final_value : str
        How the final value is read: ``"tail_mean"`` or ``"last_sample"`` (``FINAL_VALUES``).
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    check_choice("final_value", final_value, FINAL_VALUES)
    if command_deg == 0:
        raise ParameterError("command_deg", command_deg, "is invalid: a step metric needs a "
                             "non-zero step", "deg")
    if t.size < 2 or t[-1] <= step_time_s:
        raise ParameterError("duration", float(t[-1]) if t.size else 0.0,
                             f"is too short for step metrics: the run must go on after the "
                             f"step at {step_time_s} s", "s")
    final_window_s = final_window_for(float(t[-1]), step_time_s, final_window_s)
    final = t >= t[-1] - final_window_s
    y_final = float(np.mean(y[final])) if final_value == "tail_mean" else float(y[-1])
    after = t >= step_time_s
    sign = np.sign(command_deg)
    peak = float(y[after][np.argmax(sign * y[after])])
    outside = np.abs(y - y_final) > band * abs(peak)
    outside &= after
    settling = None
    if not outside.any():
        settling = 0.0
    else:
        last = min(np.flatnonzero(outside)[-1] + 1, t.size - 1)  # first sample inside, for good
        if t[last] < t[-1] - final_window_s:
            settling = round(float(t[last] - step_time_s), 9)
    overshoot = max(0.0, float(sign * (peak - y_final) / abs(y_final) * 100.0))
    return StepMetrics(y_final, (y_final - command_deg) / command_deg * 100.0,
                       settling is not None, settling, overshoot, peak,
                       final_window_s=final_window_s)


def final_window_for(t_end_s: float, step_time_s: float, window_s: float) -> float:
    """``window_s``, or half of the time after the step where the run leaves less than twice
    the window after it: a final value is never read over samples from before the step.

    Parameters
    ----------
    t_end_s : float
        The run's end.
    step_time_s : float
        The step's instant.
    window_s : float
        The final window asked for.
    """
    return min(window_s, 0.5 * (t_end_s - step_time_s))


def tail_peak_to_peak(t: np.ndarray, y: np.ndarray, window_s: float = 0.5) -> float:
    """max - min of y over the last ``window_s`` of the run: a residual oscillation (limit
    cycle) that the step metrics' mean would hide.

    Parameters
    ----------
    t : np.ndarray
        The sample times, s.
    y : np.ndarray
        The signal (its unit is the result's).
    window_s : float
        The length of the run's tail.
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    tail = y[t >= t[-1] - window_s]
    return float(tail.max() - tail.min())
