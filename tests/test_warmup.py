"""Compiling before the first decision: the warm-up in every transport, ``hexplan warmup`` and the notice."""

from __future__ import annotations

import json
import time

from test_small_arena_support import OBSTACLES

from hexplan import Budget
from hexplan.agent import Session
from hexplan.cli.app import main
from hexplan.testing import make_problem
from hexplan.warmup import CompileNotice

SMALL = {"name": "small", "layout": {"radius": 5}, "obstacles": OBSTACLES}


class Counting:
    """Wraps a planner and records the budget of every decision."""

    def __init__(self, inner):
        self.inner, self.budgets = inner, []

    def reset(self, rng):
        self.inner.reset(rng)

    def decide(self, observation, belief, budget, rng):
        self.budgets.append(budget)
        return self.inner.decide(observation, belief, budget, rng)


def test_the_lockstep_transport_warms_up_before_the_first_decision():
    problem = make_problem(SMALL)
    with Session(problem.arena, "tlppo", Budget(branches=200), transport="sim") as session:
        spy = session.planner = Counting(session.planner)
        results = session.play(seed=1, indices=range(2))
        session.play(seed=1, indices=range(1))  # a second play does not warm up again
    decisions = sum(r["decisions"] for r in results)
    assert len(spy.budgets) == 1 + decisions + results[0]["decisions"]
    assert spy.budgets[0] == Budget(branches=8)  # the throwaway decision, with a capped budget
    assert all(b == Budget(branches=200) for b in spy.budgets[1:])
    assert session.warm_s is not None and session.warm_s > 0


def test_warming_up_does_not_change_decisions():
    problem = make_problem(SMALL)
    runs = []
    for warm in (False, True):
        with Session(problem.arena, "pomcp", Budget(branches=50), filter="occupancy", transport="sim") as session:
            if not warm:
                session.warm_s = 0.0  # pretend it ran: play() skips it
            runs.append([(r["outcome"], r["steps"]) for r in session.play(seed=4, indices=range(3))])
    assert runs[0] == runs[1]


def test_the_notice_speaks_only_when_a_step_is_slow():
    said = []
    with CompileNotice("the kernels of x", said.append, after=0.05):
        time.sleep(0.3)
    assert len(said) == 2 and said[0].startswith("compiling the kernels of x: this happens once")
    assert said[1].startswith("compiled in ")
    said.clear()
    with CompileNotice("the kernels of x", said.append, after=5.0):
        pass
    assert said == []


def test_warmup_command_compiles_what_it_is_asked_and_says_so(capsys):
    assert main(["warmup", "-p", "shortest-path", "-p", "tlppo", "--filter", "particle", "--json"]) == 0
    out, err = capsys.readouterr()
    report = json.loads(out)
    assert [(c["planner"], c["filter"], c["predator"]) for c in report["compiled"]] == [
        ("shortest-path", "particle", "reactive"), ("tlppo", "particle", "reactive")]
    assert "done once per machine" in err and "cached in" in err and "done in" in err
    assert main(["warmup", "-p", "no-such-planner"]) == 2
