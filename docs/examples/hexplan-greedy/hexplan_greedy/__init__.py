"""A greedy planner: step towards the goal, but never next to a predator the prey can see.

A complete hexplan plugin: one planner with its own parameters, registered through the
``hexplan`` entry-point group. It uses only the public API (``hexplan.*``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

import hexplan


@dataclass(frozen=True)
class GreedyParams:
    """``safety``: hop distance to a seen predator below which a move is refused."""

    safety: int = 3


class GreedyPlanner:
    def __init__(self, problem: hexplan.Problem, params: GreedyParams):
        self.world = problem.world
        self.params = params

    def reset(self, rng: np.random.Generator) -> None:
        pass

    def decide(self, observation, belief, budget, rng):
        t0 = time.perf_counter()
        world, here = self.world, observation.prey
        moves = [here] + [int(c) for c in world.neighbours[here] if c >= 0]
        goal_dist = world.distance[moves, world.goal].astype(float)
        score = -goal_dist
        if observation.predator != hexplan.NO_CELL:
            threat = world.distance[moves, observation.predator].astype(float)
            score = np.where(threat < self.params.safety, score - 100.0 + threat, score)
        best = moves[int(np.argmax(score))]
        # no sampled branches: it scores its moves once (a Decision's branches are what the budget counts)
        return hexplan.Decision(cell=best, branches=0, elapsed_ms=(time.perf_counter() - t0) * 1e3)


@hexplan.hookimpl
def register_planners(register):
    register("greedy", GreedyPlanner, params=GreedyParams, help="Greedy escape towards the goal (example plugin).")
