"""The ``reactive`` predator's numba kernels (see :mod:`hexplan_plugins.predators.reactive` for its rules).

A state is ``[cell, destination]`` in the sub-step form and ``[cell, destination, behaviour, sub-step,
planned hops]`` in the turn form; ``params`` is the array :func:`~hexplan_plugins.predators.reactive.parameters` makes.
"""

from __future__ import annotations

import numba
import numpy as np

from hexplan.rng import integer, uniform
from hexplan.views import borrowed
from hexplan.world.routes import table_distance, table_next, table_reachable_apart
from hexplan_plugins.predators.reactive import (
    BEHAVIOUR, CELL, DESTINATION, DESTINATIONS, EXPLORING, OWN_CELL, PLANNED, PURSUE_AFTER_RANDOM, PURSUING, PURSUIT_SPEED,
    RANDOM_MOVE, RANDOM_TURN, RANDOMNESS, REACH, SPEED, SUBSTEP, TARGET_TURN, TRIES, TURN_FORM, VISIBLE, WHOLE_TURN,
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


# The helpers below take the world's arrays they read, never the world itself: a call, inlined or not,
# pays a reference-count call for each array it receives (the world holds eleven), which in a planner's
# simulated turn cost more than the turn's own work. Each step unpacks the arrays it needs once.

@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _qualifies(distance, next_hop, visible, cell, d, want_visible, own_cell):
    if d == cell:
        return own_cell
    return table_reachable_apart(distance, next_hop, cell, d) and visible[cell, d] == want_visible


# The destination draw in two parts: the rejection sampling that nearly always succeeds, inlined
# where a destination is drawn (a few lines), and the rest, one kernel called when it fails. Inlined
# whole, the draw was compiled again into every caller (1-1.5 CPU-s apiece on a first run); called
# whole, each draw paid for passing seven arrays (a batch ``place`` of 1,000 states took twice as long).
@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _by_rejection(destinations, distance, next_hop, visible, params, cell, rng):
    """Up to ``TRIES`` candidates drawn at random: the first that qualifies, or -1."""
    n = destinations.shape[0]
    if n > 0:
        want_visible = params[DESTINATIONS] == VISIBLE
        own_cell = params[OWN_CELL] > 0.0
        for _ in range(int(params[TRIES])):
            d = destinations[integer(rng, n)]
            if _qualifies(distance, next_hop, visible, cell, d, want_visible, own_cell):
                return d
    return -1


@numba.njit(cache=True, no_cfunc_wrapper=True, no_cpython_wrapper=True)
def _exactly(destinations, free, distance, next_hop, visible, params, cell, rng):
    """The draw once rejection sampling failed: an exact uniform draw among the candidates that
    qualify; when none does, any reachable candidate, then any reachable free cell; else ``cell``.

    Each exact draw is two passes over its pool, the first counting and the second finding the k-th;
    the three pools and both passes share one loop, so each of the two tests is inlined once."""
    n = destinations.shape[0]
    want_visible = params[DESTINATIONS] == VISIBLE
    own_cell = params[OWN_CELL] > 0.0
    # the pools in turn: the candidates that qualify, any reachable candidate (the rule cannot be met),
    # any reachable free cell
    for pool in range(3):
        cells = free if pool == 2 else destinations
        if pool < 2 and n == 0:
            continue
        k = -1
        for counting in (True, False):
            seen = 0
            for i in range(cells.shape[0]):
                c = cells[i]
                ok = (_qualifies(distance, next_hop, visible, cell, c, want_visible, own_cell) if pool == 0
                      else table_reachable_apart(distance, next_hop, cell, c))
                if ok:
                    if seen == k:
                        return c
                    seen += 1
            if not counting or seen == 0:
                break
            k = integer(rng, seen)
    return cell


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _destination(destinations, free, distance, next_hop, visible, params, cell, rng):
    """:func:`pick_destination` on the arrays it reads."""
    d = _by_rejection(destinations, distance, next_hop, visible, params, cell, rng)
    if d >= 0:
        return d
    return _exactly(destinations, free, distance, next_hop, visible, params, cell, rng)


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _draw(w, params, cell, rng):
    """:func:`pick_destination` where a kernel calls it: :func:`_destination` on the five arrays it reads,
    so that no second kernel is compiled (nor passed the world's eleven) for it."""
    return _destination(w.destination_cells, w.free_cells, w.distance, w.next_hop, w.visible, params, cell, rng)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def pick_destination(w, params, cell, rng):
    """A destination candidate that ``cell`` sees (``visible``) or does not (``hidden``), reachable
    (or ``cell`` itself, with ``own_cell: included``).

    Rejection sampling first (cheap when many qualify), then an exact uniform draw among those that
    qualify; when none does, any reachable candidate, then any reachable free cell; a cell with no
    way out is its own destination (the predator stays).
    """
    return _destination(w.destination_cells, w.free_cells, w.distance, w.next_hop, w.visible, params, cell, rng)


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _aim(visible, distance, next_hop, state, prey):
    """:func:`retarget` up to the draw: ``PURSUING`` (heading for a prey it sees), ``EXPLORING`` when
    a fresh destination must be drawn (it has none, stands on it or cannot reach it), -1 unchanged."""
    cell = state[CELL]
    if prey >= 0 and visible[cell, prey]:
        state[DESTINATION] = prey
        return PURSUING
    if (state[DESTINATION] == cell or state[DESTINATION] < 0
            or table_distance(distance, next_hop, cell, state[DESTINATION]) < 0):
        return EXPLORING
    return -1


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def retarget(w, params, state, prey, rng):
    """Pursue a prey it sees; else a fresh destination when it has none, stands on it or cannot reach it."""
    behaviour = _aim(w.visible, w.distance, w.next_hop, state, prey)
    if behaviour == EXPLORING:
        state[DESTINATION] = _draw(w, params, np.int64(state[CELL]), rng)
    return behaviour


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _go(state, nxt):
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
    if _aim(w.visible, w.distance, w.next_hop, state, prey) == EXPLORING:
        state[DESTINATION] = _draw(w, params, np.int64(cell), rng)
    if params[RANDOMNESS] > 0.0 and uniform(rng) < params[RANDOMNESS]:
        return _go(state, w.neighbours[cell, integer(rng, 6)])
    return _go(state, table_next(w.distance, w.next_hop, cell, state[DESTINATION]))


@numba.njit(cache=True, no_cfunc_wrapper=True)
def turn_step(w, params, state, prey, rng):
    """One sub-step of the turn form, or with ``WHOLE_TURN`` all ``REACH`` of them (cells moved).

    A sub-step (see the module docstring): the first of a turn draws a random turn (one random move)
    or the turn's behaviour, destination (:func:`retarget`) and hops at that behaviour's speed; the
    later ones carry them out (re-targeting first unless ``targeting: turn``); the last of the turn's
    ``REACH`` closes it: with ``targeting: turn`` a prey seen from where it ended is pursued.
    """
    visible, distance, next_hop, neighbours = w.visible, w.distance, w.next_hop, w.neighbours
    r = params[RANDOMNESS]
    random_turn = params[RANDOM_TURN] > 0.0
    target_turn = params[TARGET_TURN] > 0.0
    reach = int(params[REACH])
    moved = 0
    for _ in range(reach if params[WHOLE_TURN] > 0.0 else 1):
        i = state[SUBSTEP]
        if i == 0:
            if random_turn and r > 0.0 and uniform(rng) < r:
                state[PLANNED] = RANDOM_MOVE
            else:
                behaviour = _aim(visible, distance, next_hop, state, prey)
                if behaviour == EXPLORING:
                    state[DESTINATION] = _draw(w, params, np.int64(state[CELL]), rng)
                if behaviour >= 0:
                    state[BEHAVIOUR] = behaviour
                speed = params[PURSUIT_SPEED] if state[BEHAVIOUR] == PURSUING else params[SPEED]
                state[PLANNED] = hops(speed, rng)
        planned = state[PLANNED]
        if planned == RANDOM_MOVE:
            if i == 0:
                moved += _go(state, neighbours[state[CELL], integer(rng, 6)])
        elif i < planned:
            if not target_turn and i > 0:
                behaviour = _aim(visible, distance, next_hop, state, prey)
                if behaviour == EXPLORING:
                    state[DESTINATION] = _draw(w, params, np.int64(state[CELL]), rng)
                if behaviour >= 0:
                    state[BEHAVIOUR] = behaviour
            cell = state[CELL]
            if not random_turn and r > 0.0 and uniform(rng) < r:
                moved += _go(state, neighbours[cell, integer(rng, 6)])
            else:
                moved += _go(state, table_next(distance, next_hop, cell, state[DESTINATION]))
        i += 1
        if i >= reach:
            i = 0
            # the lab's C++ updates after a random turn too (predator.pursue_after_random_turn)
            after_random = params.shape[0] > PURSUE_AFTER_RANDOM and params[PURSUE_AFTER_RANDOM] > 0.0
            if target_turn and (planned != RANDOM_MOVE or after_random) and prey >= 0 and visible[state[CELL], prey]:
                state[DESTINATION] = prey
                state[BEHAVIOUR] = PURSUING
        state[SUBSTEP] = i
    return moved


# inlined into the filters' loops that call it (one call site each): no compile of its own for them
@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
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
        state[DESTINATION] = _draw(w, params, np.int64(cell), rng)


@numba.njit(cache=True, no_cfunc_wrapper=True)
def place_many(w, params, cells, prey, rng, states):
    """:func:`place` of row ``i`` of ``states`` at ``cells[i]``, for every row: the same draws in the
    same order, in one loop with the destination draw's rejection sampling inlined (its rest,
    :func:`_exactly`, is called when that fails; a call per state given the world's eleven arrays cost
    several times the draw: 1,000 states took ~0.3 ms that way)."""
    # views numba does not reference-count (hexplan.views): the inlined draw would count each per state
    destinations, free = borrowed(w.destination_cells), borrowed(w.free_cells)
    distance, next_hop, visible = borrowed(w.distance), borrowed(w.next_hop), borrowed(w.visible)
    params, rng = borrowed(params), borrowed(rng)
    cells, states = borrowed(cells), borrowed(states)
    turn_form = params[TURN_FORM] > 0.0
    for i in range(states.shape[0]):
        cell = np.int64(cells[i])
        states[i, CELL] = cell
        seen = prey >= 0 and visible[cell, prey]
        if turn_form:
            states[i, SUBSTEP] = 0
            states[i, PLANNED] = 0
            states[i, DESTINATION] = prey if seen else cell
            states[i, BEHAVIOUR] = PURSUING if seen else EXPLORING
        elif seen:
            states[i, DESTINATION] = prey
        else:
            states[i, DESTINATION] = _destination(destinations, free, distance, next_hop, visible, params, cell, rng)
