"""Least-squares fit of a sine at a known frequency: the demodulators' and monitors' shared
estimator and the benches' amplitude/phase measurement."""

from __future__ import annotations

import functools
import math

import numpy as np


@functools.lru_cache(maxsize=64)
def fit_operator(n: int, cycles_per_sample: float, with_offset: bool = True) -> np.ndarray:
    """Pseudo-inverse of the basis [1, cos wk, sin wk] (or [cos, sin]), k = 0..n-1, w = 2 pi
    ``cycles_per_sample``: one matrix-vector product gives [c, a, b] of
    ``c + a cos(wk) + b sin(wk)``. The window need not hold whole periods (the full Gram matrix
    accounts for the columns' non-orthogonality). Cached and read-only.

    Parameters
    ----------
    n : int
        Samples in the window.
    cycles_per_sample : float
        The carrier's frequency over the sample rate (cycles per sample).
    with_offset : bool
        Fit the offset c too (basis [1, cos, sin]); False: [cos, sin] only.
    """
    phase = 2.0 * np.pi * cycles_per_sample * np.arange(n)
    cols = [np.cos(phase), np.sin(phase)]
    if with_offset:
        cols.insert(0, np.ones(n))
    op = np.linalg.pinv(np.column_stack(cols))
    op.setflags(write=False)
    return op


def common_phase_amplitudes(ia: float, qa: float, ib: float, qb: float):
    """(Va, Vb): two channels' carriers i cos wk + q sin wk projected on the phase of their
    sum, V = i cos(phi) + q sin(phi), phi = atan2(q_a + q_b, i_a + i_b). Given the phase it is
    linear in the data (hence unbiased) and signed; the sum is the strongest signal over the
    stroke, and the phase's error enters the amplitudes only to second order.

    Parameters
    ----------
    ia : float
        Channel A's in-phase amplitude (the cos wk term), in the data's unit (codes or V).
    qa : float
        Channel A's quadrature amplitude (the sin wk term), same unit.
    ib : float
        Channel B's in-phase amplitude, same unit.
    qb : float
        Channel B's quadrature amplitude, same unit.
    """
    phi = math.atan2(qa + qb, ia + ib)
    c, s = math.cos(phi), math.sin(phi)
    return ia * c + qa * s, ib * c + qb * s


def fit_rms_phase(t: np.ndarray, y: np.ndarray, freq_hz: float):
    """``y = c + a sin(wt) + b cos(wt)`` by least squares on arbitrary times ``t``; returns
    (rms, phase of the sine relative to sin(wt) [deg], dc).

    Parameters
    ----------
    t : np.ndarray
        Sample times, s (any spacing).
    y : np.ndarray
        The samples at ``t`` (any unit; the rms and dc are in it).
    freq_hz : float
        The sine's known frequency.
    """
    w = 2 * np.pi * freq_hz
    basis = np.column_stack([np.ones_like(t), np.sin(w * t), np.cos(w * t)])
    c, a, b = np.linalg.lstsq(basis, y, rcond=None)[0]
    return np.hypot(a, b) / np.sqrt(2), np.degrees(np.arctan2(b, a)), c
