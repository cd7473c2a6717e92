"""The random streams (``numerics.streams``): the seeding, the words and the draws against
numpy's own ``SeedSequence``, ``PCG64`` and ``standard_normal``, the independent expectation
of every draw."""

import threading

import numpy as np
import pytest

from drake_lvdt.numerics.streams import (_normals, _pcg64_words, _stream_key, frame_normals,
                                         frame_rng, pcg64_state)

# Entropy at the edges of the compiled path: one 32-bit word, two words, the int64 limit of
# the compiled path and just past it (numpy's path), a value beyond 2^64, and lengths other
# than the streams' three.
EDGES = [(0, 0, 0), (0, 10, 5), (2**32 - 1, 11, 2**31), (2**32, 2**32 + 1, 1),
         (2**40 + 7, 3, 9), (2**63 - 1, 20, 7), (2**63, 1, 2), (2**70 + 5, 10, 3), (5,),
         (1, 2, 3, 4, 5, 6), (0, 2**62 + 3, 1, 2**33, 4)]


def _numpy_state(entropy):
    state = np.random.PCG64(np.random.SeedSequence(list(entropy))).state["state"]
    return state["state"], state["inc"]


@pytest.mark.parametrize("entropy", EDGES)
def test_pcg64_state_is_numpys_at_the_edges(entropy):
    assert pcg64_state(entropy) == _numpy_state(entropy)


def test_pcg64_state_is_numpys_for_random_entropy():
    rng = np.random.default_rng(2026)
    triples = [tuple(int(v) for v in row) for row in np.concatenate(
        [rng.integers(0, 2**31, size=(1000, 3)), rng.integers(0, 2**62, size=(1000, 3))])]
    bad = [e for e in triples if pcg64_state(e) != _numpy_state(e)]
    assert not bad, f"{len(bad)} of {len(triples)} differ, e.g. {bad[:3]}"


@pytest.mark.parametrize("key, n", [((0, 20, 5), 4), ((0, 20, 5), 15), ((0, 20, 5), 16),
                                    ((0, 20, 5), 17), ((1, 20, 3), 1001), ((1, 20, 3), 1002),
                                    ((1, 20, 3), 1003), ((1, 20, 3), 1007),
                                    ((2**63 + 1, 10, 4), 4096)])
def test_generated_words_are_pcg64s(key, n):
    """The sixteen lanes' words against numpy's ``random_raw`` of the same generator: shorter
    than the lanes, one group and one more, long runs with remainders 9, 10, 11, 15 and 0
    after the groups of sixteen, and numpy's seeding above 2^63."""
    words = np.empty(n, np.uint64)
    _pcg64_words(_stream_key(*key), words)
    np.testing.assert_array_equal(words, frame_rng(*key).bit_generator.random_raw(n))


@pytest.mark.parametrize("key, shape", [((0, 20, 5), (2, 20000)), ((7, 11, 0), (1200,)),
                                        ((7, 11, 0), (1,)), ((3, 10, -4), (2, 0)),
                                        ((12345, 10, 999), (1, 400000))])
def test_frame_normals_are_numpys_draws_bit_for_bit(key, shape):
    """Against ``standard_normal`` of a new generator of the same (seed, stream, frame);
    400,000 draws reach the ziggurat's tail (|x| > r = 3.654, the rarest branch), which the
    test checks it met. A negative frame is frame 0, as in ``frame_rng``."""
    got = frame_normals(*key, shape)
    expected = frame_rng(*key).standard_normal(shape)
    assert got.shape == expected.shape
    np.testing.assert_array_equal(got, expected)
    if got.size >= 400000:
        assert np.any(np.abs(got) > 3.6541528853610088)


def test_normals_running_out_of_words_go_on_with_the_same_stream():
    """Too few words for the draws (4 for 5,000; the tail and the wedges take extra ones):
    the words are generated again, more of them, and the draws are still numpy's."""
    key = (5, 20, 8)
    got = _normals(_stream_key(*key), 5000, 1.0, 4)
    np.testing.assert_array_equal(got, frame_rng(*key).standard_normal(5000))


def test_frame_normals_in_threads_are_each_frames_own():
    """Two threads drawing alternately many frames each: every frame's draws are those of
    its own new generator, whatever the other thread did."""
    results, errors = {}, []

    def draw(stream):
        try:
            for k in range(200):
                results[stream, k] = frame_normals(1, stream, k, (2500 if k % 2 else 300,))
        except Exception as err:      # pragma: no cover - reported below
            errors.append(err)

    threads = [threading.Thread(target=draw, args=(s,)) for s in (10, 11)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for (stream, k), got in results.items():
        np.testing.assert_array_equal(
            got, frame_rng(1, stream, k).standard_normal(2500 if k % 2 else 300))


@pytest.mark.parametrize("n", [1200, 40000])
def test_scaled_frame_normals_are_numpys_product(n):
    """``scale``: numpy's ``scale * standard_normal``, bit for bit."""
    got = frame_normals(4, 20, 33, (2, n // 2), 0.238)
    np.testing.assert_array_equal(got, 0.238 * frame_rng(4, 20, 33).standard_normal((2, n // 2)))
