"""The ``reactive`` predator's semantics: pursuit, destinations, speed, randomness, spawn, place."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from hexplan.arena import load_arena, parse_overrides
from hexplan.assemble import make_problem
from hexplan.grid import HexGrid
from hexplan.rng import stream
from hexplan_plugins.predators import reactive

OBSTACLES = [20, 21, 30, 31, 32, 45, 46, 58, 59, 60, 70]  # radius 5: walls that hide parts of the arena


def problem_for(tmp_path, *sets, radius=5, obstacles=OBSTACLES):
    path = tmp_path / "arena.yaml"
    path.write_text(textwrap.dedent(f"""
        name: pred
        layout: {{radius: {radius}}}
        obstacles: {list(obstacles)}
    """))
    return make_problem(load_arena(path, parse_overrides(sets)))


def kernel_rng(seed):
    return stream(np.random.default_rng(seed))


def test_pursuit_heads_to_the_prey_then_to_its_last_seen_cell(tmp_path):
    p = problem_for(tmp_path, "predator.speed=1", "predator.randomness=0")
    w, params = p.world.arrays(), p.predator.params
    rng = kernel_rng(0)
    checked = 0
    for c in w.free_cells:
        for prey in w.free_cells[::7]:
            if c == prey or not w.visible[c, prey]:
                continue
            state = np.array([c, c], dtype=np.int32)
            moved = reactive.step(w, params, state, prey, rng)
            assert state[1] == prey and moved == 1 and state[0] == w.next_hop[c, prey]
            checked += 1
    assert checked > 100
    # the prey hides: the predator keeps going to where it last saw it, then draws a new destination
    g = p.world.grid
    c = g.id_of(-8, 2)
    for last in w.free_cells:
        if w.distance[c, last] >= 3 and w.visible[c, last]:
            break
    hidden = [int(x) for x in w.free_cells if not w.visible[x, c] and all(not w.visible[x, y] for y in p.world.path(c, int(last)))]
    assert hidden, "the test arena needs a cell that sees none of the pursuit path"
    state = np.array([c, last], dtype=np.int32)
    path = [c]
    while state[0] != last:
        reactive.step(w, params, state, hidden[0], rng)
        assert state[1] == last
        path.append(int(state[0]))
    assert path == p.world.path(c, int(last))
    reactive.step(w, params, state, hidden[0], rng)
    assert state[1] != last  # arrived and saw nothing: a fresh destination


@pytest.mark.parametrize("rule", ["hidden", "visible"])
def test_destination_rule(tmp_path, rule):
    p = problem_for(tmp_path, f"predator.destinations={rule}")
    w, params = p.world.arrays(), p.predator.params
    rng = kernel_rng(1)
    for c in w.free_cells:
        for _ in range(10):
            d = reactive.pick_destination(w, params, c, rng)
            assert d != c and w.distance[c, d] > 0
            assert bool(w.visible[c, d]) == (rule == "visible")


def test_destinations_come_from_the_candidates(tmp_path):
    p = problem_for(tmp_path, "predator.candidates=open", "predator.destinations=visible")
    w, params = p.world.arrays(), p.predator.params
    allowed = set(int(x) for x in w.destination_cells)
    assert allowed and allowed < set(int(x) for x in w.free_cells)
    rng = kernel_rng(2)
    for c in w.free_cells:
        for _ in range(5):
            d = int(reactive.pick_destination(w, params, c, rng))
            has_choice = any(w.visible[c, x] and w.distance[c, x] > 0 for x in allowed)
            if has_choice:
                assert d in allowed


def test_destinations_hidden_in_an_open_field_fall_back_to_any_reachable_cell(tmp_path):
    p = problem_for(tmp_path, "predator.destinations=hidden", obstacles=[])
    w, params = p.world.arrays(), p.predator.params
    rng = kernel_rng(3)
    for c in w.free_cells[::5]:
        d = reactive.pick_destination(w, params, c, rng)
        assert d != c and w.distance[c, d] > 0  # no hidden cell exists: never stuck, never out of bounds


@pytest.mark.parametrize("speed", [0.4, 1.0, 1.5, 2.25])
def test_speed_whole_part_plus_a_probability(tmp_path, speed):
    p = problem_for(tmp_path, f"predator.speed={speed}")
    rng = kernel_rng(4)
    n = 20000
    draws = np.array([reactive.moves(p.predator.params, rng) for _ in range(n)])
    whole = int(speed)
    assert set(np.unique(draws)) <= {whole, whole + 1}
    frac = speed - whole
    sd = math.sqrt(max(frac * (1 - frac), 1e-12) / n)
    assert abs(draws.mean() - speed) <= 5 * sd + 1e-12


@pytest.mark.parametrize("randomness", [0.0, 0.3, 1.0])
def test_randomness_is_a_uniform_random_move_with_that_probability(tmp_path, randomness):
    p = problem_for(tmp_path, f"predator.randomness={randomness}", obstacles=[])
    w, params = p.world.arrays(), p.predator.params
    g = p.world.grid
    c, dest = g.id_of(0, 0), g.id_of(6, 0)
    planned = w.next_hop[c, dest]
    rng = kernel_rng(5)
    n = 12000
    hits = np.zeros(p.world.size, dtype=np.int64)
    for _ in range(n):
        state = np.array([c, dest], dtype=np.int32)
        reactive.step(w, params, state, -1, rng)  # prey unknown: it heads to its destination
        hits[state[0]] += 1
    # a random move is one of the 6 neighbours uniformly (the planned one among them)
    expected = {int(nb): randomness / 6 for nb in w.neighbours[c]}
    expected[int(planned)] += 1 - randomness
    for cell, prob in expected.items():
        sd = math.sqrt(max(prob * (1 - prob), 1e-12) / n)
        assert abs(hits[cell] / n - prob) <= 5 * sd + 1e-9, (cell, hits[cell] / n, prob)
    assert hits.sum() == sum(hits[list(expected)])  # never anywhere else


def test_random_move_into_a_wall_stays(tmp_path):
    p = problem_for(tmp_path, "predator.randomness=1.0")
    w, params = p.world.arrays(), p.predator.params
    corner = p.world.start  # 3 of its 6 neighbours are off the grid
    rng = kernel_rng(6)
    stays = 0
    n = 6000
    for _ in range(n):
        state = np.array([corner, p.world.goal], dtype=np.int32)
        moved = reactive.step(w, params, state, -1, rng)
        assert (moved == 0) == (state[0] == corner)
        stays += moved == 0
    blocked = int((w.neighbours[corner] < 0).sum())
    assert abs(stays / n - blocked / 6) < 0.05


def test_paper_spawn_rule(tmp_path):
    p = problem_for(tmp_path, "predator.spawn.rule=hidden-far-third")
    w, params = p.world.arrays(), p.predator.params
    spawn = set(int(x) for x in p.world.spawn_cells)
    assert spawn
    pos = p.world.grid.positions
    d = np.hypot(*(pos - pos[p.world.start]).T)
    for c in spawn:
        assert p.world.free[c] and not w.visible[p.world.start, c]
        assert d[c] >= d.max() * 2 / 3 - 1e-12
    rng = kernel_rng(7)
    state = np.zeros(2, dtype=np.int32)
    seen = set()
    for _ in range(40 * len(spawn)):
        reactive.spawn(w, params, p.world.start, rng, state)
        assert int(state[0]) in spawn
        seen.add(int(state[0]))
    assert seen == spawn  # every spawn cell is drawn


def test_lab_spawn_rule(tmp_path):
    p = problem_for(tmp_path, "predator.spawn.rule=cellworld", "predator.candidates=open")
    spawn = p.world.spawn_cells
    open_cells = set(int(x) for x in p.world.destination_cells)
    canon = p.world.grid.canonical_positions
    for c in spawn:
        assert int(c) in open_cells and not p.world.visible[p.world.start, c]
        assert math.dist(canon[c], canon[p.world.start]) > 0.5


def test_spawn_cells_rule(tmp_path):
    cells = [80, 85, 88]
    p = problem_for(tmp_path, "predator.spawn.rule=cells", f"predator.spawn.cells={cells}")
    rng = kernel_rng(8)
    state = np.zeros(2, dtype=np.int32)
    got = set()
    for _ in range(300):
        reactive.spawn(p.world.arrays(), p.predator.params, p.world.start, rng, state)
        got.add(int(state[0]))
    assert got == set(cells)


def test_place_gives_a_plausible_state(tmp_path):
    p = problem_for(tmp_path)
    w, params = p.world.arrays(), p.predator.params
    rng = kernel_rng(9)
    state = np.zeros(2, dtype=np.int32)
    prey = p.world.start
    for c in w.free_cells:
        reactive.place(w, params, c, prey, rng, state)
        assert state[0] == c
        if w.visible[c, prey]:
            assert state[1] == prey
        else:
            assert w.distance[c, state[1]] > 0 and not w.visible[c, state[1]]


def test_same_stream_same_predator(tmp_path):
    p = problem_for(tmp_path, "predator.randomness=0.4", "predator.speed=0.7")
    w, params = p.world.arrays(), p.predator.params

    def walk(seed):
        rng = kernel_rng(seed)
        state = np.zeros(2, dtype=np.int32)
        reactive.spawn(w, params, p.world.start, rng, state)
        out = []
        for _ in range(60):
            for _ in range(reactive.moves(params, rng)):
                reactive.step(w, params, state, p.world.start, rng)
            out.append(tuple(state))
        return out

    assert walk(1) == walk(1) and walk(1) != walk(2)


def test_grid_sanity_for_these_tests():
    g = HexGrid(5)
    assert g.id_of(-10, 0) == 0 and g.size == 91
