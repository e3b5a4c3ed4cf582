"""Many prey in one arena, stepped together: a gymnasium ``VectorEnv`` over the numba kernels.

Row ``i`` plays exactly the episodes an :class:`hexplan.gym.ArenaEnv` reset with seed ``seed + i``
plays (``reset(seed=[...])`` gives each row its own), so row ``i``'s episodes are episodes 0, 1, 2 ...
of ``hexplan run --seed seed+i``. Finished rows restart on the next call to :meth:`step`, whose
action for them is ignored (gymnasium's ``AutoresetMode.NEXT_STEP``). The belief observation is not
offered here: a filter per row would cost more than the steps.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from hexplan.gym._engine import N_ACTIONS, Rows, load_problem, world_rng_stream
from hexplan.gym.env import observation_space


class ArenaVectorEnv(VectorEnv):
    """``num_envs`` prey against the arena's predator; arguments as :class:`hexplan.gym.ArenaEnv`."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, arena: Any = None, *, rules: str | None = None, predator: str | None = None,
                 overrides: Mapping[str, Any] | Iterable[str] | None = None, belief: str | None = None,
                 render_mode: str | None = None, expose_seeds: bool = True):
        if arena is None:
            raise TypeError("ArenaVectorEnv needs arena=PATH")
        if belief is not None:
            raise ValueError("the vector environment has no belief observation; use ArenaEnv for belief=...")
        if render_mode is not None:
            raise ValueError("the vector environment does not render; use ArenaEnv(render_mode='rgb_array')")
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs}")
        self.problem = load_problem(arena, rules, predator, overrides)
        self.num_envs = int(num_envs)
        self.rows = Rows(self.problem, self.num_envs)
        self.render_mode = None
        self.expose_seeds = bool(expose_seeds)  # as ArenaEnv's: info["episode_seed"] replays the hidden predator
        self.single_observation_space = observation_space(self.problem, belief=False)
        self.single_action_space = spaces.Discrete(N_ACTIONS)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._run_seeds = np.zeros(self.num_envs, dtype=np.int64)
        self._episodes = np.full(self.num_envs, -1, dtype=np.int64)
        self._episode_seeds = np.zeros(self.num_envs, dtype=np.int64)
        self._pending = np.zeros(self.num_envs, dtype=bool)  # finished: restart on the next step
        self._seeded = False

    def reset(self, *, seed: int | Sequence[int] | None = None, options: dict[str, Any] | None = None):
        if seed is None:
            if not self._seeded:
                draws = np.random.default_rng().integers(0, 2**62, size=self.num_envs)
                self._run_seeds[:] = draws
                self._episodes[:] = -1
        else:
            seeds = [int(seed) + i for i in range(self.num_envs)] if np.isscalar(seed) else [int(s) for s in seed]
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset(seed=...) got {len(seeds)} seeds for {self.num_envs} environments")
            self._run_seeds[:] = seeds
            self._episodes[:] = -1
        self._seeded = True
        everyone = np.ones(self.num_envs, dtype=bool)
        self._seed_rows(everyone)
        self.rows.step(np.zeros(self.num_envs, dtype=np.int64), everyone)
        self._pending[:] = False
        return self._obs(), self._info(everyone)

    def step(self, actions):
        rows = self.rows
        restart = self._pending.copy()
        if restart.any():
            self._seed_rows(restart)
        rows.step(np.asarray(actions, dtype=np.int64).reshape(self.num_envs), restart)
        out = rows.outcome
        terminated = ((out == 1) | (out == 2)) & ~restart
        truncated = (out == 3) & ~restart
        self._pending = terminated | truncated
        return self._obs(), rows.reward.copy(), terminated, truncated, self._info(restart)

    def action_masks(self) -> np.ndarray:
        """``(num_envs, 7)`` bool: each row's legal actions (see :meth:`hexplan.gym.ArenaEnv.action_masks`)."""
        return self.rows.masks()

    def _seed_rows(self, which: np.ndarray) -> None:
        from hexplan.agent import episode_seed

        for i in np.flatnonzero(which):
            self._episodes[i] += 1
            self._episode_seeds[i] = episode_seed(int(self._run_seeds[i]), int(self._episodes[i]))
            self.rows.streams[i] = world_rng_stream(int(self._episode_seeds[i]))

    def _obs(self) -> dict[str, np.ndarray]:
        r = self.rows
        return {"prey": r.prey.astype(np.int64), "predator": r.seen.astype(np.int64),
                "last_seen": r.last_seen.astype(np.int64), "since_seen": r.since_seen.astype(np.int64)}

    def _info(self, started: np.ndarray) -> dict[str, Any]:
        if not self.expose_seeds:
            return {}
        return {"episode_seed": self._episode_seeds.copy(), "_episode_seed": started.copy()}
