"""The hidden filter keeps the filter contract (hexplan.testing) with the built-in and another predator."""

from hexplan.testing import check_filter, check_planner, make, make_problem

ARENA = {"name": "t", "layout": {"radius": 5}, "obstacles": [20, 21, 30, 31, 32, 45, 46]}


def test_no_mass_where_the_prey_would_see_the_predator():
    for sets in ([], [("rules", "cellworld-2022")], [("predator.speed", 2.0)]):
        problem = make_problem(ARENA, sets)
        report = check_filter(problem, make("filter", "hidden", problem), episodes=4)
        assert report["unseen"] > 0


def test_a_planner_plans_on_it():
    problem = make_problem(ARENA)
    check_planner(problem, make("planner", "tlppo", problem), belief=make("filter", "hidden", problem), decisions=5)
