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


def test_the_notice_is_silent_when_nothing_compiles_however_slow_the_block():
    # a loaded machine, a slow import (torch) or a plugin without kernels is slow but compiles nothing:
    # the notice once fired on a 1-second timer there
    said = []
    with CompileNotice("the kernels of x", said.append):
        time.sleep(1.3)
    assert said == []


def test_the_notice_names_what_numba_compiles():
    import numba

    @numba.njit(cache=False)
    def freshly_made_kernel(x):
        return x + 1

    said = []
    with CompileNotice("the kernels of x", said.append):
        assert freshly_made_kernel(1) == 2
    assert len(said) == 2 and said[0].startswith("compiling the kernels of x (first ")
    assert "freshly_made_kernel" in said[0]
    assert said[1].startswith("compiled 1 kernel in ") and __name__ in said[1]


def test_warmup_command_compiles_what_it_is_asked_and_says_so(capsys):
    assert main(["warmup", "-p", "shortest-path", "-p", "tlppo", "--filter", "particle", "--json"]) == 0
    out, err = capsys.readouterr()
    report = json.loads(out)
    assert [(c["planner"], c["filter"], c["predator"]) for c in report["compiled"]] == [
        ("shortest-path", "particle", "reactive"), ("tlppo", "particle", "reactive")]
    assert "done once per machine" in err and "cached in" in err and "done in" in err
    assert main(["warmup", "-p", "no-such-planner"]) == 2


def test_warmup_with_no_arguments_warms_what_it_can_and_says_what_it_skipped(capsys, monkeypatch):
    # `policy` cannot be built without plugins.policy.path: a bare `hexplan warmup` (CI, installers) must
    # still warm the others and say why it left policy out
    from hexplan.plugins import reset_registry

    monkeypatch.setenv("HEXPLAN_LOAD_PLUGINS", "shortest-path,policy,reactive,occupancy,sim")  # restored after the test
    try:
        assert main(["warmup", "--json"]) == 0
        _check_the_skip(capsys)
        # named explicitly, it is an input error as before
        assert main(["warmup", "-p", "policy"]) == 2
    finally:
        reset_registry()  # the next test's registry has every plugin again


def _check_the_skip(capsys):
    out, err = capsys.readouterr()
    report = json.loads(out)
    assert [(c["planner"], c["filter"]) for c in report["compiled"]] == [("shortest-path", "occupancy")]
    assert [(s["kind"], s["name"]) for s in report["skipped"]] == [("planner", "policy")]
    assert "path" in report["skipped"][0]["reason"]
    assert "skipped planner policy: " in err
