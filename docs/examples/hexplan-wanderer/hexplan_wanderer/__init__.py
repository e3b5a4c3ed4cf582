"""A predator that chases a prey it sees and otherwise wanders to a random free neighbour.

A complete predator plugin: numba kernels (``spawn``, ``step``, ``moves``, ``place``) that the
simulator, the planners and the filters all call, and an exact one-turn ``transition`` for filters
over cells. It honours the arena's ``predator.speed`` (declared with ``rules=``); it has no use for
``destinations`` or ``randomness``, and the core warns when an arena sets them. Its module imports no
numba: the kernels live in :mod:`hexplan_wanderer._kernels`, imported when a model is built, so
``hexplan --help`` and ``hexplan plugins`` stay quick.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import hexplan


@dataclass(frozen=True)
class WandererParams:
    """``stay``: probability of standing still instead of wandering (when it does not see the prey)."""

    stay: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.stay <= 1.0:
            raise ValueError(f"stay must be in [0, 1], got {self.stay}")


def build(arena: hexplan.Arena, params: WandererParams) -> hexplan.PredatorModel:
    """The wanderer for ``arena``: its speed from ``predator.speed``, its ``stay`` from ``plugins.wanderer``."""
    from hexplan_wanderer import _kernels as k

    return hexplan.PredatorModel(
        name="wanderer", params=np.array([arena.predator.speed, params.stay], dtype=np.float64), state_size=1,
        spawn=k.spawn, step=k.step, moves=k.moves, place=k.place, transition=transition)


def transition(model: hexplan.PredatorModel, w, capture):
    """The exact one-turn distribution, or None for a model whose kernels are not these."""
    from hexplan_wanderer import _kernels as k
    from hexplan_wanderer._transition import WandererTransition

    if not (model.step is k.step and model.moves is k.moves and model.place is k.place):
        return None
    return WandererTransition(w, model.params, capture)


@hexplan.hookimpl
def register_predators(register):
    register("wanderer", build, params=WandererParams, rules=("speed",),
             help="Chases a prey it sees, else wanders to a random free neighbour (example plugin).")
