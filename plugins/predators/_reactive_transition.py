"""The ``reactive`` predator's exact one-turn distribution over cells (its ``PredatorModel.transition``).

The occupancy filter needs, for every cell c with mass, the distribution of where a plausible state at
c (``place``) ends after one turn. Sampling the kernels costs ~1 us a draw and a fresh table per prey
cell; for this predator the distribution is a short enumeration of its kernels' branches instead: the
destination (uniform over the candidates ``pick_destination`` accepts, or the prey when seen), the
number of sub-steps (whole or whole + 1 of the speed of its behaviour), each sub-step's random move
(probability ``randomness``, one of six, a wall meaning stay) or next hop; in the turn form, a random
turn (one random move) and a destination kept for the whole turn (``targeting: turn``). A row depends on the prey only through
pursuit and captures, so rows of cells out of the prey's influence are cached per world.

This module repeats the rules of :mod:`hexplan_plugins.predators.reactive`'s kernels in another form:
the two live in one plugin and change together, and ``tests/test_predator_transition.py`` checks the
rows against 20,000 draws of the kernels.
"""

from __future__ import annotations

import numba
import numpy as np

from hexplan.rules import capture_mask, captured
from hexplan.world.routes import path_next, reachable, reachable_apart
from hexplan_plugins.predators.reactive import (
    DESTINATIONS, OWN_CELL, PURSUIT_SPEED, RANDOM_TURN, RANDOMNESS, SPEED, TARGET_TURN, VISIBLE, WHOLE_TURN,
)

(RULE_WHOLE, RULE_FRAC, RULE_RANDOMNESS, RULE_VISIBLE, RULE_PURSUIT_WHOLE, RULE_PURSUIT_FRAC, RULE_RANDOM_TURN,
 RULE_TARGET_TURN, RULE_OWN_CELL, RULE_END_CAPTURE) = range(10)


def rules_of(params: np.ndarray) -> np.ndarray:
    """``[whole, frac, randomness, visible, pursuit whole, pursuit frac, random turn, target turn, own
    cell, capture at the turn's end]`` of the reactive predator's parameter array (whole and frac: of
    the exploration speed)."""
    speed = float(params[SPEED])
    pursuit = float(params[PURSUIT_SPEED]) if len(params) > PURSUIT_SPEED else speed
    visible = 1.0 if int(params[DESTINATIONS]) == VISIBLE else 0.0
    flags = [float(params[i]) if len(params) > i else 0.0 for i in (RANDOM_TURN, TARGET_TURN, OWN_CELL, WHOLE_TURN)]
    return np.array([int(speed), speed - int(speed), float(params[RANDOMNESS]), visible,
                     int(pursuit), pursuit - int(pursuit), *flags], dtype=np.float64)


def reach_of(rules: np.ndarray) -> int:
    """The most sub-steps (so cells) one turn can take under ``rules``."""
    most = max(int(rules[RULE_WHOLE]) + (1 if rules[RULE_FRAC] > 0 else 0),
               int(rules[RULE_PURSUIT_WHOLE]) + (1 if rules[RULE_PURSUIT_FRAC] > 0 else 0))
    if rules[RULE_RANDOM_TURN] > 0 and rules[RULE_RANDOMNESS] > 0:
        most = max(most, 1)
    return most


