"""The wanderer keeps the predator contract (hexplan.testing) and plays in hexplan's world."""

from hexplan.testing import check_filter, check_predator, make, make_problem

ARENA = {"name": "t", "layout": {"radius": 5}, "obstacles": [20, 21, 30, 31, 32, 45, 46], "predator": {"plugin": "wanderer"}}


def test_kernels_and_transition_agree():
    for speed in (0.4, 1.0, 1.5):
        report = check_predator(make_problem(ARENA, [("predator.speed", speed)]))
        assert len(report["transition"]) == 6


def test_filters_track_it():
    problem = make_problem(ARENA, [("plugins.wanderer.stay", 0.3)])
    check_filter(problem, make("filter", "occupancy", problem))
