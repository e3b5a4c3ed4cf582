"""The ``particle`` belief filter: particles of the predator's full state, kept only if consistent.

Each particle is a predator state (for ``reactive``: cell and destination), so the filter tracks
what the predator is heading for, not just where it is. An update moves every particle through one
predator turn with the predator plugin's own kernels (one batched numba call) and rejects those
that contradict what the prey saw:

- the prey saw the predator at X: the particle must be at X;
- the prey did not see it: the particle must be out of the prey's sight;
- the episode goes on: no particle may have caught the prey (at the prey's move or any sub-step).

Survivors are resampled uniformly back to ``particles``. When none survives (the model was wrong, or
the predator did something improbable) the filter refills from every cell consistent with the
observation, with a plausible internal state from the model's ``place`` kernel: depletion is recorded
in :meth:`ParticleFilter.summary`, never an error. A stale observation (lost tracking, real-time
transports) only rules out captures.

The batch loops are compiled for the model at construction (:meth:`ParticleFilter.warm_up`), the
refill path's included, so that no update of an episode waits for numba.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hexplan import Observation, Problem, hookimpl
from hexplan.rng import stream
from hexplan.rules import capture_args, capture_mask
from hexplan_plugins.filters import _kernels
from hexplan_plugins.filters._kernels import kernels_for


@dataclass(frozen=True)
class ParticleParams:
    """``particles``: how many predator states. ``rejuvenate``: fraction of the particles replaced by
    fresh consistent ones at each update (robustness to a predator that differs from its model; 0 in
    simulation, where the model is exact)."""

    particles: int = 1000
    rejuvenate: float = 0.0

    def __post_init__(self) -> None:
        check_count(self.particles, "particles", MAX_PARTICLES)
        if isinstance(self.rejuvenate, bool) or not isinstance(self.rejuvenate, (int, float)) or not 0.0 <= self.rejuvenate <= 1.0:
            raise ValueError(f"rejuvenate must be within [0, 1], got {self.rejuvenate!r}")


#: The most particles a filter may hold (docs/cli.md, "Input limits"): each is a predator state of a
#: few int32, copied at each resampling; a million is already far beyond what a decision can use.
MAX_PARTICLES = 1_000_000


def check_count(value: object, name: str, most: int) -> None:
    """A ``ValueError`` (a located issue, via the params dataclass) unless ``value`` is an int in [1, most]."""
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= most:
        raise ValueError(f"{name} must be a whole number from 1 to {most:,}, got {value!r}")


def consistent_cells(w, prey: int, seen: int, condition: bool, capture: tuple[int, float, bool]) -> np.ndarray:
    """Cells where the predator may be given an observation (never empty while a free cell exists)."""
    if condition and seen >= 0:
        return np.array([seen], dtype=np.int32)
    free = np.zeros(len(w.positions), dtype=bool)
    free[w.free_cells] = True
    ok = free & ~capture_mask(w, prey, *capture)
    if condition:
        hidden = ok & ~w.visible[prey]
        if hidden.any():
            return np.flatnonzero(hidden).astype(np.int32)
    # an impossible observation (the predator unseen in an open field): fall back on what is left
    return np.flatnonzero(ok if ok.any() else free).astype(np.int32)


class ParticleFilter:
    """A :class:`hexplan.BeliefFilter` of predator states (see the module docstring)."""

    def __init__(self, problem: Problem, params: ParticleParams):
        self.problem = problem
        self.params = params
        self.w = problem.world.arrays()
        self.model = problem.predator
        self.kernels = kernels_for(problem.predator)
        self.capture = capture_args(problem.capture)
        self.n = int(params.particles)
        self.states = np.zeros((self.n, self.model.state_size), dtype=np.int32)
        self._alive = np.zeros(self.n, dtype=np.bool_)
        self._stream = np.ones(2, dtype=np.uint64)
        self.prey = int(problem.world.start)
        self.kept = self.n
        self.refills = 0
        self.depleted = False
        self.warm_up()

    def warm_up(self) -> None:
        """Compile (or load) every kernel an update can call, refills included; cheap to repeat."""
        _kernels.warm_up(self.kernels, self.w, self.model.params, self.model.state_size, self.capture)

    # -- the protocol ----------------------------------------------------------------------------

    def reset(self, observation: Observation, rng: np.random.Generator) -> None:
        self._stream = stream(rng)
        self.refills = 0
        self.prey = int(observation.prey)
        m = self.model
        self.kernels.spawn_many(self.w, m.params, int(self.prey), self._stream, self.states)
        self._condition(observation, rng, advance=False)

    def update(self, observation: Observation, rng: np.random.Generator) -> None:
        self.prey = int(observation.prey)
        if observation.done:
            return  # the episode is over: nothing left to believe
        self._condition(observation, rng, advance=True)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return self.states[rng.integers(0, self.n, size=n)].copy()

    def probabilities(self) -> np.ndarray:
        return np.bincount(self.states[:, 0], minlength=len(self.w.positions)) / self.n

    def summary(self) -> dict[str, Any]:
        p = self.probabilities()
        nz = p[p > 0]
        best = int(np.argmax(p))
        return {"particles": self.n, "kept": int(self.kept), "depleted": self.depleted, "refills": self.refills,
                "entropy": round(float(-(nz * np.log2(nz)).sum()) + 0.0, 4), "map": best, "p_map": round(float(p[best]), 4)}

    # -- internals -------------------------------------------------------------------------------

    def _condition(self, observation: Observation, rng: np.random.Generator, advance: bool) -> None:
        m = self.model
        code, radius, los = self.capture
        condition = not observation.stale
        seen = int(observation.predator)
        # plain Python scalars: the types the loops were compiled for at construction
        self.kept = int(self.kernels.propagate(self.w, m.params, self.states, int(self.prey), seen, bool(advance),
                                               bool(condition), code, radius, los, self._stream, self._alive))
        self.depleted = self.kept == 0
        if self.depleted:
            self.refills += 1
            self.states[:] = self._fresh(self.n, seen, condition, rng)
            return
        survivors = np.flatnonzero(self._alive)
        if self.kept < self.n:
            self.states[:] = self.states[survivors[rng.integers(0, self.kept, size=self.n)]]
        fresh = int(math.floor(self.params.rejuvenate * self.n))
        if fresh > 0:
            self.states[:fresh] = self._fresh(fresh, seen, condition, rng)

    def _fresh(self, n: int, seen: int, condition: bool, rng: np.random.Generator) -> np.ndarray:
        cells = consistent_cells(self.w, self.prey, seen, condition, self.capture)
        chosen = cells[rng.integers(0, len(cells), size=n)].astype(np.int32)
        out = np.zeros((n, self.model.state_size), dtype=np.int32)
        self.kernels.place_many(self.w, self.model.params, chosen, int(self.prey), self._stream, out)
        return out


def build(problem: Problem, params: ParticleParams) -> ParticleFilter:
    """Particles of the predator's state, propagated with its kernels, rejected on contradiction."""
    return ParticleFilter(problem, params)


@hookimpl
def register_filters(register):
    register("particle", build, params=ParticleParams, help="Particles of the predator's cell and destination, rejected when inconsistent with what the prey saw.")
