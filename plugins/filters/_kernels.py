"""Batched numba kernels shared by the belief filters: the predator model applied to many states.

:func:`kernels_for` binds the batch loops (the template :mod:`hexplan_plugins.filters._batch`) to a
predator model's own kernels with :func:`hexplan.kernels.bind`, so the filters never know its rules
and the loops are compiled once, then loaded from numba's disk cache by later processes. A compile
or a load must never land inside an episode (a real-time world does not wait), so :func:`warm_up`
runs every loop once on a world at the filters' construction: after it, an episode calls only loops
already compiled for the exact argument types the filters pass.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numba
import numpy as np

from hexplan.kernels import bind
from hexplan.rules import captured


@numba.njit(cache=True, no_cfunc_wrapper=True)
def place_everywhere(w, params, cell, prey, rng, state):
    """Fallback ``place`` for predator models without one: every element of the state is ``cell``."""
    for i in range(state.shape[0]):
        state[i] = cell


@numba.njit(cache=True, no_cfunc_wrapper=True)
def consistent(w, cell, prey, seen, condition, code, radius, los):
    """Whether a predator at ``cell`` fits what the prey at ``prey`` saw, the episode going on.

    Not a capture; and, when ``condition`` (the observation is fresh): at ``seen`` if the prey saw the
    predator, else out of the prey's sight.
    """
    if captured(w, prey, cell, code, radius, los):
        return False
    if not condition:
        return True
    if seen >= 0:
        return cell == seen
    return not w.visible[prey, cell]


class Kernels(NamedTuple):
    """The batch loops for one predator model (see :func:`kernels_for`)."""

    spawn_many: Any
    place_many: Any
    propagate: Any
    turn_outcomes: Any
    replay: Any


def kernels_for(model) -> Kernels:
    """The batch loops around ``model``'s kernels (a :class:`hexplan.PredatorModel`), compiled once.

    They are the template :mod:`hexplan_plugins.filters._batch` bound to the model's kernels (see
    :func:`hexplan.kernels.bind`): cached on disk when the kernels are importable module functions.
    """
    from hexplan_plugins.filters import _batch

    bound = bind(_batch, predator_spawn=model.spawn, predator_step=model.step, predator_moves=model.moves,
                 predator_place=model.place or place_everywhere)
    return Kernels(bound.spawn_many, bound.place_many, bound.propagate, bound.turn_outcomes, bound.replay)


def warm_up(kernels: Kernels, w, params: np.ndarray, state_size: int, capture: tuple[int, float, bool],
            replay: bool = False, loops: tuple[str, ...] = ("spawn_many", "place_many", "propagate", "turn_outcomes")) -> None:
    """Compile every loop of ``kernels`` for world ``w`` now, with the argument types filters pass.

    The types are the filters' own (Python ``int``/``bool``/``float`` scalars, C-contiguous int32 state
    arrays, a uint64[2] stream); a world whose arrays differ in read-only flags or dtypes gets its own
    specialisation here, not in its first episode. Cheap when already compiled (one call each).
    ``replay``: also the lab's history refill (only the particle filter's ``lab-2022`` updates call it).
    ``loops``: the others a filter calls (each is a compile of the predator's kernels around it: a first
    run compiles only those its filter needs).
    """
    code, radius, los = int(capture[0]), float(capture[1]), bool(capture[2])
    rng = np.ones(2, dtype=np.uint64)
    cell = int(w.free_cells[0]) if w.free_cells.shape[0] else 0
    states = np.zeros((1, int(state_size)), dtype=np.int32)
    if "spawn_many" in loops:
        kernels.spawn_many(w, params, cell, rng, states)
    if "place_many" in loops:
        kernels.place_many(w, params, np.array([cell], dtype=np.int32), cell, rng, states)
    if "propagate" in loops:
        alive = np.zeros(1, dtype=np.bool_)
        for advance in (False, True):
            kernels.propagate(w, params, states, cell, -1, advance, True, code, radius, los, rng, alive)
    if "turn_outcomes" in loops:
        kernels.turn_outcomes(w, params, np.array([cell], dtype=np.int32), cell, int(state_size), code, radius, los, rng,
                              np.zeros((1, 1), dtype=np.int32))
    if replay:
        kernels.replay(w, params, states[0].copy(), True, cell, np.zeros(1, dtype=np.int32), code, radius, los, rng,
                       states, 0, 1)


def signatures(kernels: Kernels) -> int:
    """How many specialisations the loops of ``kernels`` hold (a compile adds one: tests use it)."""
    return sum(len(k.signatures) for k in kernels)
