"""Batched numba kernels shared by the belief filters: the predator model applied to many states.

:func:`kernels_for` binds the batch loops (the template :mod:`hexplan_plugins.filters._batch`) to a
predator model's own kernels with :func:`hexplan.kernels.bind`, so the filters never know its rules
and the loops are compiled once, then loaded from numba's disk cache by later processes. A compile
or a load must never land inside an episode (a real-time world does not wait), so :func:`warm_up`
runs every loop once on a world at the filters' construction: after it, an episode calls only loops
already compiled for the exact argument types the filters pass.

:func:`reactive_rows` is the exact one-turn move distribution of the ``reactive`` predator, for the
occupancy filter when the model is that plugin's (see :func:`reactive_rules`).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numba
import numpy as np

from hexplan.kernels import bind
from hexplan.rules import captured


@numba.njit(cache=True)
def place_everywhere(w, params, cell, prey, rng, state):
    """Fallback ``place`` for predator models without one: every element of the state is ``cell``."""
    for i in range(state.shape[0]):
        state[i] = cell


@numba.njit(cache=True)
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


def kernels_for(model) -> Kernels:
    """The batch loops around ``model``'s kernels (a :class:`hexplan.PredatorModel`), compiled once.

    They are the template :mod:`hexplan_plugins.filters._batch` bound to the model's kernels (see
    :func:`hexplan.kernels.bind`): cached on disk when the kernels are importable module functions.
    """
    from hexplan_plugins.filters import _batch

    bound = bind(_batch, predator_spawn=model.spawn, predator_step=model.step, predator_moves=model.moves,
                 predator_place=model.place or place_everywhere)
    return Kernels(bound.spawn_many, bound.place_many, bound.propagate, bound.turn_outcomes)


def warm_up(kernels: Kernels, w, params: np.ndarray, state_size: int, capture: tuple[int, float, bool]) -> None:
    """Compile every loop of ``kernels`` for world ``w`` now, with the argument types filters pass.

    The types are the filters' own (Python ``int``/``bool``/``float`` scalars, C-contiguous int32 state
    arrays, a uint64[2] stream); a world whose arrays differ in read-only flags or dtypes gets its own
    specialisation here, not in its first episode. Cheap when already compiled (one call each).
    """
    code, radius, los = int(capture[0]), float(capture[1]), bool(capture[2])
    rng = np.ones(2, dtype=np.uint64)
    cell = int(w.free_cells[0]) if w.free_cells.shape[0] else 0
    states = np.zeros((1, int(state_size)), dtype=np.int32)
    kernels.spawn_many(w, params, cell, rng, states)
    kernels.place_many(w, params, np.array([cell], dtype=np.int32), cell, rng, states)
    alive = np.zeros(1, dtype=np.bool_)
    for advance in (False, True):
        kernels.propagate(w, params, states, cell, -1, advance, True, code, radius, los, rng, alive)
    kernels.turn_outcomes(w, params, np.array([cell], dtype=np.int32), cell, int(state_size), code, radius, los, rng,
                          np.zeros((1, 1), dtype=np.int32))


def signatures(kernels: Kernels) -> int:
    """How many specialisations the loops of ``kernels`` hold (a compile adds one: tests use it)."""
    return sum(len(k.signatures) for k in kernels)


# -- the reactive predator's exact one-turn distribution --------------------------------------------------
#
# The occupancy filter needs, for every cell c with mass, the distribution of where a plausible state
# at c (``place``) ends after one turn. Sampling the kernels costs ~1 us a draw and a fresh table per
# prey cell; for the ``reactive`` model the distribution is a short enumeration of its kernels'
# branches instead: the destination (uniform over the candidates ``pick_destination`` accepts, or the
# prey when seen), the number of sub-steps (``moves``: whole or whole + 1), each sub-step's random move
# (probability ``randomness``, one of six, a wall meaning stay) or next hop. A row depends on the prey
# only through pursuit and captures, so rows of cells out of the prey's influence are cached per world.

RULE_WHOLE, RULE_FRAC, RULE_RANDOMNESS, RULE_VISIBLE = 0, 1, 2, 3


def reactive_rules(model) -> np.ndarray | None:
    """``[whole, frac, randomness, visible]`` when ``model`` runs the ``reactive`` plugin's kernels, else None.

    The check is on the kernels themselves, not the name: a model that wraps or replaces any of them
    gets the generic sampled tables.
    """
    try:
        from hexplan_plugins.predators import reactive
    except Exception:  # the predator plugin is not importable: nothing to be exact about
        return None
    if not (model.step is reactive.step and model.moves is reactive.moves and model.place is reactive.place):
        return None
    p = model.params
    speed = float(p[reactive.SPEED])
    whole = int(speed)
    visible = 1.0 if int(p[reactive.DESTINATIONS]) == reactive.VISIBLE else 0.0
    return np.array([whole, speed - whole, float(p[reactive.RANDOMNESS]), visible], dtype=np.float64)


def reactive_reach(rules: np.ndarray) -> int:
    """The most sub-steps one turn can take under ``rules``."""
    return int(rules[RULE_WHOLE]) + (1 if rules[RULE_FRAC] > 0 else 0)


@numba.njit(cache=True)
def _destinations(w, want_visible, x, out):
    """The destinations ``pick_destination`` draws uniformly from at ``x`` (a multiset), into ``out``."""
    cands = w.destination_cells
    n = 0
    if cands.shape[0] > 0:
        for i in range(cands.shape[0]):
            d = cands[i]
            if d != x and w.distance[x, d] > 0 and w.visible[x, d] == want_visible:
                out[n] = d
                n += 1
        if n == 0:
            for i in range(cands.shape[0]):
                if w.distance[x, cands[i]] > 0:
                    out[n] = cands[i]
                    n += 1
    if n == 0:
        for i in range(w.free_cells.shape[0]):
            if w.distance[x, w.free_cells[i]] > 0:
                out[n] = w.free_cells[i]
                n += 1
    if n == 0:
        out[0] = x
        n = 1
    return n


@numba.njit(cache=True)
def _push(stack_i, stack_w, top, x, d, j, fixed, weight):
    stack_i[top, 0] = x
    stack_i[top, 1] = d
    stack_i[top, 2] = j
    stack_i[top, 3] = fixed
    stack_w[top] = weight
    return top + 1


@numba.njit(cache=True)
def reactive_row(w, rules, c, prey, code, radius, los, scratch, touched, stack_i, stack_w, choice):
    """One turn's end-cell distribution from a ``place``d state at ``c``, the prey at ``prey`` (-1: none).

    Adds the probabilities into ``scratch`` (zero on entry) and lists the cells it touched in
    ``touched``; returns how many. Mass that a capture ends (at the start or after any sub-step) is
    left out, as the sampled tables drop those draws.
    """
    whole = int(rules[RULE_WHOLE])
    frac = rules[RULE_FRAC]
    r = rules[RULE_RANDOMNESS]
    want_visible = rules[RULE_VISIBLE] > 0.5
    n = 0
    if prey >= 0 and captured(w, prey, c, code, radius, los):
        return 0
    top = 0
    # d == c: the first sub-step picks a destination (or pursues), as after ``place``
    if frac < 1.0:
        top = _push(stack_i, stack_w, top, c, c, whole, 0, 1.0 - frac)
    if frac > 0.0:
        top = _push(stack_i, stack_w, top, c, c, whole + 1, 0, frac)
    while top > 0:
        top -= 1
        x = stack_i[top, 0]
        d = stack_i[top, 1]
        j = stack_i[top, 2]
        fixed = stack_i[top, 3]
        weight = stack_w[top]
        if j == 0:
            if scratch[x] == 0.0:
                touched[n] = x
                n += 1
            scratch[x] += weight
            continue
        if fixed == 0:
            if prey >= 0 and w.visible[x, prey]:
                d = prey
            elif d == x or d < 0 or w.distance[x, d] < 0:
                m = _destinations(w, want_visible, x, choice)
                share = weight / m
                for i in range(m):
                    top = _push(stack_i, stack_w, top, x, choice[i], j, 1, share)
                continue
        moves_to = w.next_hop[x, d]
        if moves_to < 0:
            moves_to = x
        for k in range(7):
            if k == 6:
                if r >= 1.0:
                    continue
                nxt = moves_to
                share = weight * (1.0 - r)
            else:
                if r <= 0.0:
                    continue
                nxt = w.neighbours[x, k]
                if nxt < 0:
                    nxt = x
                share = weight * r / 6.0
            if prey >= 0 and captured(w, prey, nxt, code, radius, los):
                continue
            top = _push(stack_i, stack_w, top, nxt, d, j - 1, 0, share)
    return n


@numba.njit(cache=True)
def reactive_turn(w, rules, belief, prey, affected, code, radius, los, cache_idx, cache_p, cache_n,
                  scratch, touched, stack_i, stack_w, choice, out):
    """``out``: the belief over cells after one reactive turn, the prey (just moved) at ``prey``.

    Cells with mass and ``affected`` (the prey can change their row: pursuit or a capture within the
    turn's reach) get a row with the prey; the others a prey-free row cached in ``cache_*`` (``cache_n``
    -1: not computed yet). Captured mass is dropped: ``out`` sums to at most ``belief``'s total.
    """
    out[:] = 0.0
    cells = w.free_cells
    for i in range(cells.shape[0]):
        c = cells[i]
        b = belief[c]
        if b <= 0.0:
            continue
        if affected[c]:
            n = reactive_row(w, rules, c, prey, code, radius, los, scratch, touched, stack_i, stack_w, choice)
            for t in range(n):
                x = touched[t]
                out[x] += b * scratch[x]
                scratch[x] = 0.0
            continue
        if cache_n[c] < 0:
            n = reactive_row(w, rules, c, -1, code, radius, los, scratch, touched, stack_i, stack_w, choice)
            if n > cache_idx.shape[1]:  # wider than a turn's reach allows: use it, never overrun the cache
                for t in range(n):
                    x = touched[t]
                    out[x] += b * scratch[x]
                    scratch[x] = 0.0
                continue
            for t in range(n):
                x = touched[t]
                cache_idx[c, t] = x
                cache_p[c, t] = scratch[x]
                scratch[x] = 0.0
            cache_n[c] = n
        for t in range(cache_n[c]):
            out[cache_idx[c, t]] += b * cache_p[c, t]
