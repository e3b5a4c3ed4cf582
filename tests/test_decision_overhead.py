"""The shortcuts that cut a decision's fixed cost (issue 14, "Per-decision overhead") draw exactly what
the slower code they replace drew: same words, same Generator state afterwards."""

from __future__ import annotations

import numpy as np

from hexplan.rng import _SPAN, bounded_words, stream


def test_stream_draws_what_generator_integers_draws():
    for seed in range(2000):
        fast, slow = np.random.default_rng(seed), np.random.default_rng(seed)
        fast.random(seed % 3)
        slow.random(seed % 3)
        words = stream(fast)
        assert words.dtype == np.uint64
        assert words.tolist() == slow.integers(1, 2**63, size=2, dtype=np.uint64).tolist()
        assert fast.random() == slow.random()  # the generators are left in the same state


def test_stream_of_another_bit_generator_takes_the_generators_own_draws():
    fast, slow = np.random.Generator(np.random.MT19937(3)), np.random.Generator(np.random.MT19937(3))
    assert stream(fast).tolist() == slow.integers(1, 2**63, size=2, dtype=np.uint64).tolist()


def test_a_rejected_word_is_drawn_again_as_numpy_does():
    # x = 0 gives the low word 0 (below numpy's threshold, 2): numpy's Lemire bounding draws again
    drawn = []

    def more():
        drawn.append(7)
        return 7

    assert bounded_words([0, 5], more) == [1 + (5 * _SPAN >> 64), 1 + (7 * _SPAN >> 64)]
    assert drawn == [7]
    assert bounded_words([3, 5], more) == [1 + (3 * _SPAN >> 64), 1 + (5 * _SPAN >> 64)]
    assert drawn == [7]  # no rejection, no draw


def test_kernel_draws_from_a_generator_are_its_integers_draws():
    import numba

    from hexplan.rng import generator_below, generator_source

    @numba.njit
    def draw(source, count, out):
        for i in range(out.shape[0]):
            out[i] = generator_below(source, count)

    pick = np.random.default_rng(0)
    for k in range(300):
        count = int(pick.integers(1, 1_000_001)) if k % 3 else int(pick.integers(1, 20))
        n = int(pick.integers(0, 50))
        fast, slow = np.random.default_rng(k), np.random.default_rng(k)
        if k % 2:  # an odd number of 32-bit draws leaves half a word in the bit generator's buffer
            fast.integers(0, 7, size=1)
            slow.integers(0, 7, size=1)
        out = np.zeros(n, np.int64)
        draw(generator_source(fast), count, out)
        assert out.tolist() == slow.integers(0, count, size=n).tolist()
        assert fast.integers(0, 1000, size=3).tolist() == slow.integers(0, 1000, size=3).tolist()
        assert fast.random() == slow.random()


def test_seed_stream_writes_what_stream_draws():
    from hexplan.rng import generator_source, seed_stream

    out = np.zeros(2, np.uint64)
    for seed in range(500):
        fast, slow = np.random.default_rng(seed), np.random.default_rng(seed)
        fast.integers(0, 7, size=seed % 2)
        slow.integers(0, 7, size=seed % 2)
        assert seed_stream(generator_source(fast), out).tolist() == stream(slow).tolist()
        assert fast.integers(0, 1000, size=3).tolist() == slow.integers(0, 1000, size=3).tolist()
    mt = np.random.Generator(np.random.MT19937(5))
    assert seed_stream(generator_source(mt), out).tolist() == stream(np.random.Generator(np.random.MT19937(5))).tolist()
