"""The sim-deadline transport keeps the episode protocol (hexplan.testing) and drops late decisions."""

import time

from hexplan import Decision
from hexplan.testing import check_transport, make, make_problem

ARENA = {"name": "t", "layout": {"radius": 5}, "obstacles": [20, 21, 30, 31, 32, 45, 46]}


def test_the_episode_protocol():
    problem = make_problem(ARENA)
    report = check_transport(problem, make("transport", "sim-deadline", problem), episodes=3)
    assert report["lockstep"] is False and report["episodes"] == 3


def test_a_late_decision_is_a_fault_and_the_prey_holds():
    problem = make_problem({**ARENA, "plugins": {"sim-deadline": {"deadline_ms": 5.0, "grace_ms": 0.0}}})
    transport = make("transport", "sim-deadline", problem)
    obs = transport.start_episode(0, seed=1)
    nxt = int(problem.world.next_hop[obs.prey, problem.world.goal])
    time.sleep(0.02)
    after = transport.act(Decision(cell=nxt))
    assert after.prey == obs.prey and transport.faults() == {"late_decisions": 1}
