"""The ``reactive`` predator: the paper's Algorithm 1, with the lab's 2022 variants as parameters.

If it sees the prey it heads to the last cell where it saw it; otherwise to a random destination,
drawn from the destination candidates that it cannot see (``destinations: hidden``, the paper) or that
it can see (``visible``, the lab's 2022 simulator), and a new one each time it arrives. With
probability ``randomness`` a sub-step is a random move instead; ``speed`` is in cells per prey step,
its fractional part the probability of one more cell. All rules come from the arena's ``predator:``
section (see :class:`hexplan.arena.model.PredatorRule`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from hexplan import PredatorModel, hookimpl
from hexplan.rng import integer, uniform

HIDDEN, VISIBLE = 0, 1
# params layout
SPEED, RANDOMNESS, DESTINATIONS, TRIES = 0, 1, 2, 3


@dataclass(frozen=True)
class ReactiveParams:
    """``tries``: rejection-sampling attempts for a destination before any candidate is accepted."""

    tries: int = 64


@numba.njit(cache=True)
def spawn(w, params, prey, rng, state):
    cells = w.spawn_cells if w.spawn_cells.shape[0] > 0 else w.free_cells
    c = cells[integer(rng, cells.shape[0])]
    state[0] = c
    # destination == cell: the first sub-step draws a destination (or pursues a visible prey)
    state[1] = c


@numba.njit(cache=True)
def moves(params, rng):
    speed = params[SPEED]
    whole = int(speed)
    return whole + (1 if uniform(rng) < speed - whole else 0)


@numba.njit(cache=True)
def _qualifies(w, cell, d, want_visible):
    return d != cell and w.distance[cell, d] > 0 and w.visible[cell, d] == want_visible


@numba.njit(cache=True)
def _any_reachable(w, pool, cell, rng):
    count = 0
    for i in range(pool.shape[0]):
        if w.distance[cell, pool[i]] > 0:
            count += 1
    if count == 0:
        return -1
    k = integer(rng, count)
    for i in range(pool.shape[0]):
        if w.distance[cell, pool[i]] > 0:
            if k == 0:
                return pool[i]
            k -= 1
    return -1


@numba.njit(cache=True)
def _pick_from(w, params, cands, cell, rng):
    n = cands.shape[0]
    want_visible = params[DESTINATIONS] == VISIBLE
    for _ in range(int(params[TRIES])):
        d = cands[integer(rng, n)]
        if _qualifies(w, cell, d, want_visible):
            return d
    count = 0
    for i in range(n):
        if _qualifies(w, cell, cands[i], want_visible):
            count += 1
    if count > 0:
        k = integer(rng, count)
        for i in range(n):
            d = cands[i]
            if _qualifies(w, cell, d, want_visible):
                if k == 0:
                    return d
                k -= 1
    # no candidate of the wanted kind: the rule cannot be met, so any reachable one will do
    return _any_reachable(w, cands, cell, rng)


@numba.njit(cache=True)
def pick_destination(w, params, cell, rng):
    """A destination candidate that ``cell`` sees (``visible``) or does not (``hidden``), reachable.

    Rejection sampling first (cheap when many qualify), then an exact uniform draw among those that
    qualify; when none does, any reachable candidate, then any reachable free cell; a cell with no
    way out is its own destination (the predator stays).
    """
    d = -1
    if w.destination_cells.shape[0] > 0:
        d = _pick_from(w, params, w.destination_cells, cell, rng)
    if d < 0:
        d = _any_reachable(w, w.free_cells, cell, rng)
    return d if d >= 0 else cell


@numba.njit(cache=True)
def step(w, params, state, prey, rng):
    cell = state[0]
    if prey >= 0 and w.visible[cell, prey]:
        state[1] = prey
    elif state[1] == cell or state[1] < 0 or w.distance[cell, state[1]] < 0:
        state[1] = pick_destination(w, params, cell, rng)
    if params[RANDOMNESS] > 0.0 and uniform(rng) < params[RANDOMNESS]:
        nxt = w.neighbours[cell, integer(rng, 6)]
        if nxt < 0:
            return 0  # a random move into a wall: the robot stays
    else:
        nxt = w.next_hop[cell, state[1]]
        if nxt < 0 or nxt == cell:
            return 0
    state[0] = nxt
    return 1


@numba.njit(cache=True)
def place(w, params, cell, prey, rng, state):
    """A plausible state at ``cell``: pursuing a prey it sees, else heading to a fresh destination."""
    state[0] = cell
    if prey >= 0 and w.visible[cell, prey]:
        state[1] = prey
    else:
        state[1] = pick_destination(w, params, cell, rng)


def transition(model: PredatorModel, w, capture):
    """The exact one-turn distribution over cells (:mod:`._reactive_transition`) for ``model`` on world
    ``w``, or None when ``model`` does not run this plugin's kernels (one that wraps or replaces any)."""
    if not (model.step is step and model.moves is moves and model.place is place):
        return None
    from hexplan_plugins.predators._reactive_transition import ReactiveTransition

    return ReactiveTransition(w, model.params, capture)


def build(arena, params: ReactiveParams) -> PredatorModel:
    """The reactive predator for ``arena``'s ``predator:`` rules."""
    rule = arena.predator
    p = np.array([rule.speed, rule.randomness, VISIBLE if rule.destinations == "visible" else HIDDEN, params.tries], dtype=np.float64)
    return PredatorModel(name="reactive", params=p, state_size=2, spawn=spawn, step=step, moves=moves, place=place,
                         transition=transition)


@hookimpl
def register_predators(register):
    register("reactive", build, params=ReactiveParams, rules=("destinations", "speed", "randomness"),
             help="The paper's robot: pursue when seen, else wander to random (hidden or visible) cells.")
