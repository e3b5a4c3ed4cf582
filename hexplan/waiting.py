"""Waiting while nothing is seen: the run of steps in which the prey neither sees the predator nor gets nearer the goal.

Waiting is a legitimate move while the predator is in view or just out of it; waiting on with no
predator in view and no progress is a stall. :class:`Waiting` counts that run: the episode engine
records its longest (``longest_wait`` in an episode's result), and the built-in planners bound it
(their ``patience`` parameter).
"""

from __future__ import annotations

import numpy as np

from hexplan.components import Observation


class Waiting:
    """The current and longest run of unseen steps without progress towards the goal of ``world``.

    Progress is reaching a cell nearer the goal (in hops) than any before in the episode; seeing the
    predator also ends a run.
    """

    def __init__(self, world):
        self.to_goal = np.asarray(world.distance[:, world.goal])
        self.reset()

    def reset(self) -> None:
        """Start an episode."""
        self.best: int | None = None
        self.run = 0
        self.longest = 0

    def see(self, observation: Observation) -> int:
        """Count ``observation`` (each step's once); the current run."""
        d = int(self.to_goal[observation.prey])
        if self.best is None or 0 <= d < self.best:
            self.best, self.run = d, 0
        elif observation.predator >= 0:
            self.run = 0
        else:
            self.run += 1
            self.longest = max(self.longest, self.run)
        return self.run
