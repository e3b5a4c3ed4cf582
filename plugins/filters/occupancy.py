"""The ``occupancy`` belief filter: a probability for every cell, propagated and conditioned with numpy.

The belief is over the predator's *cell* only. One predator turn is the move distribution the
predator plugin's own kernels give from each cell: ``samples`` draws per cell, each from a plausible
state at that cell (the model's ``place``: pursuing a prey it sees, else a fresh destination), run
through ``moves`` sub-steps; draws that catch the prey are dropped (the episode went on). These
move tables depend only on the prey's cell, so they are estimated once per prey cell and kept.

Forgetting the destination makes the filter approximate where the particle filter is exact: a
wandering predator keeps its heading, while a fresh destination each turn spreads the belief more
than the truth does. ``mix`` of the mass diffuses to neighbouring cells each turn so that a move the
sampled tables missed never gets probability zero. Conditioning on sight is exact: seen at X is all
mass at X; unseen zeroes every cell the prey sees. When nothing is left, the belief restarts uniform
over the consistent cells (never an error).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from hexplan import ConfigError, Issue, Observation, Problem, hookimpl
from hexplan.rng import stream
from hexplan.rules import capture_args, capture_mask
from hexplan_plugins.filters._kernels import kernels_for
from hexplan_plugins.filters.particle import consistent_cells


@dataclass(frozen=True)
class OccupancyParams:
    """``samples``: kernel draws per cell for each prey cell's move table. ``mix``: fraction of the mass
    diffused to neighbours each turn (support for unsampled moves). ``cache``: prey cells whose move
    tables are kept. ``spawn_samples``: draws of the spawn kernel for the initial belief."""

    samples: int = 16
    mix: float = 0.02
    cache: int = 512
    spawn_samples: int = 4096


class OccupancyFilter:
    """A :class:`hexplan.BeliefFilter` over cells (see the module docstring)."""

    def __init__(self, problem: Problem, params: OccupancyParams):
        self.problem = problem
        self.params = params
        self.w = problem.world.arrays()
        self.model = problem.predator
        self.kernels = kernels_for(problem.predator)
        self.capture = capture_args(problem.capture)
        self.size = len(self.w.positions)
        self.cells = np.ascontiguousarray(self.w.free_cells, dtype=np.int32)
        self.belief = np.zeros(self.size)
        self.prey = int(problem.world.start)
        self.restarts = 0
        self.surprises = 0
        self._tables: OrderedDict[int, tuple[np.ndarray, np.ndarray, int]] = OrderedDict()
        self._stream = np.ones(2, dtype=np.uint64)
        # one hop of diffusion: each cell's mass shared equally between itself and its free neighbours
        nb = self.w.neighbours
        self._hop_src = np.concatenate([self.cells] + [self.cells[nb[self.cells, k] >= 0] for k in range(6)])
        self._hop_dst = np.concatenate([self.cells] + [nb[self.cells, k][nb[self.cells, k] >= 0] for k in range(6)])
        self._hop_w = 1.0 / (1 + (nb >= 0).sum(axis=1))[self._hop_src]

    # -- the protocol ----------------------------------------------------------------------------

    def reset(self, observation: Observation, rng: np.random.Generator) -> None:
        self._stream = stream(rng)
        self._tables.clear()
        self.restarts = 0
        self.surprises = 0
        self.prey = int(observation.prey)
        m = self.model
        states = np.zeros((int(self.params.spawn_samples), m.state_size), dtype=np.int32)
        self.kernels.spawn_many(self.w, m.params, self.prey, self._stream, states)
        self.belief = np.bincount(states[:, 0], minlength=self.size).astype(np.float64)
        self.belief /= self.belief.sum()
        self._condition(observation)

    def update(self, observation: Observation, rng: np.random.Generator) -> None:
        self.prey = int(observation.prey)
        if observation.done:
            return
        ends, weights, most = self._table(self.prey)
        b = self.belief[self.cells]
        moved = np.bincount(ends, weights=np.repeat(b, ends.size // len(self.cells)) * weights, minlength=self.size)
        if self.params.mix > 0:
            spread = self.belief
            for _ in range(max(most, 1)):
                spread = np.bincount(self._hop_dst, weights=spread[self._hop_src] * self._hop_w, minlength=self.size)
            spread = spread * ~capture_mask(self.w, self.prey, *self.capture)
            moved = (1.0 - self.params.mix) * moved + self.params.mix * spread
        self.belief = moved
        self._condition(observation)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        cells = rng.choice(self.size, size=n, p=self.belief).astype(np.int32)
        states = np.zeros((n, self.model.state_size), dtype=np.int32)
        self.kernels.place_many(self.w, self.model.params, cells, self.prey, stream(rng), states)
        return states

    def probabilities(self) -> np.ndarray:
        return self.belief.copy()

    def summary(self) -> dict[str, Any]:
        p = self.belief
        nz = p[p > 0]
        best = int(np.argmax(p))
        return {"support": int(nz.size), "restarts": self.restarts, "surprises": int(self.surprises), "entropy": round(float(-(nz * np.log2(nz)).sum()) + 0.0, 4),
                "map": best, "p_map": round(float(p[best]), 4)}

    # -- internals -------------------------------------------------------------------------------

    def _table(self, prey: int) -> tuple[np.ndarray, np.ndarray, int]:
        """For prey cell ``prey``: flat end cells, their weights (1/samples, 0 for captures) and max sub-steps."""
        hit = self._tables.get(prey)
        if hit is not None:
            self._tables.move_to_end(prey)
            return hit
        m = self.model
        code, radius, los = self.capture
        samples = int(self.params.samples)
        ends = np.zeros((len(self.cells), samples), dtype=np.int32)
        most = self.kernels.turn_outcomes(self.w, m.params, self.cells, prey, m.state_size, code, radius, los, self._stream, ends)
        flat = ends.ravel()
        weights = np.where(flat >= 0, 1.0 / samples, 0.0)
        entry = (np.where(flat >= 0, flat, 0), weights, int(most))
        self._tables[prey] = entry
        while len(self._tables) > max(1, int(self.params.cache)):
            self._tables.popitem(last=False)
        return entry

    def _condition(self, observation: Observation) -> None:
        code, radius, los = self.capture
        b = self.belief * ~capture_mask(self.w, self.prey, code, radius, los)
        if not observation.stale:
            if observation.predator >= 0:
                self.surprises += b[observation.predator] <= 0  # the sighting was not predicted
                b = np.zeros(self.size)
                b[observation.predator] = 1.0
            else:
                b = b * ~self.w.visible[self.prey]
        total = b.sum()
        if total <= 0:
            self.restarts += 1
            b = np.zeros(self.size)
            b[consistent_cells(self.w, self.prey, int(observation.predator), not observation.stale, self.capture)] = 1.0
            total = b.sum()
        self.belief = b / total


def build(problem: Problem, params: OccupancyParams) -> OccupancyFilter:
    """A probability over cells, moved by the predator's kernels' per-cell move distribution."""
    issues = []
    where = problem.arena.source or "<arena>"
    for key, ok, want in (
        ("samples", isinstance(params.samples, int) and params.samples >= 1, "an integer >= 1"),
        ("mix", isinstance(params.mix, (int, float)) and 0.0 <= params.mix <= 1.0, "within [0, 1]"),
        ("cache", isinstance(params.cache, int) and params.cache >= 1, "an integer >= 1"),
        ("spawn_samples", isinstance(params.spawn_samples, int) and params.spawn_samples >= 1, "an integer >= 1"),
    ):
        if not ok:
            issues.append(Issue(where, 0, 0, f"plugins.occupancy.{key}", f"must be {want}, got {getattr(params, key)!r}"))
    if issues:
        raise ConfigError(issues)
    return OccupancyFilter(problem, params)


@hookimpl
def register_filters(register):
    register("occupancy", build, params=OccupancyParams, help="A probability over cells, propagated with the predator's kernels and conditioned on sight.")
