"""The model's random streams: one numpy generator per (seed, stream, frame).

Every random number of a run is a draw of :func:`frame_rng` ``(seed, stream, frame)``, numpy's
PCG64 seeded by ``SeedSequence([seed, stream, frame])`` (the streams: ``sensor.noise``'s
series noise, 20; converter k's internal noise, 10 + k). A frame's numbers therefore do not
depend on which frames were simulated before it, and the continuous and the frame front end
see the same ones.

:func:`frame_normals` gives a frame's standard normal draws, the same numbers as
``frame_rng(...).standard_normal``, without building a generator per frame: building one
(``SeedSequence``, ``PCG64``, ``Generator``) costs more than converting the frame's codes,
and the loop draws two to three times a frame. Instead:

* the four words numpy's ``SeedSequence`` derives from the entropy are computed by
  :func:`_seed_words` (numpy's hash, written out, compiled), and PCG64's seeding from them is
  three lines of 128-bit integer arithmetic (:func:`_key_of_words`, read by
  :func:`pcg64_state`);
* PCG64's words are generated sixteen states at a time (:func:`_pcg64_words`), and numpy's
  ziggurat turns them into normals (:func:`_ziggurat`), at a third of numpy's time per draw.

``tests/test_streams.py`` checks the state against numpy on thousands of entropy triples and
the draws bit for bit; numpy keeps ``SeedSequence``, PCG64's streams and ``standard_normal``
stable across versions (NEP 19), so they stay the same numbers.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
# numpy's ziggurat tables (ziggurat_constants.h), which numpy does not export; numba carries
# them for its own port (a private module: the tests' bit-for-bit draws would catch a change).
from numba.np.random._constants import (fi_double, ki_double, wi_double, ziggurat_nor_inv_r,
                                        ziggurat_nor_r)

#: Words of numpy's SeedSequence pool and of PCG64's seed (numpy/random/bit_generator.pyx).
_POOL = 4
_INIT_A, _MULT_A = 0x43B0D7E5, 0x931E8875
_INIT_B, _MULT_B = 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715
#: PCG64's 128-bit LCG multiplier (O'Neill, PCG_DEFAULT_MULTIPLIER_128).
_PCG_MULT = 0x2360ED051FC65DA44385DF649FCCF645
_M128 = (1 << 128) - 1
#: The compiled path takes entropy words below 2^63 (int64); larger ones go through numpy.
_FAST_LIMIT = 1 << 63


def frame_rng(seed: int, stream: int, frame_index: int) -> np.random.Generator:
    """A new generator for one frame of one random stream: the definition of its numbers.

    Parameters
    ----------
    seed : int
        The run's seed, >= 0 (a larger int than int64 is accepted too).
    stream : int
        The random stream's number (series noise 20, converter k's internal noise 10 + k).
    frame_index : int
        The frame's index from the run's start (a negative one counts as frame 0).
    """
    # numpy's default_rng(list), spelled out: the same generator, 14 of 50 us cheaper
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(
        [int(seed), int(stream), int(max(frame_index, 0))])))


@numba.njit(cache=True)
def _hashmix(value, hash_const, mult):
    """numpy's ``hashmix``: (the hashed value, the next hash constant)."""
    value = (value ^ hash_const) & 0xFFFFFFFF
    hash_const = (hash_const * mult) & 0xFFFFFFFF
    value = (value * hash_const) & 0xFFFFFFFF
    return value ^ (value >> 16), hash_const


