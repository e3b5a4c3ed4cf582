"""The state of ``n`` lockstep episodes as arrays, stepped by the bound kernels of :mod:`._kernels`."""

from __future__ import annotations

from typing import Any, Iterable, Mapping

import numpy as np

from hexplan.components import Problem
from hexplan.gym import _kernels
from hexplan.kernels import bind
from hexplan.rng import stream
from hexplan.rules import capture_args

OUTCOME_NAMES = (None, "goal", "capture", "timeout")
N_ACTIONS = 7


def load_problem(arena: Any, rules: str | None = None, predator: str | None = None,
                 overrides: Mapping[str, Any] | Iterable[str] | None = None) -> Problem:
    """The :class:`Problem` of ``arena`` (a path or an :class:`hexplan.Arena`) with its overrides.

    ``rules`` and ``predator`` are short for the overrides ``rules=...`` and ``predator.plugin=...``;
    ``overrides`` is a mapping ``{"predator.speed": 0.5}`` or ``--set``-style ``"key=value"`` strings.
    Mistakes raise :class:`hexplan.ConfigError`, as ``hexplan run`` reports them.
    """
    from hexplan.arena import Arena, load_arena, parse_overrides
    from hexplan.assemble import make_problem

    pairs: list[tuple[str, Any]] = []
    if rules is not None:
        pairs.append(("rules", rules))
    if predator is not None:
        pairs.append(("predator.plugin", predator))
    if isinstance(overrides, Mapping):
        pairs += [(str(k), v) for k, v in overrides.items()]
    elif overrides is not None:
        pairs += parse_overrides([overrides] if isinstance(overrides, str) else list(overrides))
    if isinstance(arena, Arena):
        if pairs:
            raise TypeError("overrides apply to an arena file; pass its path rather than a loaded Arena")
        return make_problem(arena, side="world")
    return make_problem(load_arena(arena, pairs), side="world")


def world_rng_stream(episode_seed: int) -> np.ndarray:
    """The kernel stream of an episode seeded ``episode_seed``, drawn as the ``sim`` transport draws it."""
    return stream(np.random.default_rng(np.random.SeedSequence(int(episode_seed))))


class Rows:
    """``n`` episodes of one problem, one row each (see :mod:`hexplan.gym._kernels` for the layout)."""

    def __init__(self, problem: Problem, n: int):
        pm = problem.predator
        self.problem = problem
        self.kernels = bind(_kernels, predator_spawn=pm.spawn, predator_step=pm.step, predator_moves=pm.moves)
        self.w = problem.world.arrays()
        self.pparams = np.ascontiguousarray(pm.params, dtype=np.float64)
        self.capture = capture_args(problem.capture)
        r = problem.rewards
        self.rewards = np.array([r.step, r.discount, r.capture, r.goal], dtype=np.float64)
        self.max_steps = int(problem.max_steps)
        self.n = int(n)
        self.streams = np.ones((n, 2), dtype=np.uint64)
        self.prey = np.full(n, int(problem.world.start), dtype=np.int32)
        self.state = np.zeros((n, pm.state_size), dtype=np.int32)
        self.steps = np.zeros(n, dtype=np.int32)
        self.outcome = np.zeros(n, dtype=np.int8)
        self.seen = np.full(n, -1, dtype=np.int32)
        self.last_seen = np.full(n, -1, dtype=np.int32)
        self.since_seen = np.full(n, -1, dtype=np.int32)
        self.reward = np.zeros(n, dtype=np.float64)
        self.invalid = np.zeros(n, dtype=bool)
        self._neighbours = np.asarray(self.w.neighbours)
        # one throwaway call compiles (or loads) the kernels now, not in the first step of an episode
        self.step(np.zeros(n, dtype=np.int64), np.ones(n, dtype=bool))

    def step(self, actions: np.ndarray, restart: np.ndarray) -> None:
        """Rows in ``restart`` start their episode (their streams seeded first); the others step."""
        code, radius, los = self.capture
        self.kernels.step_rows(self.w, self.pparams, code, radius, los, self.rewards, self.max_steps, actions, restart,
                               self.streams, self.prey, self.state, self.steps, self.outcome, self.seen,
                               self.last_seen, self.since_seen, self.reward, self.invalid)

    def masks(self) -> np.ndarray:
        """``(n, 7)`` bool: the six directions that lead to a free cell, and staying."""
        m = np.ones((self.n, N_ACTIONS), dtype=bool)
        m[:, :6] = self._neighbours[self.prey] >= 0
        return m