class ReactiveTransition:
    """The exact turn of a belief over cells for one world (a :class:`hexplan.Transition`).

    ``w``: the world's arrays; ``params``: the reactive model's parameters; ``capture``: the capture
    rule as kernel arguments. The rows of every cell out of any prey's influence are computed here,
    so that the first turns of an episode cost what later ones do.
    """

    def __init__(self, w, params: np.ndarray, capture: tuple[int, float, bool]):
        self.w = w
        self.capture = capture
        self.rules = rules_of(params)
        self.reach = reach_of(self.rules)
        self.size = len(w.positions)
        self.cells = np.ascontiguousarray(w.free_cells, dtype=np.int32)
        width = min(self.size, 3 * self.reach * (self.reach + 1) + 1)  # cells within `reach` hops
        self._row_idx = np.zeros((self.size, width), dtype=np.int32)
        self._row_p = np.zeros((self.size, width), dtype=np.float64)
        self._row_n = np.full(self.size, -1, dtype=np.int64)
        self._scratch = np.zeros(self.size, dtype=np.float64)
        self._touched = np.zeros(self.size, dtype=np.int32)
        choices = max(len(w.destination_cells), len(self.cells), 1)
        depth = 2 * (self.reach + 1)  # a destination draw and a move per sub-step
        self._stack_i = np.zeros((2 + depth * (choices + 7), 4), dtype=np.int64)
        self._stack_w = np.zeros(len(self._stack_i), dtype=np.float64)
        self._choice = np.zeros(choices, dtype=np.int32)
        self._moved = np.zeros(self.size, dtype=np.float64)
        # neighbours with walls pointing at an always-False sentinel, for dilating masks
        self._nb_or_sentinel = np.where(w.neighbours >= 0, w.neighbours, self.size)
        everywhere = np.zeros(self.size)
        everywhere[self.cells] = 1.0
        self.turn_with(everywhere, -1, np.zeros(self.size, dtype=np.bool_))

    def turn(self, belief: np.ndarray, prey: int) -> np.ndarray:
        """The belief over cells after one turn from ``belief``, the prey (just moved) at ``prey``."""
        return self.turn_with(belief, prey, self.affected(prey)).copy()

    def turn_with(self, belief: np.ndarray, prey: int, affected: np.ndarray) -> np.ndarray:
        """:meth:`turn` with the prey's row for the cells of ``affected`` only, the cached prey-free
        row for the others (into a reused buffer: copy it to keep it)."""
        code, radius, los = self.capture
        exact_turn(self.w, self.rules, np.ascontiguousarray(belief, dtype=np.float64), int(prey), affected,
                   code, radius, los, self._row_idx, self._row_p, self._row_n, self._scratch, self._touched,
                   self._stack_i, self._stack_w, self._choice, self._moved)
        return self._moved

    def affected(self, prey: int) -> np.ndarray:
        """Cells whose turn the prey at ``prey`` can change: the predator may see it before a sub-step
        (within ``reach - 1`` hops of a cell seeing the prey) or catch it (within ``reach`` hops of the
        capture zone); each sub-step moves one hop at most."""
        def dilate(mask: np.ndarray, hops: int) -> np.ndarray:
            for _ in range(hops):
                mask = mask | np.append(mask, False)[self._nb_or_sentinel].any(axis=1)
            return mask

        caught = capture_mask(self.w, prey, *self.capture)
        if self.reach == 0:
            return caught
        return dilate(self.w.visible[:, prey].copy(), self.reach - 1) | dilate(caught, self.reach)

    def row(self, cell: int, prey: int) -> np.ndarray:
        """The one-turn distribution from a state placed at ``cell`` (the prey at ``prey``, -1: none),
        as a dense vector over cells."""
        code, radius, los = self.capture
        scratch = np.zeros(self.size)
        touched = np.zeros(self.size, dtype=np.int32)
        exact_row(self.w, self.rules, int(cell), int(prey), code, radius, los, scratch, touched,
                  self._stack_i, self._stack_w, self._choice)
        return scratch


@numba.njit(cache=True)
def _destinations(w, want_visible, own_cell, x, out):
    """The destinations ``pick_destination`` draws uniformly from at ``x`` (a multiset), into ``out``."""
    cands = w.destination_cells
    n = 0
    if cands.shape[0] > 0:
        for i in range(cands.shape[0]):
            d = cands[i]
            if (own_cell and d == x) or (reachable_apart(w, x, d) and w.visible[x, d] == want_visible):
                out[n] = d
                n += 1
        if n == 0:
            for i in range(cands.shape[0]):
                if reachable_apart(w, x, cands[i]):
                    out[n] = cands[i]
                    n += 1
    if n == 0:
        for i in range(w.free_cells.shape[0]):
            if reachable_apart(w, x, w.free_cells[i]):
                out[n] = w.free_cells[i]
                n += 1
    if n == 0:
        out[0] = x
        n = 1
    return n


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)  # a leaf: no compile of its own, whatever its callers pass
def _push(stack_i, stack_w, top, x, d, j, fixed, weight):
    stack_i[top, 0] = x
    stack_i[top, 1] = d
    stack_i[top, 2] = j
    stack_i[top, 3] = fixed
    stack_w[top] = weight
    return top + 1


