"""A flat float observation for neural network policies: the cells one-hot."""

from __future__ import annotations

import gymnasium
import numpy as np
from gymnasium import spaces


def feature_size(cells: int, belief: bool) -> int:
    """Length of :class:`CellFeatures` vectors for a grid of ``cells`` cells."""
    return 3 * cells + 2 + (cells if belief else 0)


def cell_features(obs: dict, cells: int, max_steps: int, out: np.ndarray | None = None) -> np.ndarray:
    """One observation of :class:`hexplan.gym.ArenaEnv` as a float32 vector (see :class:`CellFeatures`)."""
    belief = obs.get("belief")
    x = np.zeros(feature_size(cells, belief is not None), dtype=np.float32) if out is None else out
    if out is not None:
        x[:] = 0.0
    x[int(obs["prey"])] = 1.0
    if obs["predator"] >= 0:
        x[cells + int(obs["predator"])] = 1.0
    if obs["last_seen"] >= 0:
        x[2 * cells + int(obs["last_seen"])] = 1.0
        x[3 * cells] = float(obs["since_seen"]) / (max_steps + 1)
    else:
        x[3 * cells] = 1.0
    x[3 * cells + 1] = 1.0 if obs["predator"] >= 0 else 0.0
    if belief is not None:
        x[3 * cells + 2:] = belief
    return x


class CellFeatures(gymnasium.ObservationWrapper, gymnasium.utils.RecordConstructorArgs):
    """Observations as one float32 vector: the prey's cell, the seen predator's cell and the last
    sighting's cell one-hot (all zeros when there is none), the steps since that sighting over
    ``max_steps + 1`` (1 before the first), whether the predator is seen now, and the belief if any.

    ``action_masks()`` passes through, so masked algorithms see the legal moves. It records its
    constructor arguments (none) as gymnasium wrappers do, so ``env.spec`` can recreate it and
    ``check_env`` accepts it.
    """

    def __init__(self, env: gymnasium.Env):
        gymnasium.utils.RecordConstructorArgs.__init__(self)
        gymnasium.ObservationWrapper.__init__(self, env)
        base = env.unwrapped
        self.cells = int(base.problem.world.size)
        self.max_steps = int(base.problem.max_steps)
        size = feature_size(self.cells, "belief" in env.observation_space.spaces)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(size,), dtype=np.float32)

    def observation(self, observation: dict) -> np.ndarray:
        return cell_features(observation, self.cells, self.max_steps)

    def action_masks(self) -> np.ndarray:
        return self.env.unwrapped.action_masks()
