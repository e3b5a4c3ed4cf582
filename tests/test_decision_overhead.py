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


def _old_choice(world, params, prey, targets, n, q, carried):
    """TLPPO's root choice as it was written in Python before the kernel ``choose`` (the reference)."""
    import math

    prior = params.prior
    visits = [max(v - prior, 0) for v in n]
    most = max(visits, default=0)
    if most == 0:
        return -1
    floor = min(params.min_visits or max(1, math.ceil(most * params.min_share)), most)
    eligible = [v >= floor for v in visits]
    order = range(len(targets))
    if params.choose == "visits":
        best = min(order, key=lambda i: (-visits[i], -q[i]))
    else:
        best = max((i for i in order if eligible[i]), key=q.__getitem__)
    if params.detour_margin > 0:
        tried, d, goal, hop = [v > 0 for v in visits], world.distance, world.goal, world.next_hop
        if params.shortest_path_arm:
            arm = [i for i in order if tried[i] and targets[i] == goal]
            if arm and not (targets[best] != prey and hop[prey, targets[best]] == hop[prey, goal]):
                best = best if q[best] > q[arm[0]] + params.detour_margin else arm[0]
        else:
            via = [int(d[prey, t]) + int(d[t, goal]) for t in targets]
            on_path = [tried[i] and targets[i] != prey and via[i] == int(d[prey, goal]) for i in order]
            if any(on_path) and not on_path[best]:
                default = max((i for i in order if on_path[i]), key=q.__getitem__)
                best = best if q[best] > q[default] + params.detour_margin else default
    if carried is not None and params.commit > 0:
        same = targets.index(carried)
        if eligible[same] and q[same] >= q[best] - params.commit:
            best = same
    return best


def test_the_choice_kernel_decides_as_the_python_rules_did():
    from hexplan.agent import Session
    from hexplan.components import Budget
    from hexplan.shipped import shipped_arena
    from hexplan_plugins.planners.tlppo import TlppoParams

    with Session(shipped_arena("cluttered"), "tlppo", Budget(branches=1)) as session:
        planner, w = session.planner, session.planner.world
        free = [int(c) for c in w.free_cells]
        rng = np.random.default_rng(0)
        for k in range(3000):
            params = TlppoParams(choose=["value", "visits"][k % 2], min_visits=[None, 2][k % 3 == 0], prior=int(rng.integers(0, 4)),
                                 detour_margin=[0.0, 1.0][k % 5 != 0], shortest_path_arm=bool(k % 4), commit=[0.0, 0.5][k % 7 == 0])
            prey = free[int(rng.integers(len(free)))]
            m = int(rng.integers(1, 8))
            targets = [free[int(i)] for i in rng.integers(len(free), size=m)]
            if rng.random() < 0.5:
                targets[int(rng.integers(m))] = int(w.goal)
            if rng.random() < 0.3:
                targets[int(rng.integers(m))] = prey
            n = (params.prior + rng.integers(0, 5, size=m) * (rng.random(m) < 0.8)).tolist()
            q = np.round(rng.normal(0, 2, size=m), 0).tolist()  # ties on purpose
            carried = targets[int(rng.integers(m))] if rng.random() < 0.5 else None
            got = planner.kernels.choose(np.zeros(1, np.int64), np.array([m], np.int32), np.array(targets, np.int32),
                                         np.array(n, np.int64), np.array(q), np.asarray(w.next_hop), np.asarray(w.distance),
                                         prey, int(w.goal), params.prior, int(params.min_visits or 0), float(params.min_share),
                                         params.choose == "visits", float(params.detour_margin), params.shortest_path_arm,
                                         -1 if carried is None else carried, float(params.commit),
                                         0, 1.0, np.zeros(m), np.zeros((3, m)), 0)
            assert got == _old_choice(w, params, prey, targets, n, q, carried), (k, params, prey, targets, n, q, carried)
