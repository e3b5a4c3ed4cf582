"""The predator's turn against the lab's 2022 specification (issue 9): turn statistics of the reactive
kernels under ``randomness_per``, ``targeting``, ``exploration_speed`` / ``pursuit_speed`` and ``own_cell``,
each compared with the value the rules give exactly, within a binomial tolerance."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest
from hexplan_plugins.predators import reactive

from hexplan.arena import load_arena, parse_overrides
from hexplan.arena.presets import LEGACY_CELLWORLD
from hexplan.assemble import make_problem
from hexplan.rng import stream

TURNS = 20_000


def problem_for(tmp_path, *sets):
    """An open radius-6 arena (no obstacles): every cell away from the rim has 6 free neighbours."""
    path = tmp_path / "arena.yaml"
    path.write_text(textwrap.dedent("""
        name: turn
        layout: {radius: 6}
    """))
    return make_problem(load_arena(path, parse_overrides(sets)))


def turn(problem, state, prey, rng):
    """One predator turn as the engine plays it: ``moves()`` sub-steps of ``step``; cells moved."""
    m, w = problem.predator, problem.world.arrays()
    moved = 0
    for _ in range(m.moves(m.params, rng)):
        moved += m.step(w, m.params, state, prey, rng)
    return moved


def within(count: int, n: int, p: float, sigmas: float = 4.5) -> bool:
    """``count`` successes of ``n`` draws agree with probability ``p`` (binomial, ``sigmas`` deviations)."""
    return abs(count / n - p) <= sigmas * math.sqrt(p * (1 - p) / n) + 1e-12


def interior_cell(problem):
    g = problem.world.grid
    return g.id_of(0, 0), g.id_of(8, 0)  # the centre, and a cell 4 hops east of it


def fresh_state(problem, cell, destination):
    state = np.zeros(problem.predator.state_size, dtype=np.int32)
    state[reactive.CELL] = cell
    state[reactive.DESTINATION] = destination
    return state


@pytest.mark.parametrize("per, expected", [("turn", 0.1 + 0.9 * 0.4), ("step", 0.4)])
def test_p_move_at_speed_04_randomness_01(tmp_path, per, expected):
    """randomness_per: turn (the lab's): a random turn (p 0.1) always moves here (6 free neighbours), a
    planned one moves with p 0.4: P(move) = 0.1 + 0.9 * 0.4 = 0.46. Per sub-step, after the speed draw,
    the random move only replaces a hop: P(move) = 0.4."""
    p = problem_for(tmp_path, "predator.speed=0.4", "predator.randomness=0.1", f"predator.randomness_per={per}")
    centre, far = interior_cell(p)
    rng = stream(np.random.default_rng(1))
    moved = 0
    for _ in range(TURNS):
        state = fresh_state(p, centre, far)  # heading east, the prey nowhere: one turn from the centre
        moved += turn(p, state, -1, rng) > 0
    assert within(moved, TURNS, expected), moved / TURNS
    assert not within(moved, TURNS, 0.4 if per == "turn" else 0.46)  # the test tells the two rules apart


def test_the_labs_turn_with_its_own_cell_in_the_pool(tmp_path):
    """cellworld-2022 from a state with no destination, the prey unseen: a random turn (0.1) moves; else a
    destination uniform over the free cells it sees, its own included (idling), and a hop with p 0.4:
    P(move) = 0.1 + 0.9 * 0.4 * (1 - 1 / |visible|)."""
    p = problem_for(tmp_path, "rules=cellworld-2022")
    w = p.world.arrays()
    centre, _ = interior_cell(p)
    pool = int(np.count_nonzero(w.visible[centre] & p.world.free))
    expected = 0.1 + 0.9 * 0.4 * (1 - 1 / pool)
    rng = stream(np.random.default_rng(2))
    moved = idled = 0
    for _ in range(TURNS):
        state = fresh_state(p, centre, centre)
        moved += turn(p, state, -1, rng) > 0
        idled += state[reactive.DESTINATION] == centre and state[reactive.PLANNED] != reactive.RANDOM_MOVE
    assert within(moved, TURNS, expected), (moved / TURNS, expected)
    assert within(idled, TURNS, 0.9 / pool), idled / TURNS  # its own cell drawn: it idles that turn


def test_a_random_turn_replaces_the_whole_turn_whatever_the_speed(tmp_path):
    p = problem_for(tmp_path, "predator.speed=2", "predator.randomness=1", "predator.randomness_per=turn")
    w = p.world.arrays()
    centre, far = interior_cell(p)
    rng = stream(np.random.default_rng(3))
    ends = []
    for _ in range(600):
        state = fresh_state(p, centre, far)
        assert turn(p, state, -1, rng) == 1
        ends.append(state[reactive.CELL])
        assert state[reactive.DESTINATION] == far  # the state is left unchanged
    assert set(ends) == set(w.neighbours[centre].tolist())  # one of the six neighbours, each reached
    # per sub-step, the same randomness moves it twice
    q = problem_for(tmp_path, "predator.speed=2", "predator.randomness=1")
    assert {turn(q, fresh_state(q, centre, far), -1, rng) for _ in range(200)} <= {1, 2}
    assert 2 in {turn(q, fresh_state(q, centre, far), -1, rng) for _ in range(200)}


@pytest.mark.parametrize("prey_seen, expected", [(False, 0.17), (True, 0.35)])
def test_exploration_and_pursuit_speeds(tmp_path, prey_seen, expected):
    """slow_0_randomness: 0.17 cells per prey step while wandering, 0.35 while pursuing."""
    p = problem_for(tmp_path, "rules=cellworld-2022", "predator.exploration_speed=0.17",
                    "predator.pursuit_speed=0.35", "predator.randomness=0")
    g = p.world.grid
    centre, far = interior_cell(p)
    prey = g.id_of(-8, 0) if prey_seen else -1
    assert prey < 0 or p.world.visible[centre, prey]
    rng = stream(np.random.default_rng(4))
    moved = 0
    for _ in range(TURNS):
        moved += turn(p, fresh_state(p, centre, far), prey, rng)
    assert within(moved, TURNS, expected), moved / TURNS


def test_targeting_per_turn_keeps_the_destination_for_the_turn(tmp_path):
    """Speed 2, the destination one hop away, the prey unseen: targeting per turn arrives and stays (one
    cell); re-targeting per sub-step draws a new destination on arrival and goes on (two cells)."""
    sets = ("predator.speed=2", "predator.randomness=0", "predator.destinations=visible")
    centre, _ = interior_cell(problem_for(tmp_path, *sets))
    for targeting, cells in (("turn", 1), ("step", 2)):
        # the turn form with re-targeting per sub-step: separate (equal-valued) speeds are not needed,
        # randomness_per=turn with randomness 0 selects it
        p = problem_for(tmp_path, *sets, f"predator.targeting={targeting}", "predator.randomness_per=turn")
        neighbour = int(p.world.neighbours[centre, 3])
        rng = stream(np.random.default_rng(5))
        for _ in range(50):
            state = fresh_state(p, centre, neighbour)
            assert turn(p, state, -1, rng) == cells
            assert (state[reactive.DESTINATION] == neighbour) == (targeting == "turn")


def test_after_its_move_it_pursues_a_prey_it_now_sees(tmp_path):
    checked = 0
    # a wall between the predator's cell and the prey that its next hop clears
    path = tmp_path / "walled.yaml"
    path.write_text(textwrap.dedent("""
        name: walled
        layout: {radius: 6}
        obstacles: [[2, 0], [1, 1], [1, -1]]
    """))
    p = make_problem(load_arena(path, parse_overrides(("rules=cellworld-2022", "predator.randomness=0",
                                                         "predator.exploration_speed=1", "predator.pursuit_speed=1"))))
    w = p.world.arrays()
    g = p.world.grid
    prey = g.id_of(4, 0)
    rng = stream(np.random.default_rng(6))
    for c in w.free_cells:
        if w.visible[c, prey] or c == prey:
            continue
        for d in w.free_cells[::5]:
            nxt = w.next_hop[c, d]
            if d == c or nxt < 0 or not w.visible[nxt, prey] or nxt == prey:
                continue
            state = fresh_state(p, c, d)
            assert turn(p, state, prey, rng) == 1 and state[reactive.CELL] == nxt
            assert state[reactive.DESTINATION] == prey and state[reactive.BEHAVIOUR] == reactive.PURSUING
            checked += 1
    assert checked > 20


def test_the_preset_is_the_labs_and_the_old_rules_stay_reachable(tmp_path):
    p = problem_for(tmp_path, "rules=cellworld-2022")
    rule = p.arena.predator
    assert (rule.randomness_per, rule.targeting, rule.own_cell, rule.candidates, rule.speeds(), rule.randomness) == (
        "turn", "turn", "included", "free", (0.4, 0.4), 0.1)
    assert (p.arena.lppo.depth, p.arena.lppo.forward, p.arena.lppo.zero_products) == (3, False, "keep")
    assert p.predator.state_size == 5 and p.predator.params[reactive.TURN_FORM] == 1.0
    old = problem_for(tmp_path, "rules=cellworld-2022", *LEGACY_CELLWORLD)
    assert old.predator.state_size == 2 and old.predator.params[reactive.TURN_FORM] == 0.0
    # the sub-step form reads only the first four parameters, as before the turn form existed
    assert old.predator.params[:4].tolist() == [0.4, 0.1, reactive.VISIBLE, 64]


@pytest.mark.parametrize("checked", ["hop", "turn"])
def test_capture_checked_after_each_hop_or_where_the_turn_ends(tmp_path, checked):
    """The engine checks capture after each sub-step: under ``checked: turn`` the robot's whole turn is
    one sub-step (two hops in one call), so only the cell where it ends is checked."""
    p = problem_for(tmp_path, "rules=cellworld-2022", "predator.speed=2", "predator.randomness=0",
                    f"capture.checked={checked}")
    m, w = p.predator, p.world.arrays()
    centre, far = interior_cell(p)
    rng = stream(np.random.default_rng(9))
    assert m.moves(m.params, rng) == (1 if checked == "turn" else 2)
    state = fresh_state(p, centre, far)
    hops = [m.step(w, m.params, state, -1, rng) for _ in range(m.moves(m.params, rng))]
    assert hops == ([2] if checked == "turn" else [1, 1])
    assert w.distance[centre, state[reactive.CELL]] == 2
