"""The ``reactive`` predator's numba kernels (see :mod:`hexplan_plugins.predators.reactive` for its rules).

A state is ``[cell, destination]``; ``params`` is ``[speed, randomness, destinations, tries]``.
"""

from __future__ import annotations

import numba

from hexplan.rng import integer, uniform
from hexplan_plugins.predators.reactive import DESTINATIONS, RANDOMNESS, SPEED, TRIES, VISIBLE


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
