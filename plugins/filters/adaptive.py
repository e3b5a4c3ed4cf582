"""The ``adaptive`` belief filter: particles of the predator's state *and* of its uncertain parameters.

The planners' model of the predator (``model.predator:``) is an assumption; this filter learns two of
its keys, ``speed`` and ``randomness``, from what the prey sees. Each particle is a predator state (as
in ``particle``) with an index into a grid of parameter rows: the model's predator built again at every
(speed, randomness) of the grid (``plugins.adaptive.speeds`` x ``plugins.adaptive.randomness``), with
every other key the model's. An update moves each particle one predator turn with *its own row*
(the particles grouped by row, one batched call of the predator's kernels per row) and rejects those
that contradict the observation, exactly as ``particle`` does; the survivors, resampled, carry their
rows with them. So the rows that explain what was seen survive more often and the row marginal of the
particles is the posterior over the grid (a bootstrap filter of the pair: state and parameters).

Two things keep it from collapsing on one row too early, and let it follow a predator that changes:

- ``jitter``: after each update, each particle moves with that probability to a neighbouring grid
  row (one step of speed or of randomness, at random; a move off the grid stays);
- ``floor``: the prior of each episode mixes that share of the uniform distribution over the grid.

Across episodes (``carry: true``): when an episode ends (:meth:`AdaptiveFilter.end_episode`, which
the agent calls), the particles' row marginal becomes the next episode's prior (mixed with ``floor``).
This is the only state kept across episodes; it depends on nothing but the episodes the filter saw,
in order, so a run (``hexplan run``, :class:`hexplan.Session`) is reproducible from its seed. A sweep
plays a point's episodes in chunks, one filter per chunk: under a sweep use ``carry: false`` (each
episode starts from the uniform prior), or the results depend on the chunking.

Planners get each sampled state's own parameter row through :meth:`AdaptiveFilter.sample_with_params`
(:class:`hexplan.BeliefFilter`); a planner that does not ask (``shortest-path``, TLPPO's
``search: lab-2022``) samples states with :meth:`sample` and plays the model's fixed parameters.

What was learned is in :meth:`summary` (each step of the episode log) and in the episode's result
(``belief`` of the log's ``end`` record, ``hexplan run --json``'s ``results``): the posterior mean and
95% interval (on the grid) of the speed and the randomness.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from hexplan import Observation, Problem, hookimpl
from hexplan.errors import InputError
from hexplan.rng import stream
from hexplan_plugins.filters.particle import MAX_PARTICLES, ParticleFilter, ParticleParams, check_count, consistent_cells

#: The most grid rows (speeds x randomness): each row is a group of particles moved by its own call.
MAX_ROWS = 400
#: The fastest speed a grid may hold, in cells per prey step (a turn of the ``reactive`` predator takes
#: ceil(speed) sub-steps; beyond a few the arena is crossed in one turn).
MAX_SPEED = 10.0


def _grid_axis(values: Any, name: str, low: float, high: float, low_open: bool) -> None:
    if not isinstance(values, (tuple, list)) or not values:
        raise ValueError(f"{name} must be a non-empty list of numbers, got {values!r}")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or (v <= low if low_open else v < low) or v > high:
            raise ValueError(f"{name}: every value must be {'above' if low_open else 'at least'} {low} and at most {high}, "
                             f"got {v!r}")
    if len(set(values)) != len(values):
        raise ValueError(f"{name}: the values must be distinct, got {list(values)}")


@dataclass(frozen=True)
class AdaptiveParams:
    """``speeds`` (cells per prey step) and ``randomness``: the grid of the predator's parameters the
    filter learns over (every pair of the two). ``particles``: how many (state, row) particles.
    ``jitter``: each particle's chance per update of moving to a neighbouring grid row. ``carry``: the
    posterior at an episode's end is the next episode's prior. ``floor``: share of the uniform
    distribution mixed into each episode's prior. ``rejuvenate`` and ``step``: as ``particle``'s.

    ``jitter`` and ``floor`` (0.005 each) were chosen among (0.02, 0.02), (0.005, 0.005) and (0, 0) on
    seeds 1000 onwards (POMCP, 21_05, the world at speed 0.6, docs/fitting.md); without either the
    posterior collapses on one row for good, however wrong.
    """

    speeds: tuple[float, ...] = (0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
    randomness: tuple[float, ...] = (0.0, 0.05, 0.1, 0.2, 0.3)
    particles: int = 2000
    jitter: float = 0.005
    carry: bool = True
    floor: float = 0.005
    rejuvenate: float = 0.0
    step: Literal["table", "kernel"] = "table"

    def __post_init__(self) -> None:
        _grid_axis(self.speeds, "speeds", 0.0, MAX_SPEED, True)
        _grid_axis(self.randomness, "randomness", 0.0, 1.0, False)
        rows = len(self.speeds) * len(self.randomness)
        if rows > MAX_ROWS:
            raise ValueError(f"the grid has {rows} rows (speeds x randomness): at most {MAX_ROWS}")
        check_count(self.particles, "particles", MAX_PARTICLES)
        for name in ("jitter", "floor", "rejuvenate"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be within [0, 1], got {v!r}")


def _marginal(p: np.ndarray, values: np.ndarray, confidence: float = 0.95) -> dict[str, Any]:
    """Mean and central interval (grid values) of a distribution ``p`` over sorted ``values``."""
    cdf = np.cumsum(p)
    tail = (1.0 - confidence) / 2.0
    lo = values[min(int(np.searchsorted(cdf, tail - 1e-12, side="right")), len(values) - 1)]
    hi = values[min(int(np.searchsorted(cdf, 1.0 - tail - 1e-12, side="left")), len(values) - 1)]
    return {"mean": round(float(p @ values), 4), "interval": [float(lo), float(hi)]}


class AdaptiveFilter(ParticleFilter):
    """A :class:`hexplan.BeliefFilter` over predator states and parameter rows (see the module docstring)."""

    def __init__(self, problem: Problem, params: AdaptiveParams):
        self.adapt = params
        super().__init__(problem, ParticleParams(particles=params.particles, rejuvenate=params.rejuvenate, step=params.step))
        self.speeds = np.array(sorted(params.speeds), dtype=np.float64)
        self.randomness = np.array(sorted(params.randomness), dtype=np.float64)
        self.table_params, self.tables = self._grid(problem)
        rows = len(self.table_params)
        self.uniform = np.full(rows, 1.0 / rows)
        self.prior = self.uniform.copy()
        self.episodes = 0  # episodes whose posterior the prior holds
        self.rows = np.zeros(self.n, dtype=np.int64)
        # each row's grid neighbours (speed -1/+1, randomness -1/+1; itself off the grid), for the jitter
        ns, nr = len(self.speeds), len(self.randomness)
        i, j = np.divmod(np.arange(rows), nr)
        self.neighbours = np.stack([np.maximum(i - 1, 0) * nr + j, np.minimum(i + 1, ns - 1) * nr + j,
                                    i * nr + np.maximum(j - 1, 0), i * nr + np.minimum(j + 1, nr - 1)], axis=1)

    def _grid(self, problem: Problem) -> tuple[np.ndarray, list[np.ndarray]]:
        """Each grid row's parameter array (the model's predator rebuilt at that speed and randomness)
        and its table for the world; the rows must keep the model's kernels and state size."""
        from hexplan.assemble import make_component
        from hexplan_plugins.filters import _kernels

        arena, model = problem.arena, problem.predator
        base = arena.predator
        out, tables = [], []
        for s in self.speeds:
            for r in self.randomness:
                rule = dataclasses.replace(base, speed=float(s), exploration_speed=float(s), pursuit_speed=float(s),
                                           randomness=float(r))
                variant = dataclasses.replace(arena, predator=rule, model=None)
                m = make_component("predator", base.plugin, variant, variant)
                same = (m.state_size == model.state_size and m.step is model.step and m.moves is model.moves
                        and m.spawn is model.spawn and m.place is model.place and len(m.params) == len(model.params))
                if not same:
                    raise InputError(f"plugins.adaptive: at speed {s:g}, randomness {r:g} the {base.plugin!r} predator takes "
                                     "another form (kernels or state) than the model's: the grid cannot mix forms "
                                     "(with the lab's turn rules every speed and randomness keep one form)")
                out.append(np.ascontiguousarray(m.params, dtype=np.float64))
                tables.append(_kernels.model_table(m, self.w) if self.params.step == "table" else _kernels.NO_TABLE)
        return np.array(out), tables

    # -- the protocol ----------------------------------------------------------------------------

    def reset(self, observation: Observation, rng: np.random.Generator) -> None:
        self._stream = stream(rng)
        self.refills = 0
        self.prey = int(observation.prey)
        prior = (1.0 - self.adapt.floor) * self.prior + self.adapt.floor * self.uniform
        self.rows = rng.choice(len(prior), size=self.n, p=prior / prior.sum())
        self._by_row(lambda row, states: self.kernels.spawn_many(self.w, self.table_params[row], int(self.prey),
                                                                 self._stream, states))
        self._condition(observation, rng, advance=False)

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return self.sample_with_params(n, rng)[0]

    def sample_with_params(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``n`` states ``(n, state_size)`` int32 and each one's predator parameters ``(n, len(params))``."""
        idx = rng.integers(0, self.n, size=int(n))
        return self.states[idx], self.table_params[self.rows[idx]]

    def summary(self) -> dict[str, Any]:
        return {**super().summary(), "learned": self.learned()}

    def end_episode(self, observation: Observation) -> dict[str, Any]:
        """The episode ended at ``observation``: what was learned; with ``carry``, the next prior."""
        posterior = self.posterior()
        if self.adapt.carry:
            self.prior = posterior
            self.episodes += 1
        return {"learned": self.learned(posterior)}

    # -- what was learned ------------------------------------------------------------------------

    def posterior(self) -> np.ndarray:
        """The particles' distribution over the grid's rows (row ``i * len(randomness) + j``: speed ``i``,
        randomness ``j`` of the sorted axes)."""
        return np.bincount(self.rows, minlength=len(self.table_params)) / max(len(self.rows), 1)

    def learned(self, posterior: np.ndarray | None = None) -> dict[str, Any]:
        """Posterior mean and 95% interval of speed and randomness; ``episodes``: how many the prior holds."""
        p = self.posterior() if posterior is None else posterior
        grid = p.reshape(len(self.speeds), len(self.randomness))
        return {"speed": _marginal(grid.sum(axis=1), self.speeds), "randomness": _marginal(grid.sum(axis=0), self.randomness),
                "episodes": self.episodes}

    # -- internals -------------------------------------------------------------------------------

    def _by_row(self, apply) -> None:
        """Sort the particles by row and call ``apply(row, states)`` on each row's (contiguous) block."""
        order = np.argsort(self.rows, kind="stable")
        self.rows = self.rows[order]
        self.states[:] = self.states[order]
        bounds = np.flatnonzero(np.diff(self.rows)) + 1
        starts = np.concatenate([[0], bounds])
        ends = np.concatenate([bounds, [len(self.rows)]])
        for a, b in zip(starts, ends):
            apply(int(self.rows[a]), self.states[a:b])

    def _condition(self, observation: Observation, rng: np.random.Generator, advance: bool) -> None:
        code, radius, los = self.capture
        condition = not observation.stale
        seen = int(observation.predator)
        prey = int(self.prey)
        before = self.posterior()
        blocks: list[np.ndarray] = []  # each row's survivors, in the order _by_row leaves the particles

        def move(row: int, states: np.ndarray) -> None:
            alive = np.zeros(len(states), dtype=np.bool_)
            self.kernels.propagate(self.w, self.table_params[row], states, prey, seen, bool(advance), bool(condition),
                                   code, radius, los, self._stream, alive, self.tables[row])
            blocks.append(alive)

        self._by_row(move)
        alive = np.concatenate(blocks)
        self.kept = int(alive.sum())
        self.depleted = self.kept == 0
        if self.depleted:
            # nothing explains the observation: fresh states, their rows drawn from the belief before it
            self.refills += 1
            self.rows = rng.choice(len(before), size=self.n, p=before)
            self._place_fresh(0, seen, condition, rng)
            return
        if self.kept < self.n:
            survivors = np.flatnonzero(alive)
            pick = survivors[rng.integers(0, self.kept, size=self.n)]
            self.states[:] = self.states[pick]
            self.rows = self.rows[pick]
        fresh = int(math.floor(self.params.rejuvenate * self.n))
        if fresh > 0:
            self._place_fresh(self.n - fresh, seen, condition, rng)
        if self.adapt.jitter > 0:
            move_row = np.flatnonzero(rng.random(self.n) < self.adapt.jitter)
            if move_row.size:
                self.rows[move_row] = self.neighbours[self.rows[move_row], rng.integers(0, 4, size=move_row.size)]

    def _place_fresh(self, start: int, seen: int, condition: bool, rng: np.random.Generator) -> None:
        """Rows ``start ..`` of the particles: fresh states consistent with the observation, each placed
        with its own row's parameters."""
        cells = consistent_cells(self.w, self.prey, seen, condition, self.capture)
        chosen = cells[rng.integers(0, len(cells), size=self.n - start)].astype(np.int32)
        rows = self.rows[start:]
        for row in np.unique(rows):
            at = np.flatnonzero(rows == row)
            out = np.zeros((len(at), self.model.state_size), dtype=np.int32)
            self.kernels.place_many(self.w, self.table_params[row], np.ascontiguousarray(chosen[at]), int(self.prey),
                                    self._stream, out)
            self.states[start + at] = out


def build(problem: Problem, params: AdaptiveParams) -> AdaptiveFilter:
    """Particles of the predator's state and of its speed and randomness on a grid, learnt within and across episodes."""
    return AdaptiveFilter(problem, params)


@hookimpl
def register_filters(register):
    register("adaptive", build, params=AdaptiveParams,
             help="Particles of the predator's state and of its speed and randomness (a grid), learnt within and across episodes.")
