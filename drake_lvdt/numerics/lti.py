"""Linear time-invariant systems: the numerics every block shares.

Matrix exponential, zero-order-hold and Tustin discretisation, matrix powers, the free and
forced response of ``z[j+1] = Phi z[j] + f[j]`` (by doubling and by a parallel scan over a
stack of systems, both compiled), window averages and the state-space algebra of the sampled-data loop (series, unity feedback, frequency response).
Used by the frame front end, the exact EHSV first stage, the dissertation's Tustin first stage
and the sampled-data analysis, so each is computed one way only.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic
from scipy.signal import cont2discrete

from drake_lvdt.validation import ParameterError, check_positive


#: Above this 1-norm ``expm`` hands over to scipy's Pade approximant: each squaring of the
#: Taylor series doubles its rounding error, and stiff matrices over a long step (the EHSV
#: first stage over 2 ms: norm ~4e4, 17 squarings) lose ~1e-11.
TAYLOR_NORM_LIMIT = 64.0


def expm(m: np.ndarray) -> np.ndarray:
    """Matrix exponential of one matrix or of a stack (..., n, n): scaling and squaring with a
    12th-order Taylor series for matrices of 1-norm up to ``TAYLOR_NORM_LIMIT`` (at most 7
    squarings: ~1e-14 relative, and about 50x faster than ``scipy.linalg.expm``, whose
    per-call overhead dominates for the small matrices of the frame front end),
    ``scipy.linalg.expm`` above it. A stack is scaled by its largest norm, so one sequence
    of products serves all its matrices.

    Parameters
    ----------
    m : np.ndarray
        The matrix (n, n) or a stack of them (..., n, n), in units of the step's rate times the
        step (dimensionless: A h).
    """
    norm = np.abs(m).sum(axis=-2).max()          # the 1-norm (the largest of a stack)
    if norm > TAYLOR_NORM_LIMIT:
        from scipy.linalg import expm as pade_expm
        return pade_expm(m)
    squarings = max(0, int(np.ceil(np.log2(norm / 0.5)))) if norm > 0.5 else 0
    b = m / 2.0**squarings
    result = term = np.broadcast_to(np.eye(m.shape[-1]), m.shape)
    for k in range(1, 13):
        term = term @ b / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


def zoh(a: np.ndarray, b: np.ndarray, h: float):
    """Exact zero-order-hold discretisation over ``h``: (Phi, Gamma) with
    [Phi Gamma; 0 I] = expm([A B; 0 0] h) (Van Loan 1978); ``a`` and ``b`` may be stacks
    (..., n, n) and (..., n, m).

    Parameters
    ----------
    a : np.ndarray
        The continuous state matrix A (n, n), or a stack (..., n, n), 1/s.
    b : np.ndarray
        The continuous input matrix B (n, m), or a stack (..., n, m), state units per input unit
        per second.
    h : float
        The hold interval, s.
    """
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    n, m = b.shape[-2:]
    block = np.zeros(a.shape[:-2] + (n + m, n + m))
    block[..., :n, :n], block[..., :n, n:] = a, b
    e = expm(block * h)
    return e[..., :n, :n], e[..., :n, n:]


def zoh_invertible(a: np.ndarray, b: np.ndarray, h: float):
    """Zero-order hold for an invertible A: Phi = e^{A h}, Gamma = A^-1 (Phi - I) B. The same
    discretisation as :func:`zoh` by another route (the exponential of A alone), kept for the
    EHSV first stage, whose loop trajectories it fixes to the last digit of the tables; the
    two agree to ~1e-11 on that stiff 3 x 3 system.

    Parameters
    ----------
    a : np.ndarray
        The continuous state matrix A (n, n), invertible, 1/s.
    b : np.ndarray
        The continuous input matrix B (n, m), state units per input unit per second.
    h : float
        The hold interval, s.
    """
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    phi = expm(a * h)
    return phi, np.linalg.solve(a, (phi - np.eye(a.shape[0])) @ b)


def window_average(a, b, c, d, window_s: float):
    """(C_w, D_w) with (1/T_w) int_0^{T_w} y(tau) d tau = C_w x(0) + D_w u for a constant input
    u: the last block row of expm([[A, B, 0], [0, 0, 0], [C, D, 0]] T_w) / T_w.

    Parameters
    ----------
    a : np.ndarray
        The continuous state matrix A (n, n), 1/s.
    b : np.ndarray
        The input matrix B (n, m), state units per input unit per second.
    c : np.ndarray
        The output matrix C (p, n), output units per state unit.
    d : np.ndarray
        The feedthrough D (p, m), output units per input unit.
    window_s : float
        The averaging window T_w, s, > 0.
    """
    check_positive("window_s", window_s, "s")
    a, b, c, d = (np.atleast_2d(v) for v in (a, b, c, d))
    n, m, p = a.shape[0], b.shape[1], c.shape[0]
    big = np.zeros((n + m + p, n + m + p))
    big[:n, :n], big[:n, n:n + m] = a, b
    big[n + m:, :n], big[n + m:, n:n + m] = c, d
    e = expm(big * window_s)
    return e[n + m:, :n] / window_s, e[n + m:, n:n + m] / window_s


def weighted_samples(a, b, c, d, taus, weights):
    """(C_w, D_w) with sum_i w_i y(tau_i) = C_w x(0) + D_w u for a constant input u (ZOH):
    y(tau) = C (Phi(tau) x(0) + Gamma(tau) u) + D u, with ``zoh`` at each tau_i.

    Parameters
    ----------
    a, b, c, d : np.ndarray
        The continuous system sampled, as in :func:`window_average`: A (n, n) in 1/s, B (n, m),
        C (p, n), D (p, m).
    taus : array_like
        The sampling instants tau_i after x(0), s, one per weight.
    weights : array_like
        The weights w_i of the samples y(tau_i), dimensionless, one per instant.
    """
    a, b, c, d = (np.atleast_2d(v) for v in (a, b, c, d))
    weights = np.asarray(weights, dtype=float)
    cw = np.zeros((c.shape[0], a.shape[0]))
    dw = np.zeros((c.shape[0], b.shape[1]))
    for tau, w in zip(np.asarray(taus, dtype=float), weights):
        phi, gamma = zoh(a, b, float(tau))
        cw += w * (c @ phi)
        dw += w * (c @ gamma + d)
    return cw, dw


def tustin(num, den, dt: float):
    """Bilinear (Tustin) discretisation of num/den in s (highest power first), as MATLAB's
    ``c2d(sys, dt, 'tustin')``; returns (num_z, den_z) with den_z[0] = 1.

    Parameters
    ----------
    num : array_like
        The numerator's coefficients in s, highest power first.
    den : array_like
        The denominator's coefficients in s, highest power first.
    dt : float
        The sampling period, s, > 0.
    """
    check_positive("dt", dt, "s")
    num_z, den_z, _ = cont2discrete((num, den), dt, method="bilinear")
    num_z = np.atleast_1d(np.squeeze(num_z))
    den_z = np.atleast_1d(np.squeeze(den_z))
    return num_z / den_z[0], den_z / den_z[0]


def matrix_powers(phi: np.ndarray, count: int) -> np.ndarray:
    """[I, Phi, Phi^2, ..., Phi^count] by doubling (log2(count) products): (count + 1, n, n),
    or (..., count + 1, n, n) for a stack of matrices (..., n, n).

    Parameters
    ----------
    phi : np.ndarray
        The matrix Phi (n, n), or a stack (..., n, n).
    count : int
        The highest power, >= 0.
    """
    phi = phi[..., None, :, :]
    powers = np.broadcast_to(np.eye(phi.shape[-1]), phi.shape)
    square = phi
    while powers.shape[-3] < count + 1:
        powers = np.concatenate([powers, powers @ square], axis=-3)
        square = square @ square
    return powers[..., :count + 1, :, :]


def squarings(phi: np.ndarray, count: int) -> list:
    """[Phi, Phi^2, Phi^4, ...], the powers 2^k < ``count`` (``phi`` one matrix or a stack).

    Parameters
    ----------
    phi : np.ndarray
        The matrix Phi (n, n), or a stack (..., n, n).
    count : int
        The number of powers the squarings must reach (the last is the largest 2^k below it), >= 1.
    """
    out = [phi]
    while 2 ** len(out) < count:
        out.append(out[-1] @ out[-1])
    return out


def power_from_squarings(squares: list, m: int) -> np.ndarray:
    """Phi^m (0 < m < 2^len(squares)) as the product of the squarings of its binary digits.

    Parameters
    ----------
    squares : list of np.ndarray
        Phi, Phi^2, Phi^4, ... (:func:`squarings`), each (n, n) or a stack.
    m : int
        The power, 0 < m < 2^len(squares).
    """
    result = None
    for k, square in enumerate(squares):
        if m >> k & 1:
            result = square if result is None else result @ square
    return result


def scan_forced(squares: list, forced: np.ndarray) -> np.ndarray:
    """The zero-state response of ``z[j+1] = Phi z[j] + forced[..., j]``: s[..., j] = sum over
    l < j of Phi^(j-1-l) forced[..., l] for j = 0 .. m (``forced`` (..., n, m), ``squares``
    from :func:`squarings` with 2^len >= m + 1, each (n, n) or a stack like ``forced``'s): a
    Hillis-Steele scan, s[..., k:] += Phi^k s[..., :-k] for k = 1, 2, 4, ..., with no
    transform and no rounding beyond the products' and sums' (``scan_blocks``).

    Parameters
    ----------
    squares : list of np.ndarray
        Phi^(2^k) (:func:`squarings`), 2^len(squares) >= m + 1, each (n, n) or a stack like
        ``forced``'s leading axes.
    forced : np.ndarray
        The forcing terms (..., n, m), column j added to the state at step j, in the state's units.
    """
    forced = np.asarray(forced, dtype=float)
    lead, (n, m) = forced.shape[:-2], forced.shape[-2:]
    sq = np.stack([np.broadcast_to(q, lead + (n, n)) for q in squares], axis=-3)
    return scan_blocks(sq.reshape((-1,) + sq.shape[-3:]), forced.reshape(-1, n, m)).reshape(
        lead + (n, m + 1))


@intrinsic
def _fma(typingctx, a, b, c):
    """a b + c rounded once (LLVM's fma)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)
    return sig, codegen


@numba.njit(cache=True)
def scan_blocks(squares, forced):
    """:func:`scan_forced` of blocks: ``squares`` (blocks, levels, >= n, >= n), Phi^(2^k) of
    each block (the top-left n x n is used, so a block's squarings of a larger state can be
    passed as they are), ``forced`` (blocks, n, m), one :func:`scan_block` each.

    Parameters
    ----------
    squares : np.ndarray
        Phi^(2^k) of each block, (blocks, levels, >= n, >= n), float64 (the top-left n x n is
        used).
    forced : np.ndarray
        The forcing terms (blocks, n, m), float64, in the state's units.
    """
    blocks, n, m = forced.shape
    s = np.empty((blocks, n, m + 1))
    tmp = np.empty((n, m + 1))
    for b in range(blocks):
        scan_block(squares[b], forced[b], s[b], tmp)
    return s


@numba.njit(cache=True)
def scan_block(squares, forced, s, tmp):
    """One block of :func:`scan_blocks` into ``s`` (n, m + 1), ``squares`` (levels, >= n,
    >= n), ``tmp`` scratch (n, >= m + 1). The products are :func:`fused_product`'s, so the
    numbers are those of the numpy scan this replaces (``docs/performance.md``).

    Parameters
    ----------
    squares : np.ndarray
        Phi^(2^k) of the block, (levels, >= n, >= n), float64.
    forced : np.ndarray
        The block's forcing terms (n, m), float64, in the state's units.
    s : np.ndarray
        The output (n, m + 1), float64: the zero-state response at steps 0 .. m, written here.
    tmp : np.ndarray
        Scratch (n, >= m + 1), float64, overwritten.
    """
    n, m = forced.shape
    levels = squares.shape[0]
    s[:, 0] = 0.0
    s[:, 1:] = forced
    shift, k = 1, 0
    while k < levels and shift <= m:
        width = m + 1 - shift
        # tmp = Phi^shift s[:, :width], every row before any sum
        fused_product(squares[k, :n, :n], s, tmp, width)
        for i in range(n):
            _add(s[i, shift:], tmp[i], width)
        shift *= 2
        k += 1


@numba.njit(cache=True, boundscheck=False)
def fused_product(a, x, out, width):
    """out[:, :width] = a @ x[:, :width], each entry's sum over l in order: a[i, 0] x[0, j]
    rounded, then one fused multiply-add (one rounding) per further l. That is what numpy's
    matmul got from OpenBLAS's dgemm for the products of 5 and 20 terms the compiled kernels
    replace (``docs/performance.md``), so they kept its numbers, and it no longer
    depends on which BLAS kernel a machine picks. Each row is a few vectorised passes over
    j, each taking four terms of the sum (the same operations in the same order as one term
    per pass, with a quarter of the loads and stores of the partial sums).

    Parameters
    ----------
    a : np.ndarray
        The left factor (rows, terms), float64.
    x : np.ndarray
        The right factor (terms, >= width), float64.
    out : np.ndarray
        The product's output (rows, >= width), float64; its first ``width`` columns are written.
    width : int
        The number of columns of ``x`` multiplied, >= 0.
    """
    terms = a.shape[1]
    for i in range(a.shape[0]):
        o = out[i]
        if terms >= 4:
            _first4(o, a[i, 0], x[0], a[i, 1], x[1], a[i, 2], x[2], a[i, 3], x[3], width)
            l = 4
        else:
            _scaled(o, a[i, 0], x[0], width)
            l = 1
        while l + 4 <= terms:
            _fused4(o, a[i, l], x[l], a[i, l + 1], x[l + 1], a[i, l + 2], x[l + 2],
                    a[i, l + 3], x[l + 3], width)
            l += 4
        while l < terms:
            _fused(o, a[i, l], x[l], width)
            l += 1


@numba.njit(cache=True, boundscheck=False)
def _first4(out, a0, x0, a1, x1, a2, x2, a3, x3, width):
    for j in range(width):
        out[j] = _fma(a3, x3[j], _fma(a2, x2[j], _fma(a1, x1[j], a0 * x0[j])))


@numba.njit(cache=True, boundscheck=False)
def _fused4(out, a0, x0, a1, x1, a2, x2, a3, x3, width):
    for j in range(width):
        out[j] = _fma(a3, x3[j], _fma(a2, x2[j], _fma(a1, x1[j], _fma(a0, x0[j], out[j]))))


@numba.njit(cache=True, boundscheck=False)
def _scaled(out, a, x, width):
    for j in range(width):
        out[j] = a * x[j]


@numba.njit(cache=True, boundscheck=False)
def _fused(out, a, x, width):
    for j in range(width):
        out[j] = _fma(a, x[j], out[j])


@numba.njit(cache=True)
def _add(out, x, width):
    for j in range(width):
        out[j] = out[j] + x[j]


@numba.njit(cache=True)
def doubling(squares, n: int, z0, m: int, out, tmp):
    """Phi^j z0 for j = 0 .. m - 1 into the columns of ``out`` (n, >= m), by doubling: the
    columns 2^k .. 2^(k+1) - 1 are Phi^(2^k) times the columns before them. ``squares`` holds
    Phi^(2^k) of :func:`squarings` flat, entry (k, i, l) at (k n + i) n + l (so that a row
    of a table can be passed as it is); ``tmp`` is scratch of at least m / 2 entries.
    Compiled: one call instead of a numpy product per power of two; each product's sum runs
    over l in order, and the loop over columns is the innermost, which the compiler
    vectorises.

    Parameters
    ----------
    squares : np.ndarray
        Phi^(2^k) of :func:`squarings` flattened, (levels n n,) float64, entry (k, i, l) at (k n +
        i) n + l; 2^levels >= m.
    n : int
        The state's dimension, >= 1.
    z0 : np.ndarray
        The initial state (n,), float64.
    m : int
        The number of steps (columns of ``out`` written), >= 1.
    out : np.ndarray
        The output (n, >= m), float64: column j receives Phi^j z0.
    tmp : np.ndarray
        Scratch of at least m / 2 float64 entries, overwritten.
    """
    out[:, 0] = z0
    width, k = 1, 0
    while width < m:
        count = min(width, m - width)
        base = k * n * n
        for i in range(n):
            tmp[:count] = 0.0
            for l in range(n):
                a = squares[base + i * n + l]
                for j in range(count):
                    tmp[j] += a * out[l, j]
            out[i, width:width + count] = tmp[:count]
        width *= 2
        k += 1


def free_response(squares: list, z0: np.ndarray, m: int) -> np.ndarray:
    """Phi^j z0 for j = 0 .. m - 1 as columns (n, m) (``z0`` (n,)), by :func:`doubling`.

    Parameters
    ----------
    squares : list of np.ndarray
        Phi^(2^k) of :func:`squarings`, each (n, n), with 2^len(squares) >= m.
    z0 : np.ndarray
        The initial state (n,), in the state's units.
    m : int
        The number of steps (columns returned), >= 1.
    """
    n = z0.size
    out = np.empty((n, m))
    doubling(np.concatenate([np.ravel(q) for q in squares]), n, np.asarray(z0, dtype=float),
             m, out, np.empty(m))
    return out


def propagate(phi: np.ndarray, z0: np.ndarray, m: int, forced=None, rows=(0,)):
    """``z[j+1] = Phi z[j] + forced[:, j]`` for j < m (``forced`` (n, m) or None): the outputs
    ``z[rows]`` at z[0] .. z[m-1], shape (len(rows), m), and z[m].

    Parameters
    ----------
    phi : np.ndarray
        The one-step transition matrix Phi (n, n).
    z0 : np.ndarray
        The initial state z[0] (n,), in the state's units.
    m : int
        The number of steps, >= 0 (0 returns no outputs and z0).
    forced : np.ndarray or None
        The forcing terms (n, m), column j added at step j, in the state's units; None for the free
        response.
    rows : sequence of int
        The state components returned as outputs.
    """
    if m == 0:
        return np.empty((len(rows), 0)), z0
    squares = squarings(phi, m + 1)
    z = free_response(squares, z0, m + 1)
    if forced is not None:
        z = z + scan_forced(squares, forced)
    return z[list(rows), :m], z[:, m]


# --- state-space algebra of discrete loops ---------------------------------------------

def delay(samples: int):
    """z^-samples as a shift register (samples >= 1): (A, B, C, D).

    Parameters
    ----------
    samples : int
        The delay in samples, >= 1.
    """
    a = np.eye(samples, k=-1)
    b = np.zeros((samples, 1))
    b[0, 0] = 1.0
    c = np.zeros((1, samples))
    c[0, -1] = 1.0
    return a, b, c, np.zeros((1, 1))


def series(first, second):
    """``second`` driven by the (single) output of ``first``: states [first, second].

    Parameters
    ----------
    first : tuple of np.ndarray
        The upstream system (A, B, C, D), single output.
    second : tuple of np.ndarray
        The downstream system (A, B, C, D), driven by ``first``'s output.
    """
    a1, b1, c1, d1 = first
    a2, b2, c2, d2 = second
    n1, n2 = a1.shape[0], a2.shape[0]
    a = np.block([[a1, np.zeros((n1, n2))], [b2 @ c1, a2]])
    b = np.vstack([b1, b2 @ d1])
    return a, b, np.hstack([d2 @ c1, c2]), d2 @ d1


def append(first, second):
    """``first`` and ``second`` side by side: inputs, outputs and states stacked (block
    diagonal).

    Parameters
    ----------
    first : tuple of np.ndarray
        The first system (A, B, C, D): the upper-left blocks.
    second : tuple of np.ndarray
        The second system (A, B, C, D): the lower-right blocks.
    """
    a1, b1, c1, d1 = first
    a2, b2, c2, d2 = second
    return (_block_diag(a1, a2), _block_diag(b1, b2), _block_diag(c1, c2), _block_diag(d1, d2))


def _block_diag(m1, m2):
    m1, m2 = np.atleast_2d(m1), np.atleast_2d(m2)
    out = np.zeros((m1.shape[0] + m2.shape[0], m1.shape[1] + m2.shape[1]))
    out[:m1.shape[0], :m1.shape[1]] = m1
    out[m1.shape[0]:, m1.shape[1]:] = m2
    return out


def gain(k: np.ndarray):
    """A static gain y = K u as a state-space model with no state.

    Parameters
    ----------
    k : np.ndarray
        The gain matrix K (outputs, inputs), or a scalar, output units per input unit.
    """
    k = np.atleast_2d(np.asarray(k, dtype=float))
    return np.zeros((0, 0)), np.zeros((0, k.shape[1])), np.zeros((k.shape[0], 0)), k


def feedback(plant, controller, n_ref: int):
    """Close u = controller([r; z]) around z = plant(u): ``controller``'s first ``n_ref`` inputs
    are the references r, the rest the plant's outputs z; the plant must not feed through.
    Returns (A, B) of the closed loop on the state [plant, controller] with input r; outputs
    are the caller's rows on that state.

    Parameters
    ----------
    plant : tuple of np.ndarray
        The discrete plant (A, B, C, D) from u to the measured outputs z; D must be zero (refused
        otherwise).
    controller : tuple of np.ndarray
        The discrete controller (A, B, C, D) from [r; z] to u.
    n_ref : int
        The number of reference inputs r (the first inputs of ``controller``), >= 0.
    """
    ap, bp, cp, dp = plant
    ak, bk, ck, dk = controller
    if np.any(dp != 0.0):
        raise ParameterError("plant D", dp.tolist(),
                             "is invalid: the measured outputs must not feed through")
    bkr, bkz = bk[:, :n_ref], bk[:, n_ref:]
    dkr, dkz = dk[:, :n_ref], dk[:, n_ref:]
    a = np.block([[ap + bp @ dkz @ cp, bp @ ck], [bkz @ cp, ak]])
    b = np.vstack([bp @ dkr, bkr])
    return a, b


def frequency_response(a, b, c, d, freq_hz, period_s: float) -> np.ndarray:
    """H(e^{j 2 pi f T}) of a SISO discrete state-space model.

    Parameters
    ----------
    a : np.ndarray
        The discrete state matrix A (n, n) (n may be 0), per step.
    b : np.ndarray
        The input matrix B (n, 1).
    c : np.ndarray
        The output matrix C (1, n).
    d : np.ndarray
        The feedthrough D (1, 1).
    freq_hz : float or array_like
        The frequencies, Hz.
    period_s : float
        The sampling period T, s.
    """
    a, b, c, d = (np.atleast_2d(v) for v in (a, b, c, d))
    n = a.shape[0]
    z = np.exp(2j * np.pi * np.atleast_1d(np.asarray(freq_hz, float)) * period_s)
    if n == 0:
        return np.full(z.shape, complex(d[0, 0]))
    return np.array([(c @ np.linalg.solve(zi * np.eye(n) - a, b) + d)[0, 0] for zi in z])
