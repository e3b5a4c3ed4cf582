"""Gymnasium environments of hexplan arenas (the ``gym`` extra: ``pip install "hexplan[gym]"``).

- ``hexplan/Arena-v0`` (:class:`ArenaEnv`): one prey; the observation, actions, rewards and seeds
  are documented in :mod:`hexplan.gym.env` and docs/rl.md.
- :class:`ArenaVectorEnv` (``gymnasium.make_vec("hexplan/Arena-v0", num_envs=64)``): many prey
  stepped together in one numba call, each row the same episode as an :class:`ArenaEnv` would play.
- :class:`CellFeatures`: a wrapper that turns the cell observation into one flat float vector
  (one-hot cells), the input a neural network policy wants.

``register_envs()`` registers the id; it is what the ``gymnasium.envs`` entry point names, and
importing this module calls it, so ``gymnasium.make("hexplan.gym:hexplan/Arena-v0", arena=...)``
works in any gymnasium version (see docs/rl.md on why gymnasium 1.x needs the module prefix).
"""

from __future__ import annotations

import gymnasium

from hexplan.gym.env import ENV_ID, ArenaEnv, observation_space
from hexplan.gym.features import CellFeatures
from hexplan.gym.vector import ArenaVectorEnv


def register_envs() -> None:
    """Register ``hexplan/Arena-v0`` (and its vector form) with gymnasium, once."""
    if ENV_ID in gymnasium.registry:
        return
    gymnasium.register(id=ENV_ID, entry_point="hexplan.gym.env:ArenaEnv",
                       vector_entry_point="hexplan.gym.vector:ArenaVectorEnv", disable_env_checker=False)


register_envs()

__all__ = ["ENV_ID", "ArenaEnv", "ArenaVectorEnv", "CellFeatures", "observation_space", "register_envs"]