@numba.njit(cache=True)
def exact_row(w, rules, c, prey, code, radius, los, scratch, touched, stack_i, stack_w, choice):
    """One turn's end-cell distribution from a ``place``d state at ``c``, the prey at ``prey`` (-1: none).

    Adds the probabilities into ``scratch`` (zero on entry) and lists the cells it touched in
    ``touched``; returns how many. Mass that a capture ends (at the start or after any sub-step) is
    left out, as the sampled tables drop those draws.
    """
    r = rules[RULE_RANDOMNESS]
    want_visible = rules[RULE_VISIBLE] > 0.5
    own_cell = rules[RULE_OWN_CELL] > 0.5
    target_turn = rules[RULE_TARGET_TURN] > 0.5
    end_capture = rules[RULE_END_CAPTURE] > 0.5  # only where the turn ends: its last planned hop
    n = 0
    if prey >= 0 and captured(w, prey, c, code, radius, los):
        return 0
    planned = 1.0
    if rules[RULE_RANDOM_TURN] > 0.5:
        # the whole turn is one random move with probability r; sub-steps are never random
        for k in range(6):
            nxt = w.neighbours[c, k]
            if nxt < 0:
                nxt = c
            if r <= 0.0 or (prey >= 0 and captured(w, prey, nxt, code, radius, los)):
                continue
            if scratch[nxt] == 0.0:
                touched[n] = nxt
                n += 1
            scratch[nxt] += r / 6.0
        planned = 1.0 - r
        r = 0.0
    # the speed of the behaviour the turn starts with: a placed state pursues a prey it sees
    if prey >= 0 and w.visible[c, prey]:
        whole = int(rules[RULE_PURSUIT_WHOLE])
        frac = rules[RULE_PURSUIT_FRAC]
    else:
        whole = int(rules[RULE_WHOLE])
        frac = rules[RULE_FRAC]
    kept = 1 if target_turn else 0  # whether a sub-step keeps the destination for the next one
    top = 0
    if planned <= 0.0:
        return n
    # d == c: the first sub-step picks a destination (or pursues), as after ``place``
    if frac < 1.0:
        top = _push(stack_i, stack_w, top, c, c, whole, 0, planned * (1.0 - frac))
    if frac > 0.0:
        top = _push(stack_i, stack_w, top, c, c, whole + 1, 0, planned * frac)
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
            elif d == x or d < 0 or not reachable(w, x, d):
                m = _destinations(w, want_visible, own_cell, x, choice)
                share = weight / m
                for i in range(m):
                    top = _push(stack_i, stack_w, top, x, choice[i], j, 1, share)
                continue
        moves_to = path_next(w, x, d)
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
            if prey >= 0 and (j == 1 or not end_capture) and captured(w, prey, nxt, code, radius, los):
                continue
            top = _push(stack_i, stack_w, top, nxt, d, j - 1, kept, share)
    return n


@numba.njit(cache=True)
def exact_turn(w, rules, belief, prey, affected, code, radius, los, cache_idx, cache_p, cache_n,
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
            n = exact_row(w, rules, np.int64(c), np.int64(prey), code, radius, los, scratch, touched, stack_i, stack_w, choice)
            for t in range(n):
                x = touched[t]
                out[x] += b * scratch[x]
                scratch[x] = 0.0
            continue
        if cache_n[c] < 0:
            n = exact_row(w, rules, np.int64(c), np.int64(-1), code, radius, los, scratch, touched, stack_i, stack_w, choice)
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
