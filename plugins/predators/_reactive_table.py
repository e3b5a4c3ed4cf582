"""The ``reactive`` predator's table step (its ``PredatorModel.table`` and ``table_step``).

``step`` draws a destination by rejection sampling from the candidates, reading the world's arrays;
a batch of particles that calls it per state pays, per call, for the reference counts of all eleven
of the world's arrays, which costs more than the sub-step itself. The table lists, per cell, the
multiset of candidates that ``pick_destination`` draws uniformly from (:func:`._reactive_transition._destinations`,
the same enumeration the exact transition uses), beside the next hops, sight lines and neighbours, all
in one int32 array; ``table_step`` draws an index into a cell's list instead.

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
from hexplan_plugins.predators._reactive_transition import _destinations
from hexplan_plugins.predators.reactive import CELL, DESTINATION, DESTINATIONS, OWN_CELL, RANDOMNESS, TURN_FORM, VISIBLE

#: The largest table built (int32 entries, 4 bytes each): two cells x cells blocks and the lists; a
#: world too large for it keeps ``step`` (radius 25, 1,951 cells, is about the largest that fits).
MAX_ENTRIES = 12_000_000

# header: cell count, then where each block starts
N_CELLS, AT_VISIBLE, AT_NEXT, AT_NEIGHBOURS, AT_FIRST, AT_LIST, HEADER = range(7)


def build_table(w, params: np.ndarray) -> np.ndarray | None:
    """The table of world ``w`` for the reactive parameters ``params``, or None (turn form, too large,
    or a world whose next hops and distances disagree on what is reachable)."""
    if params[TURN_FORM] > 0.0:
        return None
    n = int(len(w.positions))
    if 2 * n * n + 7 * n + HEADER > MAX_ENTRIES:
        return None
    if not np.array_equal(np.asarray(w.next_hop) < 0, np.asarray(w.distance) < 0):
        return None  # table_step reads "unreachable" from the next hops
    want_visible = bool(int(params[DESTINATIONS]) == VISIBLE)
    own_cell = bool(params[OWN_CELL] > 0.0)
    scratch = np.zeros(max(len(w.destination_cells), len(w.free_cells), 1), dtype=np.int32)
    lists, first = [], np.zeros(n + 1, dtype=np.int64)
    for c in range(n):
        k = _destinations(w, want_visible, own_cell, c, scratch)
        lists.append(scratch[:k].copy())
        first[c + 1] = first[c] + k
    total = int(first[-1])
    size = HEADER + 2 * n * n + 6 * n + (n + 1) + total
    if size > MAX_ENTRIES:
        return None
    table = np.empty(size, dtype=np.int32)
    at = HEADER
    starts = []
    for block in (np.asarray(w.visible).astype(np.int32).ravel(), np.asarray(w.next_hop, dtype=np.int32).ravel(),
                  np.asarray(w.neighbours, dtype=np.int32).ravel(), first.astype(np.int32),
                  np.concatenate(lists).astype(np.int32) if total else np.zeros(0, dtype=np.int32)):
        starts.append(at)
        table[at: at + len(block)] = block
        at += len(block)
    table[:HEADER] = [n, *starts]
    return table


@numba.njit(cache=True)
def table_step(table, params, state, prey, rng):
    """``step`` of the sub-step form, reading the world from :func:`build_table`'s table."""
    n = table[N_CELLS]
    cell = state[CELL]
    dest = state[DESTINATION]
    row = cell * n
    if prey >= 0 and table[table[AT_VISIBLE] + row + prey] != 0:
        dest = prey
    elif dest == cell or dest < 0 or table[table[AT_NEXT] + row + dest] < 0:
        a = table[table[AT_FIRST] + cell]
        dest = table[table[AT_LIST] + a + integer(rng, table[table[AT_FIRST] + cell + 1] - a)]
    state[DESTINATION] = dest
    if params[RANDOMNESS] > 0.0 and uniform(rng) < params[RANDOMNESS]:
        nxt = table[table[AT_NEIGHBOURS] + 6 * cell + integer(rng, 6)]
    else:
        nxt = table[table[AT_NEXT] + row + dest]
    if nxt < 0 or nxt == cell:
        return 0  # a random move into a wall, or no way on: the robot stays
    state[CELL] = nxt
    return 1
