"""A belief filter that knows only where the predator cannot be: a uniform belief over a reachable set.

A complete filter plugin, in numpy alone. The support is the set of free cells the predator could
occupy: the seen cell when the prey sees it; otherwise the cells within ``reach`` hops of the last
support (``reach``: a bound on the predator's cells per turn) minus those the prey sees and those from
which it would have caught the prey. The belief is uniform over that support. States are drawn with
the predator's ``place`` kernel, so any predator plugin works.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

import hexplan
from hexplan.rng import stream
from hexplan.rules import capture_args, capture_mask


@dataclass(frozen=True)
class HiddenParams:
    """``reach``: hops the predator may cover in one turn (default from the arena: ceil(predator.speed))."""

    reach: int = 0


class HiddenFilter:
    def __init__(self, problem: hexplan.Problem, params: HiddenParams):
        self.problem = problem
        self.w = problem.world.arrays()
        self.capture = capture_args(problem.capture)
        self.reach = params.reach or max(1, math.ceil(problem.arena.predator.speed))
        self.free = problem.world.free.copy()
        self.support = self.free.copy()
        self.prey = int(problem.world.start)

    def _condition(self, obs: hexplan.Observation) -> None:
        self.prey = obs.prey
        if obs.predator != hexplan.NO_CELL:
            self.support = np.zeros_like(self.free)
            self.support[obs.predator] = True
            return
        hidden = self.free & ~self.w.visible[obs.prey] & ~capture_mask(self.w, obs.prey, *self.capture)
        hidden[obs.prey] = False
        kept = self.support & hidden
        # an observation the support cannot explain (a model mismatch): anything hidden will do
        self.support = kept if kept.any() else hidden if hidden.any() else self.free.copy()

    def reset(self, observation: hexplan.Observation, rng: np.random.Generator) -> None:
        cells = self.w.spawn_cells if len(self.w.spawn_cells) else self.w.free_cells
        self.support = np.zeros_like(self.free)
        self.support[cells] = True
        self._condition(observation)

    def update(self, observation: hexplan.Observation, rng: np.random.Generator) -> None:
        d = self.problem.world.distance[self.support]  # rows: cells of the support
        grown = ((d >= 0) & (d <= self.reach)).any(axis=0)
        self.support = grown & self.free
        self._condition(observation)

    def probabilities(self) -> np.ndarray:
        return self.support / self.support.sum()

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        m = self.problem.predator
        cells = rng.choice(np.flatnonzero(self.support), size=int(n))
        states = np.zeros((int(n), m.state_size), dtype=np.int32)
        if m.place is None:
            states[:] = cells[:, None]
            return states
        s = stream(rng)
        for row, cell in zip(states, cells):
            m.place(self.w, m.params, int(cell), self.prey, s, row)
        return states

    def summary(self) -> dict[str, Any]:
        return {"support": int(self.support.sum())}


@hexplan.hookimpl
def register_filters(register):
    register("hidden", HiddenFilter, params=HiddenParams, help="Uniform over the cells the predator could be in (example plugin).")
