"""The filters' kernels: no compile inside an episode, the occupancy filter's use of the predator's exact
turn (``PredatorModel.transition``) and its sampled fallback, and ``hexplan bench filters``.

The exact turn itself is tested against the kernels with the predator (tests/test_predator_transition.py)."""

from __future__ import annotations

import dataclasses
import json

import numba
import numpy as np
import pytest
from hexplan_plugins.filters import _kernels
from hexplan_plugins.filters.occupancy import OccupancyFilter, OccupancyParams
from hexplan_plugins.predators import _reactive_transition, reactive
from test_small_arena_support import OBSTACLES, problem_for

from hexplan import Observation
from hexplan.arena import load_arena
from hexplan.assemble import make_component, make_problem
from hexplan.cli.app import main
from hexplan.rules import capture_args, capture_mask
from hexplan.simulation import LockstepWorld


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
    exact_kernels = (_reactive_transition.exact_turn, _reactive_transition.exact_row)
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


def test_a_model_whose_transition_declines_gets_sampled_tables(tmp_path):
    problem = problem_for(tmp_path)
    inner = reactive.step

    @numba.njit
    def lazy_step(w, params, state, prey, rng):
        # the reactive predator that skips every other sub-step: not what the exact turn assumes
        if rng[0] % np.uint64(2) == 0:
            return inner(w, params, state, prey, rng)
        return 0

    other = dataclasses.replace(problem.predator, name="lazy", step=lazy_step)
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


class StayPut:
    """A transition of a predator that never moves (a stand-in: the filter must use what it is given)."""

    reach = 0

    def __init__(self):
        self.turns = 0

    def turn(self, belief, prey):
        self.turns += 1
        return np.array(belief, dtype=np.float64)


def test_occupancy_uses_the_models_transition_when_it_has_one(tmp_path):
    problem = problem_for(tmp_path)
    made = []

    def transition(model, w, capture):
        made.append((model.name, capture))
        return StayPut()

    still = dataclasses.replace(problem.predator, name="still", transition=transition)
    problem = dataclasses.replace(problem, predator=still)
    b = OccupancyFilter(problem, OccupancyParams(mix=0.0))
    assert b.exact and made == [("still", capture_args(problem.capture))]
    obs = Observation(step=0, prey=int(problem.world.start))
    b.reset(obs, np.random.default_rng(0))
    before = b.probabilities()
    prey = int(problem.world.next_hop[obs.prey, problem.world.goal])
    b.update(Observation(step=1, prey=prey), np.random.default_rng(0))
    assert b.transition.turns == 1
    # nothing moved: the belief is the old one conditioned on the new sight (and captures)
    expected = before * ~problem.world.visible[prey] * ~capture_mask(b.w, prey, *b.capture)
    np.testing.assert_allclose(b.probabilities(), expected / expected.sum(), atol=1e-12)
    assert not OccupancyFilter(problem, OccupancyParams(exact=False)).exact  # exact: false samples anyway
    assert not OccupancyFilter(dataclasses.replace(problem, predator=dataclasses.replace(still, transition=None)),
                               OccupancyParams()).exact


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
    assert main(["bench", "filters", "--arena", str(path), "-n", "2", "--sample", "50", "--no-reference", "--json"]) == 0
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
