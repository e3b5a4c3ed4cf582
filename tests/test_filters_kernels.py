"""The filters' kernels: the exact reactive turn against the sampled kernels, its row cache, no compile
inside an episode, the sampled fallback for other models, and ``hexplan bench filters``."""

from __future__ import annotations

import dataclasses
import json
import textwrap

import numba
import numpy as np
import pytest

from hexplan import Observation
from hexplan.arena import load_arena, parse_overrides
from hexplan.assemble import make_component, make_problem
from hexplan.cli.app import main
from hexplan.rules import capture_args, capture_mask
from hexplan.simulation import LockstepWorld
from hexplan_plugins.filters import _kernels
from hexplan_plugins.filters.occupancy import OccupancyFilter, OccupancyParams
from hexplan_plugins.predators import reactive

OBSTACLES = [20, 21, 30, 31, 32, 45, 46, 58, 59, 60, 70]

RULES = [
    ("rules=paper",),  # speed 0.4, hidden destinations, radius-2.5 capture with line of sight
    ("rules=cellworld-2022",),  # visible destinations, randomness 0.1, same-cell capture
    ("predator.speed=1.5", "predator.randomness=0.2"),  # one or two sub-steps, random moves
    ("predator.speed=2", "predator.destinations=visible", "capture.rule=same-cell"),  # always two sub-steps
]


def problem_for(tmp_path, *sets):
    path = tmp_path / "arena.yaml"
    path.write_text(textwrap.dedent(f"""
        name: filt
        layout: {{radius: 5}}
        obstacles: {OBSTACLES}
    """))
    return make_problem(load_arena(path, parse_overrides(sets)))


def exact_row(f: OccupancyFilter, cell: int, prey: int) -> np.ndarray:
    """The exact filter's one-turn distribution from ``cell`` as a dense vector."""
    code, radius, los = f.capture
    scratch = np.zeros(f.size)
    touched = np.zeros(f.size, dtype=np.int32)
    n = _kernels.reactive_row(f.w, f.rules, int(cell), int(prey), code, radius, los, scratch, touched,
                              f._stack_i, f._stack_w, f._choice)
    assert len(set(touched[:n].tolist())) == n and np.count_nonzero(scratch) == n
    return scratch


@pytest.mark.parametrize("rules", RULES)
def test_the_exact_reactive_turn_is_what_the_kernels_sample(tmp_path, rules):
    problem = problem_for(tmp_path, *rules)
    f = OccupancyFilter(problem, OccupancyParams())
    assert f.exact
    w, m = f.w, problem.predator
    code, radius, los = f.capture
    rng = np.random.default_rng(11)
    draws = 20_000
    stream = np.array([12345, 678910], dtype=np.uint64)
    pursued = 0
    for prey in rng.choice(f.cells, 3, replace=False):
        for cell in rng.choice(f.cells, 8, replace=False):
            ends = np.zeros((1, draws), dtype=np.int32)
            f.kernels.turn_outcomes(w, m.params, np.array([cell], dtype=np.int32), int(prey), m.state_size,
                                    code, radius, los, stream, ends)
            kept = ends[ends >= 0]
            sampled = np.bincount(kept, minlength=f.size) / draws
            exact = exact_row(f, int(cell), int(prey))
            # total variation between the exact turn and 20,000 draws of the kernels (sampling error ~0.01)
            assert 0.5 * np.abs(sampled - exact).sum() < 0.03, (rules, int(cell), int(prey))
            # every end cell the kernels reach has exact probability, and captures lose the same mass
            assert np.all(exact[kept] > 0)
            assert exact.sum() == pytest.approx(kept.size / draws, abs=0.015)
            pursued += bool(w.visible[cell, prey])
    assert pursued > 0  # some rows were pursuits, not only wandering


