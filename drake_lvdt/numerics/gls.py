"""Estimation of two channels' carriers under stationary, cross-correlated noise: the
covariance matrix of a window, the generalised least-squares (noise-whitened) operator and the
Cramer-Rao bound on the ratiometric position, which share that algebra.

A window holds n samples of two channels, stacked y = [y_a; y_b] (2n). The noise is described
by its lag covariances ``r[p][q][k] = E[e_p(i + k) e_q(i)]`` (p, q = channel A, B; k = 0 ..
n - 1), so its covariance is block Toeplitz: block (p, q) holds E[e_p(i) e_q(j)] =
r[p][q][i - j] for i >= j and r[q][p][j - i] above the diagonal.

GLS (Kay, *Fundamentals of Statistical Signal Processing: Estimation Theory*, 1993, eq. 4.30):
for the linear model y = X theta + e, e ~ N(0, Sigma), theta = (X' Sigma^-1 X)^-1 X' Sigma^-1 y
is the minimum-variance unbiased estimator, with covariance (X' Sigma^-1 X)^-1. Here X holds
[1, cos wk, sin wk] per channel (the synchronous fit's basis), so theta is each channel's
offset and in-phase / quadrature amplitude. The bound (Kay eq. 3.31, the Gaussian Fisher
information J' Sigma^-1 J of the signal's Jacobian J) is for five unknowns, the two
amplitudes, one carrier phase common to both secondaries and the two offsets; the position's
is g' I^-1 g with g the gradient of eqs. 4.1 and 4.9.

Both need Sigma^-1 times a few vectors. ``DenseNoise`` factors the block-Toeplitz matrix
(Cholesky, O(n^3): 4.6 Gflop for a 1200-sample window); ``MarkovNoise`` uses the noise's own
state-space form, the circuit driven by white noise and sampled (z_{k+1} = A z_k + w_k,
e_k = C z_k + v_k, stationary), whose Kalman filter's innovations eps = L^-1 e with
covariances S_k factor Sigma = L S L' (Kailath, Sayed and Hassibi, *Linear Estimation*, 2000,
Section 9.2), so Sigma^-1 v = L^-T S^-1 L^-1 v: the filter over the window, then its adjoint
backwards, O(n) for each vector. The two agree (``tests/test_whitened.py``).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.linalg import cho_factor, cho_solve, toeplitz

from drake_lvdt.validation import ParameterError

#: Rows of theta (per channel: offset, cos, sin) the estimator keeps: the carrier's in-phase
#: and quadrature amplitudes of A, then of B.
IQ_ROWS = (1, 2, 4, 5)


def block_toeplitz(r: np.ndarray) -> np.ndarray:
    """The (2n, 2n) covariance of a window from the lag covariances ``r`` (2, 2, n).

    Parameters
    ----------
    r : np.ndarray
        Lag covariances (2, 2, n), ``r[p][q][k] = E[e_p(i + k) e_q(i)]``, in the samples' unit
        squared (another shape is refused).
    """
    r = np.asarray(r, dtype=float)
    if r.ndim != 3 or r.shape[:2] != (2, 2):
        raise ParameterError("covariance", f"shape {r.shape}", "is invalid: must be "
                             "(2, 2, lags), r[p][q][k] = E[e_p(i + k) e_q(i)]")
    return np.block([[toeplitz(r[p, q], r[q, p]) for q in range(2)] for p in range(2)])


def carrier_basis(n: int, cycles_per_sample: float) -> np.ndarray:
    """[1, cos wk, sin wk], k = 0 .. n - 1, w = 2 pi ``cycles_per_sample`` (n, 3).

    Parameters
    ----------
    n : int
        Samples in the window.
    cycles_per_sample : float
        The carrier's frequency over the sample rate (cycles per sample).
    """
    phase = 2.0 * math.pi * cycles_per_sample * np.arange(n)
    return np.column_stack([np.ones(n), np.cos(phase), np.sin(phase)])


class DenseNoise:
    """The noise of lag covariances ``r`` (2, 2, n): ``solve`` by a Cholesky factor of its
    block-Toeplitz covariance (a whisker of ridge, 1e-12 of the mean variance, keeps it
    positive definite where the two channels' noise is all but identical).

    Parameters
    ----------
    r : np.ndarray
        Lag covariances (2, 2, n) of the two channels' noise (``block_toeplitz``), in the samples'
        unit squared.
    """

    def __init__(self, r: np.ndarray):
        sigma = block_toeplitz(r)
        self.n = sigma.shape[0] // 2
        ridge = 1e-12 * float(np.trace(sigma)) / sigma.shape[0]
        self._factor = cho_factor(sigma + ridge * np.eye(sigma.shape[0]))

    def solve(self, v: np.ndarray) -> np.ndarray:
        """Sigma^-1 v for v (2n, m) stacked [channel A; channel B].

        Parameters
        ----------
        v : np.ndarray
            Vectors (2n, m) stacked [channel A; channel B].
        """
        return cho_solve(self._factor, v)


class MarkovNoise:
    """The noise e_k = C z_k + v_k of a stationary state z_{k+1} = A z_k + w_k (Cov z = P,
    Cov w = P - A P A') with white v_k (variances ``white``, one per channel), over a window
    of ``n`` samples: ``solve`` by the Kalman filter's innovations and their adjoint (module
    docstring). The gains are computed once (the Riccati recursion from z_0 ~ N(0, P)).

    Parameters
    ----------
    a : np.ndarray
        State transition A (nz, nz) from one sample to the next.
    p : np.ndarray
        The state's stationary covariance P (nz, nz).
    c : np.ndarray
        Output matrix C (2, nz): each channel's noise from the state.
    white : array_like
        Variances of the white noise v_k added to each channel (2), in the samples' unit squared.
    n : int
        Samples in the window.
    """

    def __init__(self, a: np.ndarray, p: np.ndarray, c: np.ndarray, white, n: int):
        self.n = int(n)
        a, p, c = (np.ascontiguousarray(m, dtype=float) for m in (a, p, c))
        self._trans, self._gain, self._s_inv = _kalman_gains(
            a, p, c, np.diag(np.asarray(white, dtype=float)), self.n)
        self._c = np.ascontiguousarray(c, dtype=float)
        self._trans_t = np.ascontiguousarray(self._trans.transpose(0, 2, 1))
        self._gain_t = np.ascontiguousarray(self._gain.transpose(0, 2, 1))
        self._c_t = np.ascontiguousarray(self._c.T)

    def solve(self, v: np.ndarray) -> np.ndarray:
        """Sigma^-1 v for v (2n, m) stacked [channel A; channel B].

        Parameters
        ----------
        v : np.ndarray
            Vectors (2n, m) stacked [channel A; channel B].
        """
        shape = np.shape(v)
        steps = np.ascontiguousarray(np.asarray(v, dtype=float).reshape(
            2, self.n, -1).transpose(1, 0, 2))
        out = _kalman_solve(steps, self._trans, self._gain, self._s_inv, self._c,
                            self._trans_t, self._gain_t, self._c_t)
        return out.transpose(1, 0, 2).reshape(shape)


@numba.njit(cache=True)
def _kalman_gains(a, p, c, r, n):
    """(A_k = A (I - K_k C), B_k = A K_k, S_k^-1) of the Riccati recursion from P_0 = P
    (predicted form, symmetrised at each step)."""
    nz = a.shape[0]
    q = p - a @ p @ a.T
    trans = np.empty((n, nz, nz))
    gain = np.empty((n, nz, 2))
    s_inv = np.empty((n, 2, 2))
    pk = p.copy()
    for k in range(n):
        s = c @ pk @ c.T + r
        si = np.linalg.inv(s)
        s_inv[k] = 0.5 * (si + si.T)
        kk = pk @ c.T @ s_inv[k]
        trans[k] = a - a @ kk @ c
        gain[k] = a @ kk
        pk = a @ (pk - kk @ c @ pk) @ a.T + q
        pk = 0.5 * (pk + pk.T)
    return trans, gain, s_inv


@numba.njit(cache=True)
def _kalman_solve(v, trans, gain, s_inv, c, trans_t, gain_t, c_t):
    """L^-T S^-1 L^-1 v for v (n, 2, m): the innovations forwards (eps_k = v_k - C m_k,
    m_{k+1} = A_k m_k + B_k v_k), z_k = S_k^-1 eps_k, then the adjoint backwards
    (out_k = z_k - B_k' lam, lam <- C' z_k + A_k' lam)."""
    n, _, m = v.shape
    nz = trans.shape[1]
    z = np.empty_like(v)
    state = np.zeros((nz, m))
    for k in range(n):
        eps = v[k] - c @ state
        z[k] = s_inv[k] @ eps
        state = trans[k] @ state + gain[k] @ v[k]
    out = np.empty_like(v)
    lam = np.zeros((nz, m))
    for k in range(n - 1, -1, -1):
        out[k] = z[k] - gain_t[k] @ lam
        lam = c_t @ z[k] + trans_t[k] @ lam
    return out


def gls_operator(noise, cycles_per_sample: float) -> np.ndarray:
    """The rows ``IQ_ROWS`` of (X' Sigma^-1 X)^-1 X' Sigma^-1 for ``noise`` (a
    ``DenseNoise`` or ``MarkovNoise``): one (4, 2n) product with [y_a; y_b] gives (i_a, q_a,
    i_b, q_b), the carrier of each channel as i cos wk + q sin wk, with both offsets
    estimated jointly. Read-only.

    Parameters
    ----------
    noise : DenseNoise or MarkovNoise
        The window's noise (its ``n`` and ``solve``).
    cycles_per_sample : float
        The carrier's frequency over the sample rate (cycles per sample).
    """
    n = noise.n
    basis = carrier_basis(n, cycles_per_sample)
    x = np.zeros((2 * n, 6))
    x[:n, :3], x[n:, 3:] = basis, basis
    w = noise.solve(x)                                    # Sigma^-1 X
    op = np.linalg.solve(x.T @ w, w.T)[list(IQ_ROWS)]
    op.setflags(write=False)
    return op


def position_gradient(va: float, vb: float, r_max: float, stroke_in: float):
    """(d x / d Va, d x / d Vb) [in per code] of x = (Va - Vb) / (Va + Vb) / r_max S_max
    (eqs. 4.1, 4.9).

    Parameters
    ----------
    va : float
        Channel A's carrier amplitude Va, codes.
    vb : float
        Channel B's carrier amplitude Vb, codes; Va + Vb > 0.
    r_max : float
        The ratio at full stroke of eq. 4.9 (the dissertation's 0.5).
    stroke_in : float
        S_max, the LVDT's half stroke (eq. 4.9).
    """
    scale = stroke_in / r_max
    s = va + vb
    return scale * 2.0 * vb / s ** 2, -scale * 2.0 * va / s ** 2


def carrier_of(mean_frame: np.ndarray, cycles_per_sample: float):
    """(amplitudes (Va, Vb), common phase [rad]) of a noise-free frame (2, n) by least squares:
    the signal c + V sin(wk + phase) of each channel, the phase their mean.

    Parameters
    ----------
    mean_frame : np.ndarray
        The noise-free window (2, n) of both channels, codes.
    cycles_per_sample : float
        The carrier's frequency over the sample rate (cycles per sample).
    """
    basis = carrier_basis(mean_frame.shape[1], cycles_per_sample)
    amps, phases = [], []
    for c in range(2):
        _, cs, sn = np.linalg.lstsq(basis, mean_frame[c], rcond=None)[0]
        amps.append(math.hypot(sn, cs))          # V sin(wk + p) = V sin p cos + V cos p sin
        phases.append(math.atan2(cs, sn))
    return tuple(amps), 0.5 * (phases[0] + phases[1])


def position_bound_in(mean_frame: np.ndarray, noise, cycles_per_sample: float,
                      r_max: float, stroke_in: float) -> float:
    """The Cramer-Rao bound on the position's standard deviation [in] (module docstring) for
    a window whose noise-free part is ``mean_frame`` (2, n) [codes] and whose noise is
    ``noise`` (a ``DenseNoise`` or ``MarkovNoise``, or lag covariances (2, 2, n) [codes^2]).

    Parameters
    ----------
    mean_frame : np.ndarray
        The noise-free window (2, n) of both channels, codes.
    noise : DenseNoise, MarkovNoise or np.ndarray
        The window's noise: a ``DenseNoise`` or ``MarkovNoise``, or lag covariances (2, 2, n),
        codes^2.
    cycles_per_sample : float
        The carrier's frequency over the sample rate (cycles per sample).
    r_max : float
        The ratio at full stroke of eq. 4.9 (the dissertation's 0.5).
    stroke_in : float
        S_max, the LVDT's half stroke (eq. 4.9).
    """
    if not hasattr(noise, "solve"):
        noise = DenseNoise(noise)
    n = mean_frame.shape[1]
    (va, vb), phase = carrier_of(mean_frame, cycles_per_sample)
    wk = 2.0 * math.pi * cycles_per_sample * np.arange(n) + phase
    jac = np.zeros((2 * n, 5))          # [V_a, V_b, phase, offset_a, offset_b]
    for c, v in enumerate((va, vb)):
        rows = slice(c * n, (c + 1) * n)
        jac[rows, c] = np.sin(wk)
        jac[rows, 2] = v * np.cos(wk)
        jac[rows, 3 + c] = 1.0
    fisher = jac.T @ noise.solve(jac)
    g = np.zeros(5)
    g[:2] = position_gradient(va, vb, r_max, stroke_in)
    return float(math.sqrt(g @ np.linalg.solve(fisher, g)))


def linear_std_in(weights: np.ndarray, r: np.ndarray) -> float:
    """Standard deviation sqrt(h' Sigma h) of a linear estimate h' [e_a; e_b] of the noise
    with lag covariances ``r`` (2, 2, n), ``weights`` h (2n) [in per code]: an estimator's
    exact spread, to first order, under a given covariance. Summed over lags, sum_pq sum_k
    R_pq(k) sum_j h_p(j + k) h_q(j), without forming Sigma.

    Parameters
    ----------
    weights : np.ndarray
        The estimate's weights h (2n) on [e_a; e_b], in per code.
    r : np.ndarray
        Lag covariances (2, 2, n) of the two channels' noise, codes^2.
    """
    r = np.asarray(r, dtype=float)
    n = r.shape[2]
    h = np.asarray(weights, dtype=float).reshape(2, n)
    var = 0.0
    for p in range(2):
        for q in range(2):
            lags = np.concatenate([r[q, p, :0:-1], r[p, q]])     # R_pq(k), k = -(n-1)..n-1
            var += float(np.dot(lags, np.correlate(h[p], h[q], "full")))
    return math.sqrt(var)
