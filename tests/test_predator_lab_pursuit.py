"""``predator.pursue_after_random_turn``: the lab's C++ ends a random turn with the pursuit update too
(issue 19, item 8); the presets keep lab-2022.md's reading, which skips it."""

from __future__ import annotations

import numpy as np
import pytest

from hexplan.arena import load_arena
from hexplan.assemble import make_problem
from hexplan.rng import stream
from hexplan_plugins.predators.reactive import BEHAVIOUR, CELL, DESTINATION, PURSUING


def _after_random_turns(tmp_path, pursue: bool) -> list[tuple[int, int]]:
    path = tmp_path / "a.yaml"
    path.write_text("rules: cellworld-2022\nlayout: {radius: 4}\npredator: {randomness: 1.0}\n")
    problem = make_problem(load_arena(path, [("predator.pursue_after_random_turn", pursue)]))
    m, w = problem.predator, problem.world.arrays()
    rng = stream(np.random.default_rng(3))
    out = []
    for prey in (0, 5, 20):
        state = np.zeros(m.state_size, dtype=np.int32)
        m.place(w, m.params, np.int64(30), prey, rng, state)
        state[DESTINATION], state[BEHAVIOUR] = 30, 0  # wandering, heading nowhere new
        for _ in range(m.moves(m.params, rng)):  # randomness 1: every turn is one random move
            m.step(w, m.params, state, prey, rng)
        if w.visible[state[CELL], prey]:
            out.append((int(state[DESTINATION]) == prey, int(state[BEHAVIOUR]) == PURSUING))
    return out


@pytest.mark.parametrize("pursue", [False, True])
def test_a_random_turn_ends_with_the_pursuit_update_only_when_asked(tmp_path, pursue):
    seen = _after_random_turns(tmp_path, pursue)
    assert seen, "the prey was never in sight after the turn: the test checks nothing"
    assert all(pair == (pursue, pursue) for pair in seen), seen


def test_the_presets_keep_the_reading_of_lab_2022(tmp_path):
    path = tmp_path / "a.yaml"
    path.write_text("rules: cellworld-2022\n")
    assert load_arena(path).predator.pursue_after_random_turn is False
