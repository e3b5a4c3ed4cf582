"""The ``reactive`` predator's table turns (its ``PredatorModel.table`` and ``table_turns``).

``step`` draws a destination by rejection sampling from the candidates, reading the world's arrays;
a batch of particles that calls it per state pays, per call, for the reference counts of all eleven
of the world's arrays, which costs more than the sub-step itself. The table lists, per cell, the
multiset of candidates that ``pick_destination`` draws uniformly from (:func:`destination_lists`, the
enumeration the exact transition makes with :func:`._reactive_transition._destinations`), beside the
next hops, sight lines and neighbours, all in one int32 array; ``table_turns`` draws an index into a cell's list instead.

Why the distribution is the same: each of ``pick_destination``'s rejection tries draws a candidate
uniformly and accepts it if it qualifies, so an accepted draw is uniform over the qualifying
multiset; after the last try it draws uniformly among them by count; with none qualifying it draws
uniformly among the reachable candidates, then the reachable free cells, then stays: each branch is
uniform over the list the table holds for that cell. The random move and the next hop are read as
``step`` reads them. Only the sub-step form (``randomness_per: step``, ``targeting: step``, one speed)
has a table; the turn form keeps ``step``. ``tests/test_filters_table.py`` checks the end cells of one
turn against the exact transition.
"""

from __future__ import annotations

import numba
import numpy as np

from hexplan.rng import integer, uniform
from hexplan_plugins.predators.reactive import (
    CELL, DESTINATION, DESTINATIONS, OWN_CELL, RANDOMNESS, SPEED, TURN_FORM, VISIBLE,
)

#: The largest table built (int32 entries, 4 bytes each: 64 MB): sight as bits and next hops as 16-bit
#: halves (cells x cells / 32 and / 2 entries) and the lists; a world too large for it keeps ``step``.
MAX_ENTRIES = 16_000_000
#: Next hops are stored in 16 bits: worlds of more cells keep ``step``.
MAX_CELLS = 65_535
NO_HOP = 0xFFFF

# header: cell count, then where each block starts
N_CELLS, AT_VISIBLE, AT_NEXT, AT_NEIGHBOURS, AT_FIRST, AT_LIST, HEADER = range(7)


def build_table(w, params: np.ndarray) -> np.ndarray | None:
    """The table of world ``w`` for the reactive parameters ``params``, or None (turn form, too large,
    or a world whose next hops and distances disagree on what is reachable).

    Sight is one bit per pair of cells and next hops 16 bits each (0xFFFF: unreachable), so that the
    table of a lab world (331 cells) is 0.5 MB, most of it the lists; ``arenas/large.yaml`` (2,791
    cells) has 38 MB, and about 3,600 cells reach :data:`MAX_ENTRIES`.
    """
    if params[TURN_FORM] > 0.0:
        return None
    n = int(len(w.positions))
    pairs = n * n
    if n > MAX_CELLS or HEADER + (pairs + 31) // 32 + (pairs + 1) // 2 + 7 * n + 1 > MAX_ENTRIES:
        return None
    next_hop = np.asarray(w.next_hop)
    if not np.array_equal(next_hop < 0, np.asarray(w.distance) < 0):
        return None  # table_turns reads "unreachable" from the next hops
    want_visible = bool(int(params[DESTINATIONS]) == VISIBLE)
    own_cell = bool(params[OWN_CELL] > 0.0)
    lists = destination_lists(w, want_visible, own_cell)
    first = np.zeros(n + 1, dtype=np.int64)
    first[1:] = np.cumsum([len(x) for x in lists])
    bits = np.packbits(np.asarray(w.visible, dtype=bool).ravel(), bitorder="little")
    bits = np.concatenate([bits, np.zeros(-len(bits) % 4, dtype=np.uint8)]).view("<u4").view(np.int32)
    hops = np.where(next_hop < 0, NO_HOP, next_hop).astype("<u2").ravel()
    hops = np.concatenate([hops, np.zeros(len(hops) % 2, dtype="<u2")]).view("<u4").view(np.int32)
    blocks = (bits, hops, np.asarray(w.neighbours, dtype=np.int32).ravel(), first.astype(np.int32),
              np.concatenate(lists).astype(np.int32))
    size = HEADER + sum(len(b) for b in blocks)
    if size > MAX_ENTRIES:
        return None
    table = np.empty(size, dtype=np.int32)
    at = HEADER
    for i, block in enumerate(blocks):
        table[AT_VISIBLE + i] = at
        table[at: at + len(block)] = block
        at += len(block)
    table[N_CELLS] = n
    return table


