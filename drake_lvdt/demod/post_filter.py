"""A digital low-pass on the demodulated position, at the control rate (the dissertation's
future work, Section 5.1: "a digital filter on the demodulator output that cuts frequencies
above half the control rate, with its delay analysed").

Subclasses of :class:`PostFilter` (registry ``POST_FILTERS``): ``none`` (the default: the
position as demodulated), ``butterworth`` and ``bessel`` (scipy.signal.butter / bessel,
digital, order 1 to 4, cutoff ``cutoff_hz`` below the Nyquist frequency of the control rate;
default 125 Hz, a quarter of the 500 Hz rate). The Bessel filter is normalised so that
``cutoff_hz`` is its -3 dB point (``norm="mag"``), like the Butterworth's. The filter runs
inside the demodulator's update (``demod.system.Demodulator``): no extra frame of delay,
only its own group delay, and the sampled-data analysis puts the same coefficients after the
sensor model
(``analysis.sampled_data.SensorModel.post_filter``).
"""

from __future__ import annotations

import abc
import math
from dataclasses import dataclass

import numpy as np
from scipy.signal import bessel, butter, group_delay

from drake_lvdt.registry import Registry, Variant
from drake_lvdt.validation import ParameterError, check_int_at_least, check_positive

POST_FILTERS = Registry("post filter", modules=("drake_lvdt.demod.post_filter",))
MAX_ORDER = 4


@dataclass(frozen=True)
class PostFilter(Variant, registry=POST_FILTERS):
    """A digital filter on the demodulated position."""

    @abc.abstractmethod
    def coefficients(self, period_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(b, a) of the filter in z at the sample period ``period_s``, a[0] = 1.

        Parameters
        ----------
        period_s : float
            Sample period of the filter (the control period), s.
        """


@dataclass(frozen=True)
class NoPostFilter(PostFilter, name="none", label="none"):
    """The position as demodulated."""

    def coefficients(self, period_s):
        return np.array([1.0]), np.array([1.0])


@dataclass(frozen=True)
class ButterworthPostFilter(PostFilter, name="butterworth", label="Butterworth"):
    """Maximally flat; ``cutoff_hz`` its -3 dB point.

    Parameters
    ----------
    cutoff_hz : float
        The -3 dB frequency, Hz (below the Nyquist frequency of the control rate).
    order : int
        Order of the filter, 1..4.
    """

    cutoff_hz: float = 125.0
    order: int = 2

    def __post_init__(self):
        _check(self)

    def coefficients(self, period_s):
        return butter(self.order, self.cutoff_hz, fs=1.0 / period_s)


@dataclass(frozen=True)
class BesselPostFilter(PostFilter, name="bessel", label="Bessel"):
    """Maximally flat group delay; ``cutoff_hz`` its -3 dB point.

    Parameters
    ----------
    cutoff_hz : float
        The -3 dB frequency, Hz (below the Nyquist frequency of the control rate).
    order : int
        Order of the filter, 1..4.
    """

    cutoff_hz: float = 125.0
    order: int = 2

    def __post_init__(self):
        _check(self)

    def coefficients(self, period_s):
        return bessel(self.order, self.cutoff_hz, fs=1.0 / period_s, norm="mag")


def _check(p) -> None:
    check_positive("cutoff_hz", p.cutoff_hz, "Hz")
    check_int_at_least("order", p.order, 1)
    if p.order > MAX_ORDER:
        raise ParameterError("order", p.order, f"is outside the valid range [1, {MAX_ORDER}]: "
                             "the filters are designed up to that order")


def check_rate(p, period_s: float) -> None:
    """The cutoff must lie below the Nyquist frequency of the control rate.

    Parameters
    ----------
    p : PostFilter
        The filter.
    period_s : float
        Sample period (the control period), s.
    """
    nyquist = 0.5 / period_s
    cutoff = getattr(p, "cutoff_hz", None)
    if cutoff is not None and not cutoff < nyquist:
        raise ParameterError("post_filter.cutoff_hz", cutoff,
                             f"is outside the valid range (0, {nyquist:g}) Hz: it must lie "
                             "below the Nyquist frequency of the control rate", "Hz")


def coefficients(p, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the filter ``p`` in z, a[0] = 1.

    Parameters
    ----------
    p : PostFilter
        The filter.
    period_s : float
        Sample period, s.
    """
    return p.coefficients(period_s)


def low_frequency_delay_s(p, period_s: float) -> float:
    """Group delay at 1 Hz [s] (the delay the loop sees at its crossover and below).

    Parameters
    ----------
    p : PostFilter
        The filter.
    period_s : float
        Sample period, s.
    """
    b, a = coefficients(p, period_s)
    w = 2.0 * math.pi * 1.0 * period_s
    return float(group_delay((b, a), w=[w])[1][0] * period_s)


def state_space(p, period_s: float):
    """(A, B, C, D) of the filter (direct form II transposed), or None for ``none``.

    Parameters
    ----------
    p : PostFilter
        The filter.
    period_s : float
        Sample period, s.
    """
    if isinstance(p, NoPostFilter):
        return None
    from scipy.signal import tf2ss
    return tuple(np.atleast_2d(m) for m in tf2ss(*coefficients(p, period_s)))
