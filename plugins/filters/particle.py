"""The ``particle`` belief filter: particles of the predator's full state, kept only if consistent.

Each particle is a predator state (for ``reactive``: cell and destination), so the filter tracks
what the predator is heading for, not just where it is. An update moves every particle through one
predator turn with the predator plugin's own kernels (one batched numba call; where the model has a
table turn for the world, :attr:`hexplan.PredatorModel.table`, with that: the same distribution in one
call for the whole batch, ``step: kernel`` to keep ``step``) and rejects those that contradict what the
prey saw:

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

``updates: lab-2022`` follows the lab's 2022 simulator instead (``../shared/reference/lab-2022.md``, "The
belief"): a sighting replaces every particle by the observed state (at the predator's cell, heading for
the prey's); unseen, the survivors are kept as they are (no resampling) and the set is refilled to
its size with at most ``attempts`` tries, each replaying every prey cell since the last sighting (or
a fresh spawn when never seen) and rejected as soon as the predator would see the prey; the episode's
first update advances the spawned particles by one turn with the prey at the start. The set may end
smaller than its size, or empty; :meth:`ParticleFilter.sample` then returns no state and the planners
take the shortest path. The lab also updated its particles right after the prey's move, when the
prey may see the predator before its turn; observations come once per step here, so that update has
no counterpart. ``count: lab-2022`` ties the particles and attempts to the run's branch budget
(:attr:`hexplan.Problem.budget`) by the lab's table (:func:`lab_counts`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np

from hexplan import Observation, Problem, hookimpl
from hexplan.rng import generator_source, stream
from hexplan.rules import capture_args, capture_mask


@dataclass(frozen=True)
class ParticleParams:
    """``particles``: how many predator states. ``rejuvenate``: fraction of the particles replaced by
    fresh consistent ones at each update (robustness to a predator that differs from its model; 0 in
    simulation, where the model is exact).

    ``updates``: ``"hexplan"`` (the module docstring's rules) or ``"lab-2022"`` (the lab's). ``count``:
    ``"fixed"`` (``particles`` and ``attempts``) or ``"lab-2022"`` (both from the run's branch budget,
    :func:`lab_counts`; ``particles`` and ``attempts`` when the run has no branch budget).
    ``attempts``: refill tries of the lab's updates (0: as many as ``particles``).
    ``profile``: ``lab-2022`` sets ``updates`` and ``count`` to the lab's; keys given still win.
    ``step``: how the particles move: ``"table"`` with the predator model's ``table_turns`` where it has
    one for the world (:attr:`hexplan.PredatorModel.table`: the same distribution, faster; survivors
    are then resampled with the kernel stream too), else with its ``step``; ``"kernel"`` always with
    ``step`` (the random stream of hexplan before the table, for replaying older runs).
    """

    PROFILES: ClassVar[dict[str, dict]] = {
        "default": {},
        "lab-2022": {"updates": "lab-2022", "count": "lab-2022", "rejuvenate": 0.0},
    }

    particles: int = 1000
    rejuvenate: float = 0.0
    updates: Literal["hexplan", "lab-2022"] = "hexplan"
    count: Literal["fixed", "lab-2022"] = "fixed"
    attempts: int = 0
    profile: Literal["default", "lab-2022"] = "default"
    step: Literal["table", "kernel"] = "table"

    def __post_init__(self) -> None:
        check_count(self.particles, "particles", MAX_PARTICLES)
        if self.attempts != 0:
            check_count(self.attempts, "attempts (or 0)", MAX_ATTEMPTS)
        if isinstance(self.rejuvenate, bool) or not isinstance(self.rejuvenate, (int, float)) or not 0.0 <= self.rejuvenate <= 1.0:
            raise ValueError(f"rejuvenate must be within [0, 1], got {self.rejuvenate!r}")


def lab_counts(branches: int) -> tuple[int, int]:
    """``(max_particles, attempts)`` of the lab's 2022 simulator for a budget of ``branches`` simulations.

    Its table: 5 -> (5, 5); 10-100 -> (10, N); 200-50,000 -> (N/10, N); 100,000 and more -> (5,000,
    50,000). Budgets between its rows follow the nearest rule: below 10, N and N; up to 100, 10;
    above, N/10 up to 5,000; attempts N up to 50,000.
    """
    n = int(branches)
    if n < 10:
        return max(n, 1), max(n, 1)
    if n <= 100:
        return 10, n
    return min(max(10, n // 10), 5000), min(n, 50_000)


#: The most particles a filter may hold (docs/cli.md, "Input limits"): each is a predator state of a
#: few int32, copied at each resampling; a million is already far beyond what a decision can use.
MAX_PARTICLES = 1_000_000
#: The most refill tries of the lab's updates (its own table stops at 50,000).
MAX_ATTEMPTS = 10_000_000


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
        from hexplan_plugins.filters import _kernels  # numba: when a filter is built, not at start-up

        self._gather, self._resample, self._sample_rows = _kernels.gather_rows, _kernels.resample, _kernels.sample_rows
        self.kernels = _kernels.kernels_for(problem.predator)
        self.table = _kernels.model_table(problem.predator, self.w) if params.step == "table" else _kernels.NO_TABLE
        self.capture = capture_args(problem.capture)
        self.n = int(params.particles)
        self.attempts = int(params.attempts) or self.n
        branches = problem.budget.branches if problem.budget is not None else None
        if params.count == "lab-2022" and branches is not None:
            self.n, self.attempts = lab_counts(branches)
            if params.attempts:
                self.attempts = int(params.attempts)
        self.lab = params.updates == "lab-2022"
        self.count = self.n  # particles held (the lab's updates may hold fewer)
        self._history: list[int] = []  # lab: prey cells since the last sighting
        self._origin: np.ndarray | None = None  # lab: the state at the last sighting (None: never seen)
        self.states = np.zeros((self.n, self.model.state_size), dtype=np.int32)
        self._scratch = np.zeros_like(self.states)
        self._survivors = np.zeros(self.n, dtype=np.int64)
        self._alive = np.zeros(self.n, dtype=np.bool_)
        self._stream = np.ones(2, dtype=np.uint64)
        self.prey = self.world_start = int(problem.world.start)
        self.kept = self.n
        self.refills = 0
        self.depleted = False
        self.warm_up()

    def warm_up(self) -> None:
        """Compile (or load) every kernel an update can call, refills included; cheap to repeat."""
        from hexplan_plugins.filters import _kernels

        _kernels.warm_up(self.kernels, self.w, self.model.params, self.model.state_size, self.capture, replay=self.lab,
                         table=self.table, loops=("spawn_many", "place_many", "propagate"))
        self._sample_rows(self.states, 1, generator_source(np.random.default_rng(0)), self._scratch[:1])

    # -- the protocol ----------------------------------------------------------------------------

    def reset(self, observation: Observation, rng: np.random.Generator) -> None:
        self._stream = stream(rng)
        self.refills = 0
        self.prey = int(observation.prey)
        m = self.model
        self.kernels.spawn_many(self.w, m.params, int(self.prey), self._stream, self.states)
        if self.lab:
            self.count = self.n
            self._history, self._origin = [], None
            # the lab's first step: a null prey move and a predator turn
            self._lab_condition(observation, rng)
            return
        self._condition(observation, rng, advance=False)

    def update(self, observation: Observation, rng: np.random.Generator) -> None:
        self.prey = int(observation.prey)
        if observation.done:
            return  # the episode is over: nothing left to believe
        if self.lab:
            self._lab_condition(observation, rng)
            return
        self._condition(observation, rng, advance=True)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` states drawn uniformly from the particles held (none when the lab's updates lost them all)."""
        if self.count == 0:
            return np.zeros((0, self.model.state_size), dtype=np.int32)
        out = np.empty((int(n), self.model.state_size), dtype=np.int32)
        self._sample_rows(self.states, int(self.count), generator_source(rng), out)  # states[rng.integers(0, count, n)]
        return out

    def probabilities(self) -> np.ndarray:
        counts = np.bincount(self.states[: self.count, 0], minlength=len(self.w.positions))
        return counts / max(self.count, 1)

    def summary(self) -> dict[str, Any]:
        p = self.probabilities()
        nz = p[p > 0]
        best = int(np.argmax(p))
        return {"particles": self.n, "held": int(self.count), "kept": int(self.kept), "depleted": self.depleted, "refills": self.refills,
                "entropy": round(float(-(nz * np.log2(nz)).sum()) + 0.0, 4), "map": best, "p_map": round(float(p[best]), 4)}

    # -- internals -------------------------------------------------------------------------------

    def _condition(self, observation: Observation, rng: np.random.Generator, advance: bool) -> None:
        m = self.model
        code, radius, los = self.capture
        condition = not observation.stale
        seen = int(observation.predator)
        # plain Python scalars: the types the loops were compiled for at construction
        self.kept = int(self.kernels.propagate(self.w, m.params, self.states, int(self.prey), seen, bool(advance),
                                               bool(condition), code, radius, los, self._stream, self._alive, self.table))
        self.depleted = self.kept == 0
        if self.depleted:
            self.refills += 1
            self.states[:] = self._fresh(self.n, seen, condition, rng)
            return
        if self.table.shape[0]:
            # the table's stream already differs from ``step``'s: the kernel stream resamples too (faster)
            if self.kept < self.n:
                self._resample(self.states, self._alive, self.kept, self._stream, self._scratch, self._survivors)
        elif self.kept < self.n:
            survivors = np.flatnonzero(self._alive)
            self._gather(self.states, survivors[rng.integers(0, self.kept, size=self.n)], self._scratch)
        fresh = int(math.floor(self.params.rejuvenate * self.n))
        if fresh > 0:
            self.states[:fresh] = self._fresh(fresh, seen, condition, rng)

    def _lab_condition(self, observation: Observation, rng: np.random.Generator) -> None:
        """The lab's update at the prey's turn (see the module docstring)."""
        m = self.model
        code, radius, los = self.capture
        seen = int(observation.predator)
        if observation.stale:
            return  # no fresh sighting or absence to condition on: the lab's rig never had one
        if seen >= 0:
            self._history = []
            self.kernels.place_many(self.w, m.params, np.full(self.n, seen, dtype=np.int32), int(self.prey),
                                    self._stream, self.states)
            self._origin = self.states[0].copy()
            self.count = self.kept = self.n
            self.depleted = False
            return
        self._history.append(int(self.prey))
        held = self.states[: self.count]
        alive = self._alive[: self.count]
        self.kept = int(self.kernels.propagate(self.w, m.params, held, int(self.prey), -1, True, True, code, radius, los,
                                               self._stream, alive, self.table))
        survivors = np.flatnonzero(alive)
        self.states[: self.kept] = held[survivors]
        origin = self._origin if self._origin is not None else self.states[0].copy()
        start = int(self.world_start)
        self.count = int(self.kernels.replay(self.w, m.params, origin, self._origin is None, start,
                                             np.array(self._history, dtype=np.int32), code, radius, los, self._stream,
                                             self.states, self.kept, self.attempts))
        self.depleted = self.count == 0
        self.refills += self.count > self.kept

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
