"""The ``reactive`` predator's numba kernels (see :mod:`hexplan_plugins.predators.reactive` for its rules).

A state is ``[cell, destination]`` in the sub-step form and ``[cell, destination, behaviour, sub-step,
planned hops]`` in the turn form; ``params`` is the array :func:`~hexplan_plugins.predators.reactive.parameters` makes.
"""

from __future__ import annotations

import numba
import numpy as np

from hexplan.rng import integer, uniform
from hexplan_plugins.predators.reactive import (
    BEHAVIOUR, CELL, DESTINATION, DESTINATIONS, EXPLORING, OWN_CELL, PLANNED, PURSUING, PURSUIT_SPEED, RANDOM_MOVE,
    RANDOM_TURN, RANDOMNESS, REACH, SPEED, SUBSTEP, TARGET_TURN, TRIES, TURN_FORM, VISIBLE, WHOLE_TURN,
)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def spawn(w, params, prey, rng, state):
    cells = w.spawn_cells if w.spawn_cells.shape[0] > 0 else w.free_cells
    c = cells[integer(rng, cells.shape[0])]
    state[CELL] = c
    # destination == cell: the first sub-step draws a destination (or pursues a visible prey)
    state[DESTINATION] = c
    if params[TURN_FORM] > 0.0:
        state[BEHAVIOUR] = EXPLORING
        state[SUBSTEP] = 0
        state[PLANNED] = 0


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def hops(speed, rng):
    """``int(speed)`` hops, plus one with probability ``speed - int(speed)``."""
    whole = int(speed)
    return whole + (1 if uniform(rng) < speed - whole else 0)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def moves(params, rng):
    """``moves`` of either form (the model's own is :func:`substep_moves` or :func:`turn_moves`)."""
    if params[TURN_FORM] > 0.0:
        return turn_moves(params, rng)
    return substep_moves(params, rng)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def substep_moves(params, rng):
    """The sub-step form's ``moves``: ``hops(speed)`` sub-steps."""
    return hops(params[SPEED], rng)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def turn_moves(params, rng):
    """The turn form's ``moves``: the most sub-steps of a turn (its first draws how many of them move),
    or one that plays them all (``WHOLE_TURN``)."""
    if params[WHOLE_TURN] > 0.0:
        return 1
    return int(params[REACH])


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _qualifies(w, cell, d, want_visible, own_cell):
    if d == cell:
        return own_cell
    return w.distance[cell, d] > 0 and w.visible[cell, d] == want_visible


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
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


