"""The ``reactive`` predator's exact one-turn distribution (``PredatorModel.transition``): its rows against
20,000 draws of the kernels, its row cache, its reach, and None for models whose kernels are not its own."""

from __future__ import annotations

import dataclasses

import numba
import numpy as np
import pytest
from hexplan_plugins.predators import reactive
from test_small_arena_support import RULES, problem_for

from hexplan import Transition
from hexplan.arena.presets import LEGACY_CELLWORLD
from hexplan.rules import capture_args, capture_mask, captured


def transition_of(problem):
    model = problem.predator
    return model.transition(model, problem.world.arrays(), capture_args(problem.capture))


@numba.njit(cache=True)
def draw_turns(w, params, cell, prey, code, radius, los, rng, ends, state):
    """``ends[m]``: where the m-th turn from a state placed at ``cell`` ends, by the kernels (-1: a capture)."""
    for m in range(ends.shape[0]):
        if captured(w, prey, cell, code, radius, los):
            ends[m] = -1
            continue
        k = reactive.moves(params, rng)
        out = cell
        if k > 0:
            reactive.place(w, params, cell, prey, rng, state)
        for _ in range(k):
            reactive.step(w, params, state, prey, rng)
            out = state[0]
            if captured(w, prey, out, code, radius, los):
                out = -1
                break
        ends[m] = out


# the turn form (issue 9): the lab's 2022 rules, today's cellworld-2022 rules, and mixed forms
TURN_RULES = [
    ("rules=cellworld-2022", *LEGACY_CELLWORLD),
    ("rules=cellworld-2022", "predator.speed=1.5"),  # fast_10_randomness
    ("rules=cellworld-2022", "predator.exploration_speed=0.17", "predator.pursuit_speed=0.35",
     "predator.randomness=0"),  # slow_0_randomness
    ("predator.speed=1.5", "predator.randomness=0.3", "predator.randomness_per=turn"),  # re-targets each sub-step
    ("predator.exploration_speed=0.6", "predator.pursuit_speed=2", "predator.randomness=0.2",
     "predator.targeting=turn", "predator.own_cell=included"),  # random sub-steps, fixed destination
]


@pytest.mark.parametrize("rules", RULES + TURN_RULES)
def test_the_exact_turn_is_what_the_kernels_sample(tmp_path, rules):
    problem = problem_for(tmp_path, *rules)
    t = transition_of(problem)
    assert isinstance(t, Transition)
    w, m = problem.world.arrays(), problem.predator
    code, radius, los = capture_args(problem.capture)
    rng = np.random.default_rng(11)
    draws = 20_000
    stream = np.array([12345, 678910], dtype=np.uint64)
    pursued = 0
    for prey in rng.choice(t.cells, 3, replace=False):
        for cell in rng.choice(t.cells, 8, replace=False):
            ends = np.zeros(draws, dtype=np.int32)
            draw_turns(w, m.params, int(cell), int(prey), code, radius, los, stream, ends,
                       np.zeros(m.state_size, dtype=np.int32))
            kept = ends[ends >= 0]
            sampled = np.bincount(kept, minlength=t.size) / draws
            exact = t.row(int(cell), int(prey))
            # total variation between the exact turn and 20,000 draws of the kernels (sampling error ~0.01)
            assert 0.5 * np.abs(sampled - exact).sum() < 0.03, (rules, int(cell), int(prey))
            # every end cell the kernels reach has exact probability, and captures lose the same mass
            assert np.all(exact[kept] > 0)
            assert exact.sum() == pytest.approx(kept.size / draws, abs=0.015)
            pursued += bool(w.visible[cell, prey])
    assert pursued > 0  # some rows were pursuits, not only wandering


@pytest.mark.parametrize("rules", RULES + TURN_RULES[1:2])
def test_cached_prey_free_rows_equal_the_rows_with_the_prey(tmp_path, rules):
    problem = problem_for(tmp_path, *rules)
    t = transition_of(problem)
    rng = np.random.default_rng(3)
    everywhere = np.ones(t.size, dtype=np.bool_)
    for prey in rng.choice(t.cells, 10, replace=False):
        belief = np.zeros(t.size)
        belief[t.cells] = rng.random(len(t.cells))
        belief /= belief.sum()
        affected = t.affected(int(prey))
        assert not affected.all()  # the cache is used at all
        cached = t.turn_with(belief, int(prey), affected).copy()
        direct = t.turn_with(belief, int(prey), everywhere).copy()
        np.testing.assert_allclose(cached, direct, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(t.turn(belief, int(prey)), cached)
        # a turn moves mass, it never makes any; what it loses is the captures within reach
        caught = capture_mask(t.w, int(prey), *t.capture)
        assert cached.sum() <= 1.0 + 1e-12
        if not affected[t.cells][belief[t.cells] > 0].any():
            assert cached.sum() == pytest.approx(1.0)
        assert cached[~problem.world.free].sum() == 0
        assert cached[caught].sum() == 0  # every move is checked for a capture


def test_turn_returns_a_new_array(tmp_path):
    t = transition_of(problem_for(tmp_path))
    belief = np.zeros(t.size)
    belief[t.cells] = 1.0 / len(t.cells)
    first = t.turn(belief, int(t.cells[0]))
    kept = first.copy()
    t.turn(belief, int(t.cells[-1]))
    np.testing.assert_array_equal(first, kept)


def test_rows_out_of_reach_of_the_prey_keep_all_their_mass(tmp_path):
    problem = problem_for(tmp_path, "predator.speed=1.5", "predator.randomness=0.2")
    t = transition_of(problem)
    assert t.reach == 2
    for c in t.cells:
        row = t.row(int(c), -1)
        assert row.sum() == pytest.approx(1.0)
        assert np.all(problem.world.distance[c, np.flatnonzero(row)] <= t.reach)


@pytest.mark.parametrize("speed, reach", [(0.4, 1), (1.0, 1), (2.0, 2), (2.5, 3)])
def test_reach_is_the_most_sub_steps_of_a_turn(tmp_path, speed, reach):
    assert transition_of(problem_for(tmp_path, f"predator.speed={speed}")).reach == reach


def test_a_model_with_other_kernels_has_no_exact_turn(tmp_path):
    problem = problem_for(tmp_path)
    w, cap = problem.world.arrays(), capture_args(problem.capture)

    @numba.njit
    def lazy_step(w, params, state, prey, rng):
        return 0

    for field in ("step", "moves", "place"):
        other = dataclasses.replace(problem.predator, **{field: lazy_step})
        assert other.transition is reactive.transition  # carried over by replace...
        assert other.transition(other, w, cap) is None  # ...but it does not describe these kernels
