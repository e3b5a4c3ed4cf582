"""The predator's time (:mod:`hexplan.clock`): every clocked world plays lockstep's turns.

The statistical test plays each condition (both rule sets, i.e. both of the reactive predator's step
forms, at speeds 0.4, 1 and 1.5 and with exploration 0.4 / pursuit 1.5) in lockstep, in the world of
``sim-realtime`` and the rig, and in the fake habitat, each world on its own seeds, and compares the
predator's transitions per prey step, exploring and pursuing apart: change rate (two-proportion z)
and hop counts (chi-square). alpha = 0.01 for the whole family (8 conditions x 2 worlds x 2
behaviours x 2 statistics), by Holm's step-down within each condition at 0.01 / 8. Seeded: the result
is the same at every run. On the clock of before issue 19 (``period / speed``) it fails: under
``cellworld-2022`` at speed 0.4 the clocked predator changed cell on about 0.16 of prey steps against
0.43 in lockstep (p < 1e-12).
"""

from __future__ import annotations

from pathlib import Path

import numba
import numpy as np
import pytest

from hexplan import PredatorModel
from hexplan.arena import load_arena
from hexplan.assemble import make_problem
from hexplan.clock import PredatorClock
from hexplan.rng import stream
from hexplan.simulation import LockstepWorld
from hexplan_plugins.transports import clock_bench
from hexplan_plugins.transports._clock import ClockedWorld

ARENA = Path(__file__).resolve().parent.parent / "arenas" / "cluttered.yaml"
CONDITIONS = clock_bench.conditions()
FAMILY_ALPHA = 0.01
EPISODES = 25
MIN_STEPS = 40  # prey steps per world and behaviour: fewer and the test could not see a difference


def test_the_conditions_cover_both_forms_every_speed_and_split_speeds():
    names = [c.name for c in CONDITIONS]
    assert len(names) == 8
    for rules in ("paper", "cellworld-2022"):
        assert [n for n in names if n.startswith(rules + " ")] == [
            f"{rules} speed=0.4", f"{rules} speed=1", f"{rules} speed=1.5", f"{rules} explore=0.4 pursue=1.5"]


def test_holm_rejects_step_down():
    assert clock_bench.holm([0.001, 0.04, 0.03, 0.5], 0.05) == [True, False, False, False]
    assert clock_bench.holm([0.001, 0.012, 0.02, 0.5], 0.05) == [True, True, True, False]
    assert clock_bench.holm([], 0.05) == []


@pytest.mark.parametrize("condition", CONDITIONS, ids=[c.name for c in CONDITIONS])
def test_every_clocked_world_moves_the_predator_as_lockstep_does(condition):
    rows = clock_bench.measure(ARENA, condition, EPISODES, seed=7, policy="random")
    tested = [r for r in rows if r.world != "lockstep" and r.behaviour != "all"]
    assert {(r.world, r.behaviour) for r in tested} == {(w, b) for w in ("clocked", "habitat")
                                                          for b in ("exploring", "pursuing")}
    for r in rows:
        assert r.steps >= MIN_STEPS, f"{r.world} {r.behaviour}: only {r.steps} prey steps"
    p = [v for r in tested for v in (r.p_change, r.p_hops)]
    rejected = clock_bench.holm(p, FAMILY_ALPHA / len(CONDITIONS))
    table = clock_bench.format_rows(rows)
    assert not any(rejected), f"a clocked world differs from lockstep:\n{table}"


@pytest.mark.parametrize("condition", CONDITIONS, ids=[c.name for c in CONDITIONS])
@pytest.mark.parametrize("prey", ["shortest-path", "hold"])
def test_on_time_the_clocked_world_replays_lockstep_draw_for_draw(condition, prey):
    # the same seed: the same stream, the same kernel calls in the same order, so the same episode;
    # holding for 8 steps, episodes also time out (the predator's turn after the last step counts)
    sets = condition.sets + ((("episode.max_steps", 8),) if prey == "hold" else ())
    problem = make_problem(load_arena(ARENA, sets))
    goal = int(problem.world.goal)
    clocked = ClockedWorld(problem)
    early = clocked.period * (1.0 - 1e-6)
    outcomes = set()
    for seed in range(12):
        lock = LockstepWorld(problem)
        lock.reset(np.random.default_rng(seed))
        clocked.reset(seed)
        clocked.advance(early)
        assert clocked.predator == lock.predator
        while not lock.done:
            cell = int(problem.world.next_hop[lock.prey, goal]) if prey == "shortest-path" else lock.prey
            lock.step(cell)
            clocked.command(cell)
            clocked.advance(lock.steps * clocked.period + early)
            assert (clocked.step, clocked.prey, clocked.predator) == (lock.steps, lock.prey, lock.predator)
        assert clocked.outcome == lock.outcome
        outcomes.add(lock.outcome)
    assert outcomes >= ({"goal"} if prey == "shortest-path" else {"timeout"})


@numba.njit(cache=True)
def _moves_of_turn(params, rng):
    # turn k (counted in params[1], a test's trick) has k % 3 sub-steps: 1, 2, 0, 1, 2, 0, ...
    params[1] += 1.0
    return int(params[1]) % 3


def test_a_turn_spreads_its_substeps_over_the_period_and_an_empty_turn_passes():
    model = PredatorModel("t", np.zeros(2), 1, None, None, _moves_of_turn)
    clock = PredatorClock(model, 2.0)
    clock.reset(stream(np.random.default_rng(0)), origin=10.0)
    events = []
    while clock.due <= 10.0 + 2.0 * 4:
        t = clock.due
        events.append((t, clock.take()))
    # turn 1 at 12 (one sub-step), turn 2 at 14 (two: 14 and 15), turn 3 at 16 (none), turn 4 at 18 (one)
    assert events == [(12.0, False), (12.0, True), (14.0, False), (14.0, True), (15.0, True), (16.0, False),
                      (18.0, False), (18.0, True)]
    assert clock.slot == 2.0 and clock.due == 20.0


def test_a_bad_period_is_refused():
    model = PredatorModel("t", np.zeros(2), 1, None, None, _moves_of_turn)
    for period in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="period"):
            PredatorClock(model, period)


def test_bench_clock_prints_the_table_and_refuses_bad_input(capsys):
    from hexplan.cli import main

    code = main(["bench", "clock", str(ARENA), "-n", "2", "--rules", "cellworld-2022", "--speeds", "0.4",
                 "--split", "", "--worlds", "clocked", "--markdown"])
    out = capsys.readouterr().out
    assert code == 0
    assert out.splitlines()[0].startswith("| condition | world | behaviour |")
    assert "| cellworld-2022 speed=0.4 | clocked | pursuing |" in out
    for bad in (["--prey", "fly"], ["--speeds", "0.4,x"], ["--split", "0.4"], ["--worlds", "lockstep"],
                ["--speeds", "-1"], ["--set", "nokey"]):
        assert main(["bench", "clock", str(ARENA), "-n", "1", *bad]) == 2, bad
        assert "Traceback" not in capsys.readouterr().err
