"""Kernel template: the predator model applied to many states at once, for the belief filters.

Bound to a :class:`hexplan.PredatorModel`'s kernels by :func:`hexplan_plugins.filters._kernels.kernels_for`
(:func:`hexplan.kernels.bind`), so that the loops are compiled once and loaded from disk afterwards.
"""

from __future__ import annotations

import numba
import numpy as np

from hexplan.kernels import slot
from hexplan.rules import captured
from hexplan.views import borrowed, borrowed_world
from hexplan_plugins.filters._kernels import Sight, consistent

predator_spawn = slot("PredatorModel.spawn")
predator_step = slot("PredatorModel.step")
predator_moves = slot("PredatorModel.moves")
predator_place = slot("PredatorModel.place, or _kernels.place_everywhere")
predator_table_turns = slot("PredatorModel.table_turns, or _kernels.no_table_turns")


# Each loop borrows its arguments in place (views of the same types, :func:`hexplan.views.borrowed`) rather
# than through a second function: every compiled function that calls the predator's kernels links and
# optimises their code again, so a wrapper per loop was a whole compile of them more.

@numba.njit(cache=True)
def spawn_many(w, params, prey, rng, states):
    """``spawn`` into every row of ``states``."""
    w, params, rng, states = borrowed_world(w), borrowed(params), borrowed(rng), borrowed(states)
    for i in range(states.shape[0]):
        predator_spawn(w, params, prey, rng, states[i])


@numba.njit(cache=True)
def place_many(w, params, cells, prey, rng, states):
    """``place`` row ``i`` of ``states`` at ``cells[i]``."""
    w, params, cells, rng, states = borrowed_world(w), borrowed(params), borrowed(cells), borrowed(rng), borrowed(states)
    for i in range(states.shape[0]):
        predator_place(w, params, np.int64(cells[i]), prey, rng, states[i])


@numba.njit(cache=True, inline="always")
def _masks(sight, prey, seen, condition, code, radius, los, cells):
    """Per cell: whether a predator there catches the prey, and whether it fits the observation."""
    caught = np.zeros(cells, dtype=np.bool_)
    fits = np.zeros(cells, dtype=np.bool_)
    for c in range(cells):
        caught[c] = captured(sight, prey, c, code, radius, los)
        fits[c] = consistent(sight, c, prey, seen, condition, code, radius, los)
    return caught, fits


@numba.njit(cache=True)
def propagate(w, params, states, prey, seen, advance, condition, code, radius, los, rng, alive):
    """Advance every state by one predator turn (``moves`` sub-steps of ``step``) and flag those
    consistent with the observation.

    The prey has just moved to ``prey``. A state is rejected when the prey's move put it within reach
    (a capture), when any of its ``moves`` sub-steps catches the prey, or when it ends inconsistent
    with what was seen (:func:`consistent`). ``advance=False`` only checks. Returns the survivors.
    """
    params, states, rng, alive = borrowed(params), borrowed(states), borrowed(rng), borrowed(alive)
    w = borrowed_world(w)
    # the capture rule and the observation read two of the world's arrays: a tuple of those two is
    # passed, not the world's eleven (each array of an argument costs reference-count calls per call)
    sight = Sight(w.positions, w.visible)
    # with more states than cells, both tests are read from per-cell masks made once
    masked = states.shape[0] >= w.positions.shape[0]
    caught, fits = _masks(sight, prey, seen, condition, code, radius, los, w.positions.shape[0] if masked else 0)
    kept = 0
    for i in range(states.shape[0]):
        s = states[i]
        ok = not (caught[s[0]] if masked else captured(sight, prey, s[0], code, radius, los))
        if ok and advance:
            k = predator_moves(params, rng)
            for _ in range(k):
                predator_step(w, params, s, prey, rng)
                if caught[s[0]] if masked else captured(sight, prey, s[0], code, radius, los):
                    ok = False
                    break
        if ok:
            ok = fits[s[0]] if masked else consistent(sight, np.int64(s[0]), prey, seen, condition, code, radius, los)
        alive[i] = ok
        if ok:
            kept += 1
    return kept