@numba.njit(cache=True)
def _seed_words(entropy):
    """``SeedSequence(entropy).generate_state(8, np.uint32)`` for a tuple of non-negative
    int64 (no spawn key): each value split into 32-bit words, lowest first (0 is one word),
    mixed into the pool of four (``SeedSequence.mix_entropy``), and eight words hashed out of
    it. The uint32 arithmetic is done in int64 and masked: a product wraps modulo 2^64, which
    keeps its low 32 bits."""
    words = np.empty(2 * len(entropy), np.int64)
    count = 0
    for value in entropy:
        words[count] = value & 0xFFFFFFFF
        count += 1
        value >>= 32
        while value:
            words[count] = value & 0xFFFFFFFF
            count += 1
            value >>= 32
    pool = np.zeros(_POOL, np.int64)
    hash_const = _INIT_A
    for i in range(_POOL):
        pool[i], hash_const = _hashmix(words[i] if i < count else 0, hash_const, _MULT_A)
    for src in range(_POOL):
        for dst in range(_POOL):
            if src != dst:
                hashed, hash_const = _hashmix(pool[src], hash_const, _MULT_A)
                pool[dst] = _mix(pool[dst], hashed)
    for src in range(_POOL, count):
        for dst in range(_POOL):
            hashed, hash_const = _hashmix(words[src], hash_const, _MULT_A)
            pool[dst] = _mix(pool[dst], hashed)
    out = np.empty(2 * _POOL, np.int64)
    hash_const = _INIT_B
    for i in range(2 * _POOL):       # generate_state: the same hash, its own constants
        out[i], hash_const = _hashmix(pool[i % _POOL], hash_const, _MULT_B)
    return out


@numba.njit(cache=True)
def _mix(x, y):
    result = (_MIX_L * x - _MIX_R * y) & 0xFFFFFFFF
    return result ^ (result >> 16)


#: PCG64 and its jump by the lanes' stride: s_(n+16) = A s_n + C, C = K inc (mod 2^128).
_LANES = 16
_JUMP_A = pow(_PCG_MULT, _LANES, 1 << 128)
_JUMP_K = sum(pow(_PCG_MULT, k, 1 << 128) for k in range(_LANES)) & _M128
_M64 = (1 << 64) - 1
_MULT_HI, _MULT_LO = np.uint64(_PCG_MULT >> 64), np.uint64(_PCG_MULT & _M64)
_JUMP_A_HI, _JUMP_A_LO = np.uint64(_JUMP_A >> 64), np.uint64(_JUMP_A & _M64)
#: A's low word in 32-bit halves, for the high word of the lanes' 64 x 64-bit products
_JUMP_A_LO0, _JUMP_A_LO1 = np.uint64(_JUMP_A & 0xFFFFFFFF), np.uint64((_JUMP_A >> 32) & 0xFFFFFFFF)
_JUMP_K_HI, _JUMP_K_LO = np.uint64(_JUMP_K >> 64), np.uint64(_JUMP_K & _M64)
_U0, _U1, _U32 = np.uint64(0), np.uint64(1), np.uint64(32)
_M32 = np.uint64(0xFFFFFFFF)


def frame_normals(seed: int, stream: int, frame_index: int, shape,
                  scale: float = 1.0) -> np.ndarray:
    """``scale * frame_rng(seed, stream, frame_index).standard_normal(shape)``, bit for bit
    (``tests/test_streams.py``), without a generator: PCG64's words from its seeded state
    (:func:`_key`), then numpy's ziggurat over them, scaled in the same pass
    (:func:`key_normals`). Each call owns its buffers, so threads never share a state.

    Parameters
    ----------
    seed : int
        The run's seed, >= 0.
    stream : int
        The random stream's number (series noise 20, converter k's internal noise 10 + k).
    frame_index : int
        The frame's index from the run's start (a negative one counts as frame 0).
    shape : tuple of int
        The shape of the returned array of draws.
    scale : float
        The factor each standard normal draw is multiplied by (the noise's standard deviation, in
        the caller's unit).
    """
    return key_normals(_stream_key(seed, stream, frame_index), math.prod(shape),
                       float(scale)).reshape(shape)