def destination_lists(w, want_visible: bool, own_cell: bool) -> list[np.ndarray]:
    """Per cell, the multiset ``pick_destination`` draws uniformly from (in candidate order): what
    :func:`._reactive_transition._destinations` lists, computed with numpy for all cells at once (its
    kernel is not compiled to build a table)."""
    n = int(len(w.positions))
    cells = np.arange(n)
    cands = np.asarray(w.destination_cells, dtype=np.int64)
    free = np.asarray(w.free_cells, dtype=np.int64)
    distance = np.asarray(w.distance)
    reach = distance[:, cands] > 0 if len(cands) else np.zeros((n, 0), dtype=bool)
    own = cands[None, :] == cells[:, None]
    kind = (np.asarray(w.visible)[:, cands] == want_visible) if len(cands) else reach
    wanted = (own & own_cell) | (~own & reach & kind)
    fallback = (distance[:, free] > 0) if len(free) else np.zeros((n, 0), dtype=bool)
    lists = []
    for c in range(n):
        if wanted[c].any():
            lists.append(cands[wanted[c]])
        elif reach[c].any():
            lists.append(cands[reach[c]])
        elif fallback[c].any():
            lists.append(free[fallback[c]])
        else:
            lists.append(np.array([c], dtype=np.int64))
    return [x.astype(np.int32) for x in lists]


@numba.njit(cache=True, inline="always")
def _hop(table, at_next, pair):
    h = (table[at_next + (pair >> 1)] >> (16 * (pair & 1))) & 0xFFFF
    return -1 if h == NO_HOP else h


@numba.njit(cache=True)
def table_turns(table, params, states, prey, rng, stop, alive):
    """One turn of every ``alive`` state (``moves`` sub-steps of the sub-step form's ``step``), reading
    the world from :func:`build_table`'s table; a state whose cell is flagged in ``stop`` after a
    sub-step ends its turn there and is no longer ``alive``.

    One loop with the sub-step written out, not a call per state: each array argument of a call costs
    reference-count calls, more than the sub-step itself.
    """
    n = table[N_CELLS]
    at_visible, at_next, at_neighbours = table[AT_VISIBLE], table[AT_NEXT], table[AT_NEIGHBOURS]
    at_first, at_list = table[AT_FIRST], table[AT_LIST]
    speed = params[SPEED]
    randomness = params[RANDOMNESS]
    whole = int(speed)
    for i in range(states.shape[0]):
        if not alive[i]:
            continue
        k = whole + (1 if uniform(rng) < speed - whole else 0)  # ``moves``: ``hops(speed)``
        for _ in range(k):
            cell = states[i, CELL]
            dest = states[i, DESTINATION]
            row = cell * n
            if prey >= 0 and (table[at_visible + ((row + prey) >> 5)] >> ((row + prey) & 31)) & 1:
                dest = prey
            elif dest == cell or dest < 0 or _hop(table, at_next, row + dest) < 0:
                a = table[at_first + cell]
                dest = table[at_list + a + integer(rng, table[at_first + cell + 1] - a)]
            states[i, DESTINATION] = dest
            if randomness > 0.0 and uniform(rng) < randomness:
                nxt = table[at_neighbours + 6 * cell + integer(rng, 6)]
            else:
                nxt = _hop(table, at_next, row + dest)
            if nxt >= 0:  # else a random move into a wall: the robot stays
                states[i, CELL] = nxt
            if stop[states[i, CELL]]:
                alive[i] = False
                break