@numba.njit(cache=True)
def propagate_table(w, params, states, prey, seen, advance, condition, code, radius, los, rng, alive, table):
    """:func:`propagate` with the model's :attr:`~hexplan.PredatorModel.table` for ``w`` (non-empty): one
    call of ``table_turns`` moves every state, instead of ``step`` per state. The same distribution,
    another random stream; the predator's ``step`` is not compiled into it.
    """
    params, states, rng, alive, table = borrowed(params), borrowed(states), borrowed(rng), borrowed(alive), borrowed(table)
    w = borrowed_world(w)
    sight = Sight(w.positions, w.visible)
    caught, fits = _masks(sight, prey, seen, condition, code, radius, los, w.positions.shape[0])
    for i in range(states.shape[0]):
        alive[i] = not caught[states[i, 0]]
    if advance:
        predator_table_turns(table, params, states, prey, rng, caught, alive)
    kept = 0
    for i in range(states.shape[0]):
        alive[i] = alive[i] and fits[states[i, 0]]
        kept += alive[i]
    return kept

@numba.njit(cache=True)
def turn_outcomes(w, params, cells, prey, state_size, code, radius, los, rng, ends):
    """Sampled end cells of one predator turn from each of ``cells``, the prey (just moved) at ``prey``.

    ``ends[i, m]``: where the m-th sample from a plausible state at ``cells[i]`` (``place``) ends after
    its ``moves`` sub-steps, or -1 when the prey's move or a sub-step is a capture. Returns the largest
    number of sub-steps drawn. ``moves`` is drawn before ``place``: a turn without a sub-step ends
    where it starts whatever the state, so the (costly) placement is skipped.
    """
    scratch = np.zeros(state_size, dtype=np.int32)
    # views kept valid by the arguments and, for ``scratch``, by its use at the end
    w, params, cells, rng, ends, state = (borrowed_world(w), borrowed(params), borrowed(cells), borrowed(rng),
                                          borrowed(ends), borrowed(scratch))
    most = 0
    for i in range(cells.shape[0]):
        c = cells[i]
        caught_at_start = captured(w, prey, c, code, radius, los)
        for m in range(ends.shape[1]):
            if caught_at_start:
                ends[i, m] = -1
                continue
            k = predator_moves(params, rng)
            if k > most:
                most = k
            out = c
            if k > 0:
                predator_place(w, params, np.int64(c), prey, rng, state)
            for _ in range(k):
                predator_step(w, params, state, prey, rng)
                out = state[0]
                if captured(w, prey, out, code, radius, los):
                    out = -1
                    break
            ends[i, m] = out
    return most + 0 * scratch.shape[0]


@numba.njit(cache=True)
def replay(w, params, origin, from_spawn, spawn_prey, history, code, radius, los, rng, out, start, attempts):
    """Fill rows ``start ..`` of ``out`` with states that replay ``history`` unseen; returns the rows filled.

    Each of at most ``attempts`` tries starts from ``origin`` (the last sighting's state) or, with
    ``from_spawn``, a fresh spawn (the prey at ``spawn_prey``), then plays one predator turn per prey
    cell of ``history``; it is rejected as soon as the predator catches or sees the prey (the lab's
    2022 refill).
    """
    scratch = np.empty(out.shape[1], dtype=np.int32)
    w, params, origin, history, rng, out, state = (borrowed_world(w), borrowed(params), borrowed(origin), borrowed(history),
                                                   borrowed(rng), borrowed(out), borrowed(scratch))
    filled = start
    tries = 0
    while filled < out.shape[0] and tries < attempts:
        tries += 1
        if from_spawn:
            predator_spawn(w, params, spawn_prey, rng, state)
        else:
            for k in range(state.shape[0]):
                state[k] = origin[k]
        ok = True
        for h in range(history.shape[0]):
            p = history[h]
            for _ in range(predator_moves(params, rng)):
                predator_step(w, params, state, np.int64(p), rng)
            if captured(w, p, state[0], code, radius, los) or w.visible[p, state[0]]:
                ok = False
                break
        if ok:
            for k in range(state.shape[0]):
                out[filled, k] = state[k]
            filled += 1
    return filled + 0 * scratch.shape[0]
