"""The ``reactive`` predator: the paper's Algorithm 1, with the lab's 2022 variants as parameters.

If it sees the prey it heads to the last cell where it saw it; otherwise to a random destination,
drawn from the destination candidates that it cannot see (``destinations: hidden``, the paper) or that
it can see (``visible``, the lab's 2022 simulator), and a new one each time it arrives. With
probability ``randomness`` a sub-step is a random move instead; ``speed`` is in cells per prey step,
its fractional part the probability of one more cell. All rules come from the arena's ``predator:``
section (see :class:`hexplan.arena.model.PredatorRule`).

The numba kernels are in :mod:`hexplan_plugins.predators._reactive_kernels`, imported when a model is
built (or a kernel is asked of this module: ``reactive.step``), so that loading the plugin, which every
command does, does not import numba.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexplan import PredatorModel, hookimpl

HIDDEN, VISIBLE = 0, 1
# params layout
SPEED, RANDOMNESS, DESTINATIONS, TRIES = 0, 1, 2, 3


@dataclass(frozen=True)
class ReactiveParams:
    """``tries``: rejection-sampling attempts for a destination before any candidate is accepted."""

    tries: int = 64


def transition(model: PredatorModel, w, capture):
    """The exact one-turn distribution over cells (:mod:`._reactive_transition`) for ``model`` on world
    ``w``, or None when ``model`` does not run this plugin's kernels (one that wraps or replaces any)."""
    from hexplan_plugins.predators import _reactive_kernels as k

    if not (model.step is k.step and model.moves is k.moves and model.place is k.place):
        return None
    from hexplan_plugins.predators._reactive_transition import ReactiveTransition

    return ReactiveTransition(w, model.params, capture)


def build(arena, params: ReactiveParams) -> PredatorModel:
    """The reactive predator for ``arena``'s ``predator:`` rules."""
    from hexplan_plugins.predators._reactive_kernels import moves, place, spawn, step

    rule = arena.predator
    p = np.array([rule.speed, rule.randomness, VISIBLE if rule.destinations == "visible" else HIDDEN, params.tries], dtype=np.float64)
    return PredatorModel(name="reactive", params=p, state_size=2, spawn=spawn, step=step, moves=moves, place=place,
                         transition=transition)


@hookimpl
def register_predators(register):
    register("reactive", build, params=ReactiveParams, rules=("destinations", "speed", "randomness"),
             help="The paper's robot: pursue when seen, else wander to random (hidden or visible) cells.")


#: The kernels, by name, for callers that take them from this module (tests, numba code).
KERNELS = ("spawn", "moves", "step", "place", "pick_destination")


def __getattr__(name: str):
    if name in KERNELS:
        from hexplan_plugins.predators import _reactive_kernels

        return getattr(_reactive_kernels, name)
    raise AttributeError(f"module 'hexplan_plugins.predators.reactive' has no attribute {name!r}")
