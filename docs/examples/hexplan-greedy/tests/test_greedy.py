"""The greedy planner keeps the planner contract (hexplan.testing)."""

from hexplan.testing import FixedBelief, ScriptedBelief, check_planner, make, make_problem

ARENA = {"name": "t", "layout": {"radius": 5}, "obstacles": [20, 21, 30, 31, 32, 45, 46]}


def test_legal_moves_inside_the_budget():
    problem = make_problem(ARENA)
    check_planner(problem, make("planner", "greedy", problem))


def test_it_steps_away_from_a_predator_it_sees():
    import numpy as np

    from hexplan import Budget, Observation

    problem = make_problem(ARENA)
    w = problem.world
    start = int(w.start)
    towards = int(w.next_hop[start, w.goal])
    planner = make("planner", "greedy", problem)
    belief = ScriptedBelief(problem, [[towards]])
    decision = planner.decide(Observation(step=0, prey=start, predator=towards), belief, Budget(branches=1),
                              np.random.default_rng(0))
    assert decision.cell != towards
    assert FixedBelief(problem, [towards]).probabilities()[towards] == 1.0