def seed_keys(seed: int, streams, frame_index: int) -> np.ndarray:
    """What a compiled kernel passes to :func:`frame_key` for ``seed``: no rows (the kernel
    seeds each stream itself) while the seed is within the compiled seeding's int64, else the
    keys of ``streams`` for this frame (numpy's ``SeedSequence``).

    Parameters
    ----------
    seed : int
        The run's seed, >= 0.
    streams : sequence of int
        The stream numbers the kernel draws from, one key row each in that order.
    frame_index : int
        The frame's index from the run's start (a negative one counts as frame 0).
    """
    if 0 <= seed < _FAST_LIMIT:
        return NO_KEYS
    return np.stack([_stream_key(seed, s, frame_index) for s in streams])


#: :func:`seed_keys` when the kernels seed the streams themselves.
NO_KEYS = np.empty((0, 6), np.uint64)


@numba.njit(cache=True)
def frame_key(keys, row, seed, stream, frame_index):
    """For compiled callers: the key of ``frame_rng(seed, stream, frame_index)``, i.e.
    ``keys[row]`` if ``keys`` (:func:`seed_keys`) has rows, else seeded here (``seed``
    below 2^63).

    Parameters
    ----------
    keys : numpy.ndarray
        :func:`seed_keys`'s rows, (len(streams), 6) uint64, or :data:`NO_KEYS` (0 rows) when this
        function seeds the stream itself.
    row : int
        The row of ``keys`` of this stream (its position in the ``streams`` given to
        :func:`seed_keys`).
    seed : int
        The run's seed, 0 <= seed < 2^63 when ``keys`` has no rows.
    stream : int
        The random stream's number.
    frame_index : int
        The frame's index from the run's start (a negative one counts as frame 0).
    """
    if keys.shape[0]:
        return keys[row]
    return _key_of_entropy((seed, stream, max(frame_index, 0)))