@pytest.mark.parametrize("rules", RULES)
def test_cached_prey_free_rows_equal_the_rows_with_the_prey(tmp_path, rules):
    problem = problem_for(tmp_path, *rules)
    f = OccupancyFilter(problem, OccupancyParams())
    rng = np.random.default_rng(3)
    everywhere = np.ones(f.size, dtype=np.bool_)
    for prey in rng.choice(f.cells, 10, replace=False):
        belief = np.zeros(f.size)
        belief[f.cells] = rng.random(len(f.cells))
        belief /= belief.sum()
        affected = f._affected(int(prey))
        assert not affected.all()  # the cache is used at all
        cached = f._turn_exact(belief, int(prey), affected).copy()
        direct = f._turn_exact(belief, int(prey), everywhere).copy()
        np.testing.assert_allclose(cached, direct, rtol=0, atol=1e-12)
        # a turn moves mass, it never makes any; what it loses is the captures within reach
        caught = capture_mask(f.w, int(prey), *f.capture)
        assert cached.sum() <= 1.0 + 1e-12
        if not affected[f.cells][belief[f.cells] > 0].any():
            assert cached.sum() == pytest.approx(1.0)
        assert cached[~problem.world.free].sum() == 0
        assert cached[caught].sum() == 0  # every move is checked for a capture


def test_rows_out_of_reach_of_the_prey_keep_all_their_mass(tmp_path):
    problem = problem_for(tmp_path, "predator.speed=1.5", "predator.randomness=0.2")
    f = OccupancyFilter(problem, OccupancyParams())
    for c in f.cells:
        row = exact_row(f, int(c), -1)
        assert row.sum() == pytest.approx(1.0)
        assert np.all(problem.world.distance[c, np.flatnonzero(row)] <= f.reach)


def _states_of(filter_):
    return filter_.states if hasattr(filter_, "states") else filter_.belief


@pytest.mark.parametrize("spec", ["particle", "occupancy", "occupancy-sampled"])
def test_no_kernel_compiles_inside_an_episode(tmp_path, spec):
    """Everything an episode calls is compiled at construction: refills, stale steps and samples too."""
    problem = problem_for(tmp_path, "rules=cellworld-2022")
    if spec == "occupancy-sampled":
        b = OccupancyFilter(problem, OccupancyParams(exact=False))
        assert not b.exact
    else:
        b = make_component("filter", spec, problem.arena, problem)
    compiled = _kernels.signatures(b.kernels)
    exact_kernels = (_kernels.reactive_turn, _kernels.reactive_row)
    exact_compiled = sum(len(k.signatures) for k in exact_kernels)
    world = LockstepWorld(problem)
    rng = np.random.default_rng(8)
    w = problem.world.arrays()
    steps = 0
    for episode in range(4):
        obs = world.reset(rng)
        b.reset(obs, rng)
        while not obs.done:
            b.sample(64, rng)
            moves = world.legal_moves()
            obs = world.step(int(moves[rng.integers(len(moves))]))
            if obs.done:
                break
            b.update(obs, rng)
            steps += 1
        # an impossible sighting (depletion, refill) and a stale step, from numpy scalars
        prey = np.int64(obs.prey)
        far = next(c for c in problem.world.free_cells if w.visible[prey, c] and w.distance[prey, c] >= 3)
        b.update(Observation(step=1, prey=prey, predator=np.int32(far)), rng)
        b.update(Observation(step=2, prey=prey, predator=-1, stale=True), rng)
    assert steps > 10
    assert _kernels.signatures(b.kernels) == compiled
    assert sum(len(k.signatures) for k in exact_kernels) == exact_compiled


