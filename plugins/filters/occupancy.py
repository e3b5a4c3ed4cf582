"""The ``occupancy`` belief filter: a probability for every cell, propagated and conditioned on sight.

The belief is over the predator's *cell* only. One predator turn moves each cell's mass by the
distribution of where a plausible state at that cell (the model's ``place``: pursuing a prey it sees,
else a fresh destination) ends after its ``moves`` sub-steps; mass that catches the prey is dropped
(the episode went on). That distribution comes from the predator plugin's own kernels in one of two
ways:

- **exact** (``exact: true``, the default, when the model has one): the predator plugin's own exact
  turn, :attr:`hexplan.PredatorModel.transition` (for ``reactive``, an enumeration of every branch of
  its kernels with the rows out of the prey's reach cached per world: well under a millisecond an
  update on 331 cells);
- **sampled** (a model without one, or ``exact: false``): ``samples`` draws of the kernels per cell,
  in a move table per prey cell (kept, ``cache`` of them), each row drawn only when its cell first has mass.

Forgetting the destination makes the filter approximate where the particle filter is exact: a
wandering predator keeps its heading, while a fresh destination each turn spreads the belief more
than the truth does. ``mix`` of the mass diffuses to neighbouring cells each turn so that a move the
model does not predict never gets probability zero. Conditioning on sight is exact: seen at X is all
mass at X; unseen zeroes every cell the prey sees. When nothing is left, the belief restarts uniform
over the consistent cells (never an error).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from hexplan import Observation, Problem, hookimpl
from hexplan.rng import stream
from hexplan.rules import capture_args, capture_mask
from hexplan_plugins.filters.particle import check_count, consistent_cells


@dataclass(frozen=True)
class OccupancyParams:
    """``samples``: kernel draws per cell for each prey cell's move table (sampled tables). ``mix``:
    fraction of the mass diffused to neighbours each turn (support for moves the model does not
    predict). ``cache``: prey cells whose move tables are kept. ``spawn_samples``: draws of the spawn
    kernel for the initial belief. ``exact``: the predator model's exact turn distribution when it has one
    (``PredatorModel.transition``; false: sampled tables whatever the model)."""

    samples: int = 16
    mix: float = 0.02
    cache: int = 512
    spawn_samples: int = 4096
    exact: bool = True

    def __post_init__(self) -> None:
        for name, most in (("samples", MAX_SAMPLES), ("cache", MAX_CACHE), ("spawn_samples", MAX_SAMPLES)):
            check_count(getattr(self, name), name, most)
        if isinstance(self.mix, bool) or not isinstance(self.mix, (int, float)) or not 0.0 <= self.mix <= 1.0:
            raise ValueError(f"mix must be within [0, 1], got {self.mix!r}")
        if not isinstance(self.exact, bool):
            raise ValueError(f"exact must be true or false, got {self.exact!r}")


#: Upper limits of the occupancy filter's counts (docs/cli.md, "Input limits"): kernel draws per cell
#: (one table is cells x samples) and move tables kept.
MAX_SAMPLES = 100_000
MAX_CACHE = 100_000


class OccupancyFilter:
    """A :class:`hexplan.BeliefFilter` over cells (see the module docstring)."""

    def __init__(self, problem: Problem, params: OccupancyParams):
        self.problem = problem
        self.params = params
        self.w = problem.world.arrays()
        self.model = problem.predator
        from hexplan_plugins.filters._kernels import kernels_for  # numba: when a filter is built, not at start-up

        self.kernels = kernels_for(problem.predator)
        self.capture = capture_args(problem.capture)
        self.size = len(self.w.positions)
        self.cells = np.ascontiguousarray(self.w.free_cells, dtype=np.int32)
        self.belief = np.zeros(self.size)
        self._cdf, self._cdf_of = self.belief, None  # sample()'s cumulative belief, and the belief it is of
        self.prey = int(problem.world.start)
        self.restarts = 0
        self.surprises = 0
        # sampled tables, per prey cell: end cells (-1: a capture), rows drawn so far, most sub-steps
        self._tables: OrderedDict[int, tuple[np.ndarray, np.ndarray, list[int]]] = OrderedDict()
        self._stream = np.ones(2, dtype=np.uint64)
        # one hop of diffusion: each cell's mass shared equally between itself and its free neighbours
        nb = self.w.neighbours
        self._hop_src = np.concatenate([self.cells] + [self.cells[nb[self.cells, k] >= 0] for k in range(6)])
        self._hop_dst = np.concatenate([self.cells] + [nb[self.cells, k][nb[self.cells, k] >= 0] for k in range(6)])
        self._hop_w = 1.0 / (1 + (nb >= 0).sum(axis=1))[self._hop_src]
        # the predator plugin's exact turn for this world (its rows computed now), if it has one
        make = self.model.transition if params.exact else None
        self.transition = make(self.model, self.w, self.capture) if make is not None else None
        self.exact = self.transition is not None
        self.warm_up()

    def warm_up(self) -> None:
        """Compile (or load) every kernel an episode will call, so that no update pays for it.

        Done at construction (where the exact turn, if any, was built for the world); cheap to repeat.
        """
        from hexplan_plugins.filters import _kernels

        loops = ("spawn_many", "place_many") + (() if self.exact else ("turn_outcomes",))
        _kernels.warm_up(self.kernels, self.w, self.model.params, self.model.state_size, self.capture, loops=loops)

    # -- the protocol ----------------------------------------------------------------------------

    def reset(self, observation: Observation, rng: np.random.Generator) -> None:
        self._stream = stream(rng)
        self._tables.clear()
        self.restarts = 0
        self.surprises = 0
        self.prey = int(observation.prey)
        m = self.model
        states = np.zeros((int(self.params.spawn_samples), m.state_size), dtype=np.int32)
        self.kernels.spawn_many(self.w, m.params, int(self.prey), self._stream, states)
        self.belief = np.bincount(states[:, 0], minlength=self.size).astype(np.float64)
        self.belief /= self.belief.sum()
        self._condition(observation)

    def update(self, observation: Observation, rng: np.random.Generator) -> None:
        self.prey = int(observation.prey)
        if observation.done:
            return
        if self.exact:
            moved = self.transition.turn(self.belief, self.prey)
            most = self.transition.reach
        else:
            moved, most = self._turn_sampled(self.prey)
        if self.params.mix > 0:
            spread = self.belief
            for _ in range(max(most, 1)):
                spread = np.bincount(self._hop_dst, weights=spread[self._hop_src] * self._hop_w, minlength=self.size)
            spread = spread * ~capture_mask(self.w, self.prey, *self.capture)
            moved = (1.0 - self.params.mix) * moved + self.params.mix * spread
        self.belief = moved
        self._condition(observation)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        # rng.choice(size, n, p=belief) draws exactly this, after checking p and building its cdf at
        # every call (most of a sample's time): the cdf is kept until the belief changes
        if self._cdf_of is not self.belief:
            self._cdf = self.belief.cumsum()
            self._cdf /= self._cdf[-1]
            self._cdf_of = self.belief
        cells = self._cdf.searchsorted(rng.random(int(n)), side="right").astype(np.int32)
        states = np.zeros((int(n), self.model.state_size), dtype=np.int32)
        self.kernels.place_many(self.w, self.model.params, cells, int(self.prey), stream(rng), states)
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

    def _turn_sampled(self, prey: int) -> tuple[np.ndarray, int]:
        """The sampled turn of the belief and the most sub-steps drawn; rows are drawn as cells get mass."""
        ends, drawn, most = self._table(prey)
        b = self.belief[self.cells]
        rows = np.flatnonzero(b > 0)
        todo = rows[~drawn[rows]]
        if todo.size:
            m = self.model
            code, radius, los = self.capture
            fresh = np.zeros((todo.size, ends.shape[1]), dtype=np.int32)
            k = self.kernels.turn_outcomes(self.w, m.params, self.cells[todo], int(prey), int(m.state_size),
                                           code, radius, los, self._stream, fresh)
            ends[todo] = fresh
            drawn[todo] = True
            most[0] = max(most[0], int(k))
        e = ends[rows]
        ok = e >= 0
        weights = np.broadcast_to((b[rows] / ends.shape[1])[:, None], e.shape)
        return np.bincount(e[ok], weights=weights[ok], minlength=self.size), most[0]

    def _table(self, prey: int) -> tuple[np.ndarray, np.ndarray, list[int]]:
        """Prey cell ``prey``'s move table: end cells per free cell and draw, rows drawn, most sub-steps."""
        hit = self._tables.get(prey)
        if hit is not None:
            self._tables.move_to_end(prey)
            return hit
        entry = (np.full((len(self.cells), int(self.params.samples)), -1, dtype=np.int32),
                 np.zeros(len(self.cells), dtype=bool), [0])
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
    """A probability over cells, moved by the predator's per-cell move distribution (exact when the model has a ``transition``)."""
    return OccupancyFilter(problem, params)


@hookimpl
def register_filters(register):
    register("occupancy", build, params=OccupancyParams, help="A probability over cells, propagated with the predator's kernels and conditioned on sight.")
