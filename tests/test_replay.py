"""The observation boundary: planners and filters get what the prey sees and nothing else.

The replay test: a run's logged observations, with the true predator cell removed and no world, fed to
a fresh planner and filter with the run's seeds, give the logged decisions and beliefs exactly.
"""

from __future__ import annotations

import json
import textwrap

import pytest
from test_small_arena_support import OBSTACLES

from hexplan import NO_CELL, Budget, Decision
from hexplan.agent import Agent, make_transport
from hexplan.cli.app import main
from hexplan.testing import FixedBelief, legal_moves, make, make_problem, replay

ARENA = textwrap.dedent(f"""
    name: small
    layout: {{radius: 5}}
    obstacles: {OBSTACLES}
""")


@pytest.mark.parametrize("planner, belief, sets", [
    ("tlppo", "particle", []),
    ("pomcp", "occupancy", ["--set", "rules=cellworld-2022"]),
])
def test_logged_observations_without_the_truth_replay_to_the_same_decisions(tmp_path, planner, belief, sets):
    arena = tmp_path / "small.yaml"
    arena.write_text(ARENA)
    log = tmp_path / "run.jsonl"
    assert main(["run", str(arena), "-p", planner, "--filter", belief, "-n", "4", "--seed", "7", "-b", "60", "-q",
                 "--log", str(log), *sets]) == 0
    records = [json.loads(line) for line in log.read_text().splitlines()]
    steps = [r for r in records if r["type"] == "step"]
    assert any(r["predator"] != r["seen"] for r in steps), "the predator was never hidden: nothing to test"
    for r in records:
        r.pop("predator", None)  # the truth removed: the replay cannot read it
    problem = make_problem(arena, [tuple(kv.split("=", 1)) for kv in sets[1::2]])
    replayed = replay(records, make("planner", planner, problem), make("filter", belief, problem))
    assert len(replayed) == len(steps)
    assert [(r["episode"], r["step"], r["replayed"]) for r in replayed] == [(r["episode"], r["step"], r["logged"]) for r in replayed]
    assert all(r["replayed_belief"] == r["logged_belief"] for r in replayed)


class Spy:
    """A planner and a filter in one that records every observation it is handed."""

    def __init__(self, problem):
        self.problem, self.seen, self.inner = problem, [], FixedBelief.from_spawn(problem)

    def reset(self, *args):
        if len(args) == 2:
            self.seen.append(args[0])

    def update(self, observation, rng):
        self.seen.append(observation)

    def decide(self, observation, belief, budget, rng):
        self.seen.append(observation)
        return Decision(cell=int(rng.choice(legal_moves(self.problem, observation.prey))))

    def sample(self, n, rng):
        return self.inner.sample(n, rng)

    def probabilities(self):
        return self.inner.probabilities()

    def summary(self):
        return {}


def test_planners_and_filters_never_receive_the_true_predator_cell(tmp_path):
    problem = make_problem({"name": "small", "layout": {"radius": 5}, "obstacles": OBSTACLES})
    spy = Spy(problem)
    agent = Agent(problem, spy, spy, make_transport("sim", problem), Budget(branches=1))
    results = [agent.run_episode(i, seed=3) for i in range(5)]
    assert sum(r["decisions"] for r in results) > 10 and len(spy.seen) > 20
    assert all(obs.truth == NO_CELL for obs in spy.seen)
    assert all(r["predator"] != NO_CELL for r in results)  # the truth exists: the log keeps it
