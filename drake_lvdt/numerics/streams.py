"""The model's random streams: one numpy generator per (seed, stream, frame).

Every random number of a run is a draw of :func:`frame_rng` ``(seed, stream, frame)``, numpy's
PCG64 seeded by ``SeedSequence([seed, stream, frame])`` (the streams: ``sensor.noise``'s
series noise, 20; converter k's internal noise, 10 + k). A frame's numbers therefore do not
depend on which frames were simulated before it, and the continuous and the frame front end
see the same ones.

:func:`frame_normals` gives a frame's standard normal draws, the same numbers as
``frame_rng(...).standard_normal``, without building a generator per frame: building one
(``SeedSequence``, ``PCG64``, ``Generator``) costs more than converting the frame's codes,
and the loop builds two to three a frame. Instead each thread holds one generator and sets its
state: the four words numpy's ``SeedSequence`` derives from the entropy are computed by
:func:`_seed_words` (numpy's hash, written out, compiled), and PCG64's seeding from them is
three lines of 128-bit integer arithmetic (:func:`pcg64_state`). ``tests/test_streams.py``
checks both against numpy on thousands of entropy triples; numpy keeps ``SeedSequence`` and
PCG64's streams stable across versions (NEP 19), so they stay the same numbers.
"""

from __future__ import annotations

import math
import threading

import numba
import numpy as np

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
    """A new generator for one frame of one random stream: the definition of its numbers."""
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


def pcg64_state(entropy) -> tuple[int, int]:
    """(state, increment) of ``PCG64(SeedSequence(entropy))`` (a sequence of non-negative
    ints): seed s and sequence q from the SeedSequence's four 64-bit words, then PCG's
    ``srandom``: inc = 2q + 1, state = ((0 * M + inc) + s) * M + inc (mod 2^128)."""
    if all(0 <= v < _FAST_LIMIT for v in entropy):
        w = _seed_words(tuple(entropy)).tolist()
    else:
        w = np.random.SeedSequence(entropy).generate_state(8, np.uint32).tolist()
    seed = (w[1] << 32 | w[0]) << 64 | (w[3] << 32 | w[2])
    inc = ((w[5] << 32 | w[4]) << 64 | (w[7] << 32 | w[6])) << 1 | 1
    inc &= _M128
    return ((inc + seed) * _PCG_MULT + inc) & _M128, inc


_THREAD = threading.local()
#: From this many draws on, the compiled ziggurat is the cheaper (docs/performance.md).
_COMPILED_FROM = 2000


def _reseeded(seed: int, stream: int, frame_index: int) -> np.random.Generator:
    """This thread's generator, in the state ``frame_rng(seed, stream, frame_index)`` starts
    in (one per thread: two threads never share a state)."""
    gen = getattr(_THREAD, "generator", None)
    if gen is None:
        gen = _THREAD.generator = np.random.Generator(np.random.PCG64(0))
    state, inc = pcg64_state((int(seed), int(stream), int(max(frame_index, 0))))
    gen.bit_generator.state = {"bit_generator": "PCG64", "state": {"state": state, "inc": inc},
                               "has_uint32": 0, "uinteger": 0}
    return gen


def frame_normals(seed: int, stream: int, frame_index: int, shape,
                  scale: float = 1.0) -> np.ndarray:
    """``scale * frame_rng(seed, stream, frame_index).standard_normal(shape)``, bit for bit,
    from this thread's reseeded generator; many draws (a frame's 40,000 of series noise) by
    numba's port of numpy's ziggurat on the same bit generator, which takes half numpy's time
    per draw but some microseconds more per call, and scaled in the same pass
    (``tests/test_streams.py`` compares them)."""
    n = math.prod(shape)
    gen = _reseeded(seed, stream, frame_index)
    if n < _COMPILED_FROM:
        z = gen.standard_normal(n).reshape(shape)
        return z if scale == 1.0 else scale * z
    return _standard_normals(gen, n, float(scale)).reshape(shape)


@numba.njit(cache=True)
def _standard_normals(rng, n, scale):
    z = rng.standard_normal(n)
    if scale != 1.0:
        for i in range(n):
            z[i] = scale * z[i]
    return z
