"""The ``adaptive`` belief: the predator's speed and randomness learnt within and across episodes (issue 21, item 5)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from hexplan import Budget, Observation
from hexplan.agent import Session, run_episodes
from hexplan.arena import load_arena
from hexplan.assemble import make_problem
from hexplan.cli import main

GRID = [("plugins.adaptive.speeds", [0.3, 0.6, 0.9]), ("plugins.adaptive.randomness", [0.1]),
        ("plugins.adaptive.particles", 500)]


@pytest.fixture()
def lab_arena(tmp_path):
    path = tmp_path / "lab.yaml"
    path.write_text("rules: cellworld-2022\nlayout: {radius: 5}\nobstacles: [12, 13, 30]\n")
    return path


def _learned_speeds(arena, world_speed: float, episodes: int = 8, seed: int = 3) -> list[float]:
    results = run_episodes(arena, "shortest-path", 1, seed=seed, episodes=episodes, filter="adaptive",
                           overrides=[("predator.speed", world_speed), ("model.predator.speed", 0.6), *GRID])
    return [r["belief"]["learned"]["speed"]["mean"] for r in results]


def test_the_posterior_moves_towards_the_worlds_speed(lab_arena):
    # the prior is uniform over 0.3, 0.6, 0.9 (mean 0.6); the model says 0.6 and the world plays 0.9 or 0.3
    fast, slow = _learned_speeds(lab_arena, 0.9), _learned_speeds(lab_arena, 0.3)
    assert fast[-1] > 0.75 and slow[-1] < 0.45, (fast, slow)
    # carried across episodes: the later episodes know more than the first
    assert np.mean(fast[-3:]) > fast[0] - 0.05 and np.mean(slow[-3:]) < slow[0] + 0.05, (fast, slow)


def test_without_carry_each_episode_starts_from_the_prior(lab_arena):
    arena = load_arena(lab_arena, [("predator.speed", 0.9), *GRID, ("plugins.adaptive.carry", False)])
    with Session(arena, "shortest-path", 1, filter="adaptive") as s:
        results = s.play(3, range(3))
        assert s.belief.episodes == 0 and np.allclose(s.belief.prior, 1 / 3)
    assert all(r["belief"]["learned"]["episodes"] == 0 for r in results)


def test_a_run_is_reproducible_from_its_seed(lab_arena):
    once, again = _learned_speeds(lab_arena, 0.9, episodes=4, seed=11), _learned_speeds(lab_arena, 0.9, episodes=4, seed=11)
    assert once == again
    assert _learned_speeds(lab_arena, 0.9, episodes=4, seed=12) != once


def test_the_warm_up_is_not_learnt_from(lab_arena):
    arena = load_arena(lab_arena, [("predator.speed", 0.9), *GRID])
    with Session(arena, "tlppo", 20, filter="adaptive") as s:
        s.warm_up()
        assert s.belief.episodes == 0 and np.allclose(s.belief.prior, 1 / 3)


def test_each_sample_carries_its_own_parameter_row(lab_arena):
    arena = load_arena(lab_arena, GRID)
    problem = make_problem(arena)
    with Session(arena, "shortest-path", 1, filter="adaptive") as s:
        belief = s.belief
        belief.reset(Observation(step=0, prey=int(problem.world.start)), np.random.default_rng(0))
        states, rows = belief.sample_with_params(300, np.random.default_rng(1))
    assert states.shape == (300, problem.predator.state_size) and rows.shape == (300, len(problem.predator.params))
    speeds = sorted(set(rows[:, 0].tolist()))
    assert speeds == [0.3, 0.6, 0.9]  # the reactive predator's params[0] is its speed
    # every other parameter is the model's
    assert np.array_equal(np.delete(rows[0], [0, 1, 4, 8]), np.delete(problem.predator.params, [0, 1, 4, 8]))
    # sample() gives the same states as sample_with_params() from the same generator
    assert np.array_equal(belief.sample(300, np.random.default_rng(1)), states)


class _Rows:
    """A belief whose every state plays the parameter row it is given (what a planner should then use)."""

    def __init__(self, states, row):
        self.states, self.row = states, row

    def sample(self, n, rng):
        return self.states[rng.integers(0, len(self.states), size=n)]

    def sample_with_params(self, n, rng):
        states = self.sample(n, rng)
        return states, np.repeat(self.row[None, :], len(states), axis=0)


class _States:
    """The same belief without parameter rows (a belief that does not learn them)."""

    def __init__(self, states):
        self.states = states

    def sample(self, n, rng):
        return self.states[rng.integers(0, len(self.states), size=n)]


@pytest.mark.parametrize("planner", ["tlppo", "pomcp"])
def test_the_planners_play_each_samples_row(lab_arena, planner):
    arena = load_arena(lab_arena)
    slow, fast = (make_problem(load_arena(lab_arena, [("predator.speed", s)])) for s in (0.4, 2.0))
    with Session(arena, planner, 300) as s:
        prey = int(s.problem.world.start)
        s.belief.reset(Observation(step=0, prey=prey), np.random.default_rng(0))
        states = s.belief.sample(200, np.random.default_rng(0))
        values = {}
        for name, belief in (("slow", _Rows(states, slow.predator.params)), ("fast", _Rows(states, fast.predator.params)),
                             ("no rows", _States(states))):
            s.planner.reset(np.random.default_rng(5))
            values[name] = s.planner.decide(Observation(step=0, prey=prey), belief, Budget(branches=300),
                                            np.random.default_rng(5)).info["value"]
        # the model's own params are untouched by the rows a search played
        assert np.array_equal(s.problem.predator.params, slow.predator.params)
    # rows equal to the model's params play exactly the model; a faster predator's rows are worth less
    assert values["slow"] == values["no rows"] and values["fast"] < values["slow"], values


@pytest.mark.parametrize("planner,sets", [("shortest-path", []), ("tlppo", [("plugins.tlppo.search", "lab-2022")]),
                                          ("tlppo", []), ("pomcp", [])])
def test_planners_run_with_the_adaptive_belief(lab_arena, planner, sets):
    results = run_episodes(lab_arena, planner, 30, seed=1, episodes=2, filter="adaptive", overrides=[*GRID, *sets])
    assert [r["outcome"] in ("goal", "capture", "timeout") for r in results] == [True, True]
    assert all("speed" in r["belief"]["learned"] for r in results)


def test_run_prints_and_records_what_was_learnt(lab_arena, capsys, tmp_path):
    log = tmp_path / "run.jsonl"
    args = ["run", str(lab_arena), "-p", "shortest-path", "-n", "2", "-q", "-f", "adaptive", "--set", "predator.speed=0.9",
            "--set", "plugins.adaptive.speeds=[0.3,0.6,0.9]"]
    assert main([*args, "--log", str(log)]) == 0
    out = capsys.readouterr().out
    assert "learned  speed " in out and "randomness " in out
    ends = [r for r in map(json.loads, log.read_text().splitlines()) if r.get("type") == "end"]
    assert len(ends) == 2 and all("learned" in e["belief"] for e in ends)
    assert main([*args, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["learned"]["speed"]["interval"][0] <= report["learned"]["speed"]["mean"] <= report["learned"]["speed"]["interval"][1]
    assert all("belief" in r for r in report["results"])


@pytest.mark.parametrize("setting,message", [
    ("plugins.adaptive.speeds=[]", "speeds must be a non-empty list"),
    ("plugins.adaptive.speeds=[0.4,0.4]", "must be distinct"),
    ("plugins.adaptive.speeds=[0,0.4]", "above 0"),
    ("plugins.adaptive.randomness=[1.5]", "at most 1"),
    ("plugins.adaptive.jitter=2", "jitter must be within [0, 1]"),
    ("plugins.adaptive.particles=0", "particles must be a whole number"),
])
def test_bad_options_are_clear_errors(lab_arena, capsys, setting, message):
    code = main(["run", str(lab_arena), "-p", "shortest-path", "-n", "1", "-q", "-f", "adaptive", "--set", setting])
    err = capsys.readouterr().err
    assert code == 2 and message in err and "Traceback" not in err, err


def test_a_grid_that_changes_the_predators_form_is_refused(tmp_path, capsys):
    path = tmp_path / "paper.yaml"  # different speeds exploring and pursuing: the turn form; the grid's rows are not
    path.write_text("rules: paper\nlayout: {radius: 5}\npredator: {exploration_speed: 0.4, pursuit_speed: 0.8}\n")
    code = main(["run", str(path), "-p", "shortest-path", "-n", "1", "-q", "-f", "adaptive"])
    err = capsys.readouterr().err
    assert code == 2 and "another form" in err and "Traceback" not in err, err


def test_bench_adaptation_pairs_the_conditions(lab_arena, tmp_path, capsys):
    out = tmp_path / "adapt.jsonl"
    args = ["bench", "adaptation", str(lab_arena), "-p", "shortest-path", "-n", "3", "-q", "--wrong-speed", "0.2",
            "--set", "plugins.adaptive.speeds=[0.2,0.4]", "-o", str(out), "--json"]
    assert main(args) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report["conditions"]) == {"wrong", "adaptive", "true"}
    # the shortest path ignores the belief: every condition plays the same episodes (the pairing check)
    assert all(c["difference"] == 0 and c["only_first"] == c["only_second"] == 0 for c in report["comparisons"])
    assert len(out.read_text().splitlines()) == 9
    assert main(args) == 0  # a file that holds every condition whole is read, not played again
    assert len(out.read_text().splitlines()) == 9
    capsys.readouterr()
    assert main(["bench", "adaptation", str(lab_arena), "--conditions", "wrong"]) == 2
    assert "needs --wrong-speed" in capsys.readouterr().err
    capsys.readouterr()
    assert main([*args[:-1], "--set", "predator.speed=0.6", "--json"]) == 2  # the file holds another measurement
    assert "was measured with" in capsys.readouterr().err
    out.write_text("not json\n")
    assert main(args) == 2
    assert f"{out}:1: not a record of hexplan bench adaptation" in capsys.readouterr().err