def test_a_model_that_is_not_the_reactive_plugins_gets_sampled_tables(tmp_path):
    problem = problem_for(tmp_path)
    inner = reactive.step

    @numba.njit
    def lazy_step(w, params, state, prey, rng):
        # the reactive predator that skips every other sub-step: not what the exact turn assumes
        if rng[0] % np.uint64(2) == 0:
            return inner(w, params, state, prey, rng)
        return 0

    other = dataclasses.replace(problem.predator, name="lazy", step=lazy_step)
    assert _kernels.reactive_rules(other) is None
    assert _kernels.reactive_rules(problem.predator) is not None
    problem = dataclasses.replace(problem, predator=other)
    b = OccupancyFilter(problem, OccupancyParams())
    assert not b.exact
    world = LockstepWorld(problem)
    rng = np.random.default_rng(2)
    cap = capture_args(problem.capture)
    w = problem.world.arrays()
    for _ in range(3):
        obs = world.reset(rng)
        b.reset(obs, rng)
        while not obs.done:
            obs = world.step(int(problem.world.next_hop[obs.prey, problem.world.goal]))
            if obs.done:
                break
            b.update(obs, rng)
            p = b.probabilities()
            assert p.sum() == pytest.approx(1.0)
            assert p[capture_mask(w, obs.prey, *cap)].sum() == 0
            if obs.predator < 0:
                assert p[w.visible[obs.prey]].sum() == 0
    # the sampled table drew only rows of cells that had mass
    ends, drawn, _ = next(iter(b._tables.values()))
    assert 0 < drawn.sum() < len(b.cells) or drawn.all()
    assert np.all(ends[~drawn] == -1)


def test_exact_and_sampled_occupancy_agree(tmp_path):
    """Many samples per cell make the sampled filter converge on the exact one."""
    problem = problem_for(tmp_path, "rules=cellworld-2022")
    exact = OccupancyFilter(problem, OccupancyParams())
    sampled = OccupancyFilter(problem, OccupancyParams(exact=False, samples=512))
    world = LockstepWorld(problem)
    rng = np.random.default_rng(4)
    tv = []
    for _ in range(3):
        obs = world.reset(rng)
        exact.reset(obs, np.random.default_rng(1))
        sampled.reset(obs, np.random.default_rng(1))
        while not obs.done:
            obs = world.step(int(problem.world.next_hop[obs.prey, problem.world.goal]))
            if obs.done:
                break
            exact.update(obs, rng)
            sampled.update(obs, rng)
            tv.append(0.5 * np.abs(exact.probabilities() - sampled.probabilities()).sum())
    assert len(tv) > 10
    assert np.mean(tv) < 0.05 and max(tv) < 0.15, (np.mean(tv), max(tv))


def test_exact_is_a_checked_parameter(tmp_path):
    path = tmp_path / "arena.yaml"
    path.write_text("name: bad\nlayout: {radius: 3}\nplugins:\n  occupancy: {exact: 3}\n")
    with pytest.raises(Exception, match="exact"):
        arena = load_arena(path)
        make_component("filter", "occupancy", arena, make_problem(arena))


def test_bench_filters_prints_json_for_an_arena(tmp_path, capsys):
    path = tmp_path / "arena.yaml"
    path.write_text(f"name: filt\nlayout: {{radius: 5}}\nobstacles: {OBSTACLES}\n")
    assert main(["bench", "filters", "--arena", str(path), "-n", "2", "--sample", "50", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = {r["filter"]: r for r in out["rows"]}
    assert set(rows) == {"particle", "occupancy"}
    for r in rows.values():
        assert r["updates"] > 0 and r["cells"] == 91 and r["sample_n"] == 50
        assert 0 <= r["preempted"] <= r["updates"]
        for key in ("update", "update_cpu", "sample", "sample_cpu"):
            assert r[key]["p50"] <= r[key]["p99"] <= r[key]["max"]
    assert rows["occupancy"]["exact"] is True


def test_bench_filters_bad_input_is_a_message(tmp_path, capsys):
    assert main(["bench", "filters", "--arena", str(tmp_path / "missing.yaml")]) != 0
    assert main(["bench", "filters", "--filter", "nope", "--arena", str(tmp_path / "missing.yaml")]) != 0
    err = capsys.readouterr().err
    assert "missing.yaml" in err and "nope" in err and "Traceback" not in err
