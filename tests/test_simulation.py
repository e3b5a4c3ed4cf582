"""The lockstep engine: turn order, capture timing, goal, timeout, observations and invalid moves."""

from __future__ import annotations

import textwrap
from dataclasses import replace

import numba
import numpy as np
import pytest

from hexplan import PredatorModel, Problem
from hexplan.arena import load_arena
from hexplan.assemble import make_problem
from hexplan.simulation import EpisodeOver, InvalidMove, LockstepWorld
from hexplan_plugins.predators import reactive

# A predator for exact turn-order checks: it walks east (neighbour 3) one cell per sub-step.


@numba.njit(cache=True)
def _east_spawn(w, params, prey, rng, state):
    state[0] = int(params[0])
    state[1] = int(params[0])


@numba.njit(cache=True)
def _east_step(w, params, state, prey, rng):
    nxt = w.neighbours[state[0], 3]
    if nxt < 0:
        return 0
    state[0] = nxt
    state[1] = nxt
    return 1


@numba.njit(cache=True)
def _east_moves(params, rng):
    return int(params[1])


def east_walker(problem: Problem, spawn_cell: int, speed: int) -> Problem:
    model = PredatorModel("east", np.array([spawn_cell, speed], dtype=np.float64), 2, _east_spawn, _east_step, _east_moves)
    return replace(problem, predator=model)


def arena_file(tmp_path, body: str, name: str = "arena.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(body))
    return path


@pytest.fixture
def open_field(tmp_path):
    """Radius 3, no obstacles, same-cell capture."""
    return load_arena(arena_file(tmp_path, """
        name: open3
        layout: {radius: 3}
        capture: {rule: same-cell}
        predator: {speed: 1.0, randomness: 0.0}
    """))


def cell(problem, x, y):
    return problem.world.grid.id_of(x, y)


def test_prey_moving_into_the_predator_is_caught_before_the_predator_moves(open_field):
    problem = make_problem(open_field)
    # the walker starts one cell east of the start; had it moved first, the prey would land on an empty cell
    world = LockstepWorld(east_walker(problem, cell(problem, -4, 0), 1))
    obs = world.reset(np.random.default_rng(0))
    assert not obs.done and obs.prey == problem.world.start == cell(problem, -6, 0)
    obs = world.step(cell(problem, -4, 0))
    assert obs.done and obs.outcome == "capture" and obs.step == 1
    assert obs.truth == obs.prey == cell(problem, -4, 0)


def test_capture_is_checked_after_every_predator_sub_step(open_field):
    problem = make_problem(open_field)
    middle = cell(problem, 0, 0)
    world = LockstepWorld(east_walker(problem, cell(problem, -4, 0), 3))
    world.reset(np.random.default_rng(0))
    world.prey = middle  # by hand: the walker passes through the prey's cell at its 2nd of 3 sub-steps
    obs = world.step(middle)
    # checked only at the end, the walker would stand one cell east of the prey and the episode go on
    assert obs.outcome == "capture" and obs.truth == middle


def test_goal_ends_the_episode_before_capture(open_field):
    problem = make_problem(open_field)
    goal = problem.world.goal
    world = LockstepWorld(east_walker(problem, goal, 0))  # a predator sitting on the goal
    obs = world.reset(np.random.default_rng(0))
    for c in problem.world.path(obs.prey, goal)[1:]:
        assert not obs.done
        obs = world.step(c)
    assert obs.outcome == "goal" and obs.prey == goal


def test_spawn_within_reach_is_a_capture_at_step_zero(open_field):
    problem = make_problem(open_field)
    world = LockstepWorld(east_walker(problem, problem.world.start, 0))
    obs = world.reset(np.random.default_rng(0))
    assert obs.done and obs.outcome == "capture" and obs.step == 0


def test_timeout_at_the_step_limit_is_not_survival(tmp_path):
    arena = load_arena(arena_file(tmp_path, """
        name: limit
        layout: {radius: 3}
        capture: {rule: same-cell}
        episode: {max_steps: 4}
    """))
    problem = make_problem(arena)
    world = LockstepWorld(east_walker(problem, problem.world.goal, 1))  # the goal corner: it cannot walk east
    obs = world.reset(np.random.default_rng(0))
    for k in range(1, 5):
        assert not obs.done
        obs = world.step(obs.prey)  # the prey stays
        assert obs.step == k
    assert obs.done and obs.outcome == "timeout"
    with pytest.raises(EpisodeOver):
        world.step(obs.prey)


def test_invalid_moves_are_clear_errors(tmp_path):
    arena = load_arena(arena_file(tmp_path, """
        name: walls
        layout: {radius: 3}
        obstacles: [4]
    """))
    problem = make_problem(arena)
    world = LockstepWorld(problem)
    obs = world.reset(np.random.default_rng(1))
    far = problem.world.goal
    with pytest.raises(InvalidMove, match=r"from cell 0 to cell 36.*legal"):
        world.step(far)
    blocked = [int(c) for c in problem.world.grid.neighbours[obs.prey] if c >= 0 and not problem.world.free[c]]
    for c in blocked:
        with pytest.raises(InvalidMove):
            world.step(c)
    assert world.steps == 0 and world.prey == obs.prey  # nothing moved
    with pytest.raises(EpisodeOver):
        LockstepWorld(problem).step(0)


def test_observations_show_the_predator_only_with_line_of_sight(tmp_path):
    arena = load_arena(arena_file(tmp_path, """
        name: cluttered
        layout: {radius: 5}
        obstacles: [20, 21, 30, 31, 32, 45, 46, 58, 59, 60, 70]
        predator: {speed: 1.0, randomness: 0.2}
    """))
    problem = make_problem(arena)
    world = LockstepWorld(problem)
    rng = np.random.default_rng(7)
    seen = unseen = 0
    for _ in range(30):
        obs = world.reset(rng)
        while not obs.done:
            assert obs.truth == world.predator
            if problem.world.visible[obs.prey, obs.truth]:
                assert obs.predator == obs.truth
                seen += 1
            else:
                assert obs.predator == -1
                unseen += 1
            moves = world.legal_moves()
            obs = world.step(int(moves[rng.integers(len(moves))]))
    assert seen > 0 and unseen > 0


def test_same_generator_seed_same_episode(tmp_path):
    arena = load_arena(arena_file(tmp_path, """
        name: rep
        layout: {radius: 5}
        obstacles: [20, 21, 30, 31, 32]
        predator: {speed: 0.7, randomness: 0.3}
    """))
    problem = make_problem(arena)

    def play(seed):
        world = LockstepWorld(problem)
        rng = np.random.default_rng(seed)
        obs = world.reset(rng)
        trace = [(obs.prey, obs.truth)]
        while not obs.done:
            moves = world.legal_moves()
            obs = world.step(int(moves[rng.integers(len(moves))]))
            trace.append((obs.prey, obs.truth, obs.outcome))
        return trace

    assert play(11) == play(11)
    assert play(11) != play(12)


def test_predator_takes_speed_sub_steps_per_prey_step(open_field):
    problem = make_problem(open_field)
    world = LockstepWorld(east_walker(problem, cell(problem, -3, -3), 2))
    obs = world.reset(np.random.default_rng(0))
    before = problem.world.grid.coordinates[obs.truth].copy()
    obs = world.step(obs.prey)
    after = problem.world.grid.coordinates[obs.truth]
    assert tuple(after - before) == (4, 0)  # two cells east


def test_engine_uses_the_reactive_kernels_as_the_problem_builds_them(open_field):
    problem = make_problem(open_field)
    assert problem.predator.step is reactive.substep_step and problem.predator.moves is reactive.substep_moves
