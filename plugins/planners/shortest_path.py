"""The ``shortest-path`` planner: the next hop towards the goal, whatever the predator does.

It is the floor every planner must beat: it ignores the belief and spends no budget.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexplan import BeliefFilter, Budget, Decision, Observation, Problem, hookimpl


@dataclass(frozen=True)
class ShortestPathParams:
    """No parameters: the path comes from the world's next-hop table (the arena's ``paths.tie`` rule)."""


class ShortestPath:
    """Follows ``world.next_hop`` to the goal; stays put when the goal is unreachable."""

    def __init__(self, problem: Problem):
        self.next_hop = problem.world.next_hop
        self.goal = int(problem.world.goal)

    def reset(self, rng: np.random.Generator) -> None:
        pass

    def decide(self, observation: Observation, belief: BeliefFilter, budget: Budget, rng: np.random.Generator) -> Decision:
        nxt = int(self.next_hop[observation.prey, self.goal])
        return Decision(cell=nxt if nxt >= 0 else observation.prey)


def build(problem: Problem, params: ShortestPathParams | None) -> ShortestPath:
    """Straight to the goal along the shortest path."""
    return ShortestPath(problem)


@hookimpl
def register_planners(register):
    register("shortest-path", build, params=ShortestPathParams, help="Next hop to the goal: the floor every planner must beat.")
