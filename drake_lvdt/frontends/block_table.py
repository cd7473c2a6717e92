"""Per-block transitions of the frame front end, tabulated over (x, xdot) and interpolated.

The circuit on a 200 us block depends on the core position x and velocity xdot only, and the
core moves less than 0.3 % of the stroke in a frame: consecutive frames need nearly the same
transition matrices. ``BlockTable`` computes them exactly (the caller's function, a stack of
matrix exponentials) at the nodes of a grid, each node once, the first time a frame needs it,
and interpolates: cubic (Lagrange, four nodes) in x, quadratic in xdot on three fixed
columns xdot = -1, 0, +1 [1/s] (+-5 in/s).

Why the error is small (``tests/test_frame_front_end.py`` measures it against the exact
recursion, within 1e-8 V):

* x: the interpolation error of a cubic is at most 9/16 / 4! h^4 max |d4Q/dx4| on an inner
  interval. Q = e^{A T} depends on x through L(x)^-1 (eqs. 3.19-3.20); with
  |dA/dx| ~ (R / L)(dL/dx / L) ~ 5e3 1/s over the longest product (T = 128 us) its
  derivatives are O(1) relative, so h = 1/64 of the half stroke (78 mil) gives ~1e-9;
* xdot: A(x, xdot) = A_0(x) + xdot A_1(x) is affine in xdot (the dM/dt terms, eq. 3.21), so
  Q's third derivative in xdot is ~ (T |A_1|)^3 ~ 1e-12 (|A_1| ~ 1 1/s per 1/s): the
  quadratic through -1, 0, 1 is exact to ~1e-12 |xdot (xdot^2 - 1)| / 6, beyond +-1 too.
"""

from __future__ import annotations

import numba
import numpy as np

#: Grid step in normalised position (the stroke is -1..1): 1/64, 129 nodes over the stroke.
X_STEP = 1.0 / 64.0
#: The xdot columns [1/s].
XDOT_NODES = (-1.0, 0.0, 1.0)


@numba.njit(cache=True)
def cubic_weights(t: np.ndarray) -> np.ndarray:
    """Lagrange weights (len(t), 4) of nodes 0, 1, 2, 3 at t.

    Parameters
    ----------
    t : np.ndarray
        Each point's coordinate in node spacings from the first of its four nodes: 1..2 on an
        inner interval, 0..1 or 2..3 at the stroke's ends.
    """
    w = np.empty((t.size, 4))
    for r in range(t.size):
        u = t[r]
        w[r, 0] = -(u - 1) * (u - 2) * (u - 3) / 6
        w[r, 1] = u * (u - 2) * (u - 3) / 2
        w[r, 2] = -u * (u - 1) * (u - 3) / 2
        w[r, 3] = u * (u - 1) * (u - 2) / 6
    return w


@numba.njit(cache=True)
def quadratic_weights(v: float) -> np.ndarray:
    """Lagrange weights of nodes -1, 0, 1 at v.

    Parameters
    ----------
    v : float
        The point between the nodes -1, 0, 1 (here the normalised core velocity xdot, 1/s).
    """
    return np.array([v * (v - 1) / 2, 1 - v * v, v * (v + 1) / 2])


@numba.njit(cache=True)
def _stencils(xs, x_step, last_row):
    """Each x's grid coordinate u and the first of its four nodes (one-sided at the ends of
    the stroke), and the span of nodes lo .. hi they use."""
    u = (xs + 1.0) / x_step
    start = np.empty(xs.size, np.int64)
    for r in range(xs.size):
        start[r] = min(max(int(np.floor(u[r])) - 1, 0), last_row - 3)
    return u, start, start.min(), start.max() + 3


@numba.njit(cache=True)
def _interpolate(patch, lo, u, start, xdot):
    """Rows (len(u), L): the quadratic in xdot over ``patch``'s three columns, then each
    row's cubic over its four x nodes from ``start`` (compiled: the numpy products of a
    few small arrays were mostly call overhead, ``docs/performance.md``)."""
    qw = quadratic_weights(xdot)
    nodes, width = patch.shape[1], patch.shape[2]
    flat = np.zeros((nodes, width))
    for q in range(3):
        for i in range(nodes):
            for c in range(width):
                flat[i, c] += qw[q] * patch[q, i, c]
    weights = cubic_weights(u - start)
    out = np.zeros((u.size, width))
    for r in range(u.size):
        for i in range(4):
            w, row = weights[r, i], start[r] - lo + i
            for c in range(width):
                out[r, c] += w * flat[row, c]
    return out


class BlockTable:
    """``lookup(xs, xdot)``: ``compute(xs, xdots)`` (one row of packed quantities per pair)
    interpolated from the grid around each (x, xdot), the nodes computed on first use and
    kept (only the rows of x a run visits are ever computed).

    Parameters
    ----------
    compute : callable
        ``compute(xs, xdots) -> (len(xs), L)``: the exact packed rows at normalised positions xs
        (-1..1) and velocities xdots (1/s).
    x_step : float
        Grid step in normalised position (the stroke is -1..1): nodes 0 .. 2 / x_step.
    """

    def __init__(self, compute, x_step: float = X_STEP):
        self._compute = compute
        self._x_step = x_step
        self._last_row = round(2.0 / x_step)
        self._rows: dict[int, np.ndarray] = {}       # x node -> (3 xdot columns, L)
        self._last = None

    @property
    def nodes(self) -> int:
        """How many x nodes (each with its three xdot columns) have been computed."""
        return len(self._rows)

    def _patch(self, lo: int, hi: int) -> np.ndarray:
        """(3, hi - lo + 1, L) at x nodes lo .. hi; the last patch is kept (a core at rest
        asks for the same one every frame)."""
        last = self._last       # read once: a table may be shared by threads
        if last is not None and last[0] == lo and last[1] == hi:
            return last[2]
        for i in range(lo, hi + 1):
            if i not in self._rows:     # one node per call: its value never depends on
                x = np.full(len(XDOT_NODES), i * self._x_step - 1.0)    # which others
                self._rows[i] = self._compute(x, np.array(XDOT_NODES))  # a run needed
        patch = np.stack([self._rows[i] for i in range(lo, hi + 1)], axis=1)
        self._last = (lo, hi, patch)
        return patch

    def lookup(self, xs: np.ndarray, xdot: float) -> np.ndarray:
        """The interpolated rows (len(xs), L) of ``compute`` at the positions ``xs`` and the
        velocity ``xdot``, the nodes around them computed on first use.

        Parameters
        ----------
        xs : np.ndarray
            Normalised core positions, -1..1 (the stroke's ends).
        xdot : float
            Normalised core velocity (stroke fractions per second), 1/s; the quadratic is exact to
            ~1e-12 beyond +-1 too.
        """
        u, start, lo, hi = _stencils(np.asarray(xs, dtype=float), self._x_step,
                                     self._last_row)
        return _interpolate(self._patch(lo, hi), lo, u, start, float(xdot))