@numba.njit(cache=True, no_cfunc_wrapper=True, no_cpython_wrapper=True)
def _pick_from(w, params, cands, cell, rng):
    n = cands.shape[0]
    want_visible = params[DESTINATIONS] == VISIBLE
    own_cell = params[OWN_CELL] > 0.0
    for _ in range(int(params[TRIES])):
        d = cands[integer(rng, n)]
        if _qualifies(w, cell, d, want_visible, own_cell):
            return d
    count = 0
    for i in range(n):
        if _qualifies(w, cell, cands[i], want_visible, own_cell):
            count += 1
    if count > 0:
        k = integer(rng, count)
        for i in range(n):
            d = cands[i]
            if _qualifies(w, cell, d, want_visible, own_cell):
                if k == 0:
                    return d
                k -= 1
    # no candidate of the wanted kind: the rule cannot be met, so any reachable one will do
    return _any_reachable(w, cands, cell, rng)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def pick_destination(w, params, cell, rng):
    """A destination candidate that ``cell`` sees (``visible``) or does not (``hidden``), reachable
    (or ``cell`` itself, with ``own_cell: included``).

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


@numba.njit(cache=True, no_cfunc_wrapper=True, no_cpython_wrapper=True)
def retarget(w, params, state, prey, rng):
    """Pursue a prey it sees; else a fresh destination when it has none, stands on it or cannot reach it."""
    cell = state[CELL]
    if prey >= 0 and w.visible[cell, prey]:
        state[DESTINATION] = prey
        return PURSUING
    if state[DESTINATION] == cell or state[DESTINATION] < 0 or w.distance[cell, state[DESTINATION]] < 0:
        state[DESTINATION] = pick_destination(w, params, np.int64(cell), rng)
        return EXPLORING
    return -1  # unchanged


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _go(w, state, nxt):
    if nxt < 0 or nxt == state[CELL]:
        return 0  # a random move into a wall, or no way on: the robot stays
    state[CELL] = nxt
    return 1


@numba.njit(cache=True, no_cfunc_wrapper=True)
def step(w, params, state, prey, rng):
    """``step`` of either form. A model built by this plugin gets its form's own kernel
    (:func:`substep_step` or :func:`turn_step`): nothing of the other form is compiled into its callers."""
    if params[TURN_FORM] > 0.0:
        return turn_step(w, params, state, prey, rng)
    return substep_step(w, params, state, prey, rng)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def substep_step(w, params, state, prey, rng):
    """One sub-step of the sub-step form: re-target, then a random move or one hop."""
    cell = state[CELL]
    retarget(w, params, state, prey, rng)
    if params[RANDOMNESS] > 0.0 and uniform(rng) < params[RANDOMNESS]:
        return _go(w, state, w.neighbours[cell, integer(rng, 6)])
    return _go(w, state, w.next_hop[cell, state[DESTINATION]])


@numba.njit(cache=True, no_cfunc_wrapper=True)
def turn_step(w, params, state, prey, rng):
    """One sub-step of the turn form, or with ``WHOLE_TURN`` all ``REACH`` of them (cells moved)."""
    if params[WHOLE_TURN] > 0.0:
        moved = 0
        for _ in range(int(params[REACH])):
            moved += turn_substep(w, params, state, prey, rng)
        return moved
    return turn_substep(w, params, state, prey, rng)


@numba.njit(cache=True, no_cfunc_wrapper=True, no_cpython_wrapper=True)
def turn_substep(w, params, state, prey, rng):
    """One sub-step of the turn form (see the module docstring); the last of the turn's ``REACH``
    sub-steps closes it: with ``targeting: turn`` a prey seen from where it ended is pursued."""
    i = state[SUBSTEP]
    r = params[RANDOMNESS]
    random_turn = params[RANDOM_TURN] > 0.0
    target_turn = params[TARGET_TURN] > 0.0
    if i == 0:
        if random_turn and r > 0.0 and uniform(rng) < r:
            state[PLANNED] = RANDOM_MOVE
        else:
            behaviour = retarget(w, params, state, prey, rng)
            if behaviour >= 0:
                state[BEHAVIOUR] = behaviour
            speed = params[PURSUIT_SPEED] if state[BEHAVIOUR] == PURSUING else params[SPEED]
            state[PLANNED] = hops(speed, rng)
    moved = 0
    planned = state[PLANNED]
    if planned == RANDOM_MOVE:
        if i == 0:
            moved = _go(w, state, w.neighbours[state[CELL], integer(rng, 6)])
    elif i < planned:
        if not target_turn and i > 0:
            behaviour = retarget(w, params, state, prey, rng)
            if behaviour >= 0:
                state[BEHAVIOUR] = behaviour
        cell = state[CELL]
        if not random_turn and r > 0.0 and uniform(rng) < r:
            moved = _go(w, state, w.neighbours[cell, integer(rng, 6)])
        else:
            moved = _go(w, state, w.next_hop[cell, state[DESTINATION]])
    i += 1
    if i >= int(params[REACH]):
        i = 0
        if target_turn and planned != RANDOM_MOVE and prey >= 0 and w.visible[state[CELL], prey]:
            state[DESTINATION] = prey
            state[BEHAVIOUR] = PURSUING
    state[SUBSTEP] = i
    return moved


@numba.njit(cache=True, no_cfunc_wrapper=True)
def place(w, params, cell, prey, rng, state):
    """A plausible state at ``cell``: pursuing a prey it sees, else heading to a fresh destination
    (in the turn form: none yet, so that its next turn draws one, as after a spawn)."""
    state[CELL] = cell
    if params[TURN_FORM] > 0.0:
        state[SUBSTEP] = 0
        state[PLANNED] = 0
        if prey >= 0 and w.visible[cell, prey]:
            state[DESTINATION] = prey
            state[BEHAVIOUR] = PURSUING
        else:
            state[DESTINATION] = cell
            state[BEHAVIOUR] = EXPLORING
        return
    if prey >= 0 and w.visible[cell, prey]:
        state[DESTINATION] = prey
    else:
        state[DESTINATION] = pick_destination(w, params, np.int64(cell), rng)
