"""``hexplan bench planners``: its pomdp_py model plays the same game as the kernels, and the command runs."""

from __future__ import annotations

import json
import random
import textwrap

import numpy as np
import pytest

from hexplan.arena import load_arena
from hexplan.assemble import make_problem
from hexplan.cli.app import main
from hexplan.bench.planners import pomdp_py_problem
from hexplan.rng import stream
from hexplan_plugins.planners._search import CAPTURE, GOAL, ONGOING, make_game

# pomdp_py is a dev dependency: the comparison's tests run, never skip the file
import pomdp_py  # noqa: E402,F401


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    path = tmp_path_factory.mktemp("bench") / "arena.yaml"
    path.write_text(textwrap.dedent("""
        name: walled5
        layout: {radius: 5}
        start: [-10, 0]
        goal: [10, 0]
        obstacles: [{line: [[0, -4], [0, 4]]}]
        predator: {speed: 1.0, randomness: 0.0}
        """))
    return make_problem(load_arena(path))


def test_pomdp_py_model_agrees_with_the_kernels_when_the_predator_pursues(problem):
    """With the prey in sight the reactive predator is deterministic: both models must agree exactly."""
    w = problem.world
    g = make_game(problem)
    code, radius, los = g.capture
    model = pomdp_py_problem(problem, horizon=10, discount=0.99, exploration=1.0)
    rng = stream(np.random.default_rng(0))
    checked = 0
    outcomes = set()
    for prey in w.free_cells:
        for pred in w.free_cells[::7]:
            for action in range(7):
                nxt = prey if action == 6 else w.neighbours[prey, action]
                if nxt < 0 or not w.visible[pred, nxt] or prey == w.goal:
                    continue
                state = np.array([pred, nxt], np.int32)
                out = g.turn.play_step(g.w, g.pparams, state, int(prey), int(nxt), code, radius, los, rng)
                s2 = model.transition.sample(model.State(int(prey), int(pred), int(nxt)), model.Move(action))
                assert s2.outcome == {ONGOING: 0, GOAL: 1, CAPTURE: 2}[out]
                assert s2.prey == nxt
                if out == ONGOING:
                    assert (s2.pred, s2.dest) == (state[0], state[1])
                    assert model.reward.sample(model.State(int(prey), int(pred), int(nxt)), None, s2) == pytest.approx(problem.rewards.step)
                outcomes.add(out)
                checked += 1
    assert checked > 500 and outcomes == {ONGOING, GOAL, CAPTURE}


def test_pomdp_py_plans_a_valid_move(problem):
    """pomdp_py's answer is a legal move, and next to the goal with the predator far away it takes the goal."""
    model = pomdp_py_problem(problem, horizon=10, discount=0.99, exploration=1.0)
    w = problem.world
    goal = int(w.goal)
    prey = next(int(c) for c in w.neighbours[goal] if c >= 0 and w.distance[c, goal] == 1)
    far = int(w.free_cells[np.argmax(w.distance[prey, w.free_cells])])
    states = np.array([[far, far]] * 50, np.int32)
    random.seed(3)
    for _ in range(3):
        cell, ms = model.decide(prey, states, 100)
        assert cell in {prey} | {int(c) for c in w.neighbours[prey] if c >= 0}
        assert cell == goal
        assert ms > 0.0


def test_bench_command_runs_on_a_given_arena(problem, tmp_path, capsys):
    path = tmp_path / "a.yaml"
    path.write_text(textwrap.dedent("""
        name: tiny
        layout: {radius: 3}
        predator: {speed: 0.5}
        """))
    code = main(["bench", "planners", "--arena", str(path), "--budgets", "5", "--decisions", "3", "--max-episodes", "2",
                 "--pomdp-py-sims", "5", "--pomdp-py-repeats", "1", "--json"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    entry = report["worlds"][str(path)]
    assert {r["planner"] for r in entry["rows"]} == {"tlppo", "pomcp"}
    assert all(r["decisions"] >= 1 and r["branches_per_s"] > 0 for r in entry["rows"])
    assert entry["pomdp_py"]["ratio"] > 0


def test_bench_rejects_bad_budgets(capsys):
    assert main(["bench", "planners", "--budgets", "ten"]) == 2
    assert "--budgets" in capsys.readouterr().err


def test_missing_reference_data_is_skipped_with_a_message(monkeypatch, capsys):
    import hexplan.bench._worlds as bench

    monkeypatch.setattr(bench, "reference_dir", lambda: bench.Path("/nonexistent/cellworld_data"))
    notes = []
    names = [name for name, _ in bench.bench_worlds([], [], lambda label, text: notes.append(f"{label}: {text}"))]
    assert "21_05" not in names
    assert any(n.startswith("skipped: ") and "no reference data" in n for n in notes)