@numba.njit(cache=True)
def key_normals(key, n, scale):
    """``n`` standard normal draws times ``scale`` of the generator in the state of ``key``
    (:func:`_normals`, with words for the draws and a margin for the ziggurat's
    rejections).

    Parameters
    ----------
    key : numpy.ndarray
        The generator's state: (6,) uint64, [state, inc, C] each as its high and low 64-bit words.
    n : int
        The number of draws, >= 0.
    scale : float
        The factor each standard normal draw is multiplied by.
    """
    return _normals(key, n, scale, n + n // 16 + 64)


def pcg64_state(entropy) -> tuple[int, int]:
    """(state, increment) of ``PCG64(SeedSequence(entropy))`` (a sequence of non-negative
    ints), read off :func:`_key`.

    Parameters
    ----------
    entropy : sequence of int
        The SeedSequence's entropy, non-negative ints (a run's is (seed, stream, frame_index)).
    """
    key = _key(tuple(int(v) for v in entropy)).tolist()
    return key[0] << 64 | key[1], key[2] << 64 | key[3]


def _stream_key(seed: int, stream: int, frame_index: int) -> np.ndarray:
    """:func:`_key` of ``frame_rng(seed, stream, frame_index)``'s generator."""
    return _key((int(seed), int(stream), int(max(frame_index, 0))))


def _key(entropy: tuple) -> np.ndarray:
    """[state, inc, C] of ``PCG64(SeedSequence(entropy))`` (C the lanes' jump), each as its
    high and low 64-bit words; compiled for entropy below 2^63, through numpy's
    ``SeedSequence`` above."""
    if all(0 <= v < _FAST_LIMIT for v in entropy):
        return _key_of_entropy(entropy)
    return _key_of_words(np.random.SeedSequence(entropy).generate_state(8, np.uint32).astype(
        np.int64))


@numba.njit(cache=True)
def _key_of_entropy(entropy):
    return _key_of_words(_seed_words(entropy))


@numba.njit(cache=True)
def _key_of_words(w):
    """The key of the SeedSequence's eight 32-bit words ``w``: seed s and sequence q are its
    two 128-bit halves, then PCG's ``srandom``: inc = 2q + 1, state = (inc + s) M + inc
    (mod 2^128)."""
    u = w.astype(np.uint64)
    s_hi, s_lo = (u[1] << _U32) | u[0], (u[3] << _U32) | u[2]
    q_hi, q_lo = (u[5] << _U32) | u[4], (u[7] << _U32) | u[6]
    inc_hi, inc_lo = (q_hi << _U1) | (q_lo >> np.uint64(63)), (q_lo << _U1) | _U1
    t_hi, t_lo = _lcg(inc_hi, inc_lo, _U0, _U1, s_hi, s_lo)
    state_hi, state_lo = _lcg(t_hi, t_lo, _MULT_HI, _MULT_LO, inc_hi, inc_lo)
    c_hi, c_lo = _lcg(inc_hi, inc_lo, _JUMP_K_HI, _JUMP_K_LO, _U0, _U0)
    return np.array([state_hi, state_lo, inc_hi, inc_lo, c_hi, c_lo], dtype=np.uint64)


@numba.njit(cache=True)
def _normals(key, n, scale, words):
    """``n`` draws of the generator in the state of ``key`` ([state, inc, C], each as high
    and low words), times ``scale``: first ``words`` of its words (a draw takes ~1.02),
    then the ziggurat over them (two passes: measured faster than in L1-sized blocks)."""
    words = max(words, 1)
    out = np.empty(n)
    while True:
        raw = np.empty(words, np.uint64)
        _pcg64_words(key, raw)
        if _ziggurat(raw, out, scale):
            return out
        words *= 2                  # ran out (the rejections' extra words): the same stream


@intrinsic
def _lcg(typingctx, s_hi, s_lo, a_hi, a_lo, c_hi, c_lo):
    """(s a + c) mod 2^128 of 128-bit values given as (high, low) uint64 words: LLVM's i128
    multiply and add (numba has no 128-bit integer)."""
    u64 = types.uint64
    sig = types.UniTuple(u64, 2)(u64, u64, u64, u64, u64, u64)

    def codegen(context, builder, signature, args):
        i128, i64 = ir.IntType(128), ir.IntType(64)

        def join(hi, lo):
            return builder.or_(builder.shl(builder.zext(hi, i128), ir.Constant(i128, 64)),
                               builder.zext(lo, i128))
        s = builder.add(builder.mul(join(*args[0:2]), join(*args[2:4])), join(*args[4:6]))
        return context.make_tuple(builder, signature.return_type, [
            builder.trunc(builder.lshr(s, ir.Constant(i128, 64)), i64), builder.trunc(s, i64)])
    return sig, codegen


@numba.njit(inline="always")
def _xsl_rr(hi, lo):
    """PCG64's output of a state: the halves xor-ed, rotated right by the top six bits."""
    x = hi ^ lo
    rot = hi >> np.uint64(58)
    return (x >> rot) | (x << ((np.uint64(64) - rot) & np.uint64(63)))


@numba.njit(cache=True, boundscheck=False)
def _pcg64_words(key, out):
    """``PCG64.random_raw(len(out))`` from the state s and increment inc of ``key`` (numpy
    steps, then outputs: word i is the output of s_(i+1)). Sixteen lanes take every
    sixteenth state (the jump s -> A s + C), stepped together in a loop over the lanes
    that the compiler vectorises: the 128-bit product in 64-bit words, its high word of
    the low words' product from 32-bit halves (:func:`_mul_hi`), since vector units have
    no 64 x 64 -> 128-bit multiply. ~0.7 ns a word against ~4 ns for numpy's."""
    inc_hi, inc_lo, c_hi, c_lo = key[2], key[3], key[4], key[5]
    a_hi, a_lo = _JUMP_A_HI, _JUMP_A_LO
    hs = np.empty(_LANES, np.uint64)
    ls = np.empty(_LANES, np.uint64)
    h, lo = key[0], key[1]
    for i in range(_LANES):         # s_1 .. s_16, one step at a time
        h, lo = _lcg(h, lo, _MULT_HI, _MULT_LO, inc_hi, inc_lo)
        hs[i], ls[i] = h, lo
    m = out.shape[0]
    full = m // _LANES
    for t in range(full):
        base = t * _LANES
        for i in range(_LANES):
            h, lo = hs[i], ls[i]
            out[base + i] = _xsl_rr(h, lo)
            low = lo * a_lo + c_lo      # (s A + C) mod 2^128, in 64-bit words
            hs[i] = (_mul_hi(lo, _JUMP_A_LO0, _JUMP_A_LO1) + h * a_lo + lo * a_hi + c_hi
                     + np.uint64(low < c_lo))
            ls[i] = low
    for i in range(m - full * _LANES):
        out[full * _LANES + i] = _xsl_rr(hs[i], ls[i])


@numba.njit(inline="always")
def _mul_hi(x, y0, y1):
    """The high 64 bits of the 128-bit product x y, y given as its 32-bit halves y0, y1."""
    x0, x1 = x & _M32, x >> _U32
    p00, p01, p10, p11 = x0 * y0, x0 * y1, x1 * y0, x1 * y1
    mid = (p00 >> _U32) + (p01 & _M32) + (p10 & _M32)
    return p11 + (p01 >> _U32) + (p10 >> _U32) + (mid >> _U32)


_KI = ki_double.astype(np.int64)     # the layers' thresholds, compared as int64 like rabs
_MANTISSA = np.uint64(0x000FFFFFFFFFFFFF)


@numba.njit(inline="always")
def _next_double(word):
    return np.float64(np.int64(word >> np.uint64(11))) * (1.0 / 9007199254740992.0)


@numba.njit(cache=True, boundscheck=False)
def _ziggurat(words, out, scale):
    """numpy's ``random_standard_normal`` (distributions.c) for each element of ``out``,
    times ``scale``, drawing from ``words``; False if they ran out. The common case (~99 %:
    the draw inside its layer's rectangle) is this loop's; the tail and the wedges are
    :func:`_ziggurat_miss`'s."""
    n, m = out.shape[0], words.shape[0]
    pos = k = 0
    while k < n:
        if pos >= m:
            return False
        r = words[pos]
        pos += 1
        idx = np.int64(r & np.uint64(0xFF))
        rabs = np.int64((r >> np.uint64(9)) & _MANTISSA)
        x = np.float64(rabs) * wi_double[idx]
        if (r >> np.uint64(8)) & np.uint64(1):
            x = -x
        if rabs < _KI[idx]:
            out[k] = x * scale
            k += 1
            continue
        accepted, x, pos = _ziggurat_miss(words, pos, idx, rabs, x)
        if pos < 0:
            return False
        if accepted:         # a rejected wedge draws again from the next word
            out[k] = x * scale
            k += 1
    return True


@numba.njit(cache=True)
def _ziggurat_miss(words, pos, idx, rabs, x):
    """After a draw outside its layer's rectangle: (accepted, value, next word), the next
    word -1 if the words ran out. Layer 0 samples the tail beyond r (Marsaglia's method;
    numpy's 1 - U, against log(0)); any other layer accepts x in its wedge, under the
    density."""
    m = words.shape[0]
    if idx == 0:
        while True:
            if pos + 2 > m:
                return False, 0.0, -1
            xx = -ziggurat_nor_inv_r * np.log1p(-_next_double(words[pos]))
            yy = -np.log1p(-_next_double(words[pos + 1]))
            pos += 2
            if yy + yy > xx * xx:
                return True, (-(ziggurat_nor_r + xx) if (rabs >> 8) & 1
                              else ziggurat_nor_r + xx), pos
    if pos >= m:
        return False, 0.0, -1
    return ((fi_double[idx - 1] - fi_double[idx]) * _next_double(words[pos]) + fi_double[idx]
            < np.exp(-0.5 * x * x)), x, pos + 1
