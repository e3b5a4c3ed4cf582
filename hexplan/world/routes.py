"""Distances and next hops for kernels and Python alike, from all-pairs tables or computed on demand.

Up to :data:`ALL_PAIRS_LIMIT` cells a world holds the dense ``(N, N)`` int16 tables of
:mod:`hexplan.world.paths` (2 x 241 MB at 10,981 cells, so not beyond). Larger worlds hold a
:class:`Routes` instead: one row per *target* ``t``, computed by a breadth-first search from ``t`` the
first time it is asked for, giving every cell's hop distance to ``t``; a cell's next hop towards
``t`` is read off that row among its six neighbours (with the same tie rule as the tables, so every
answer equals the table's). Rows live in a store of
a fixed number of slots (least recently used rows are recomputed later), so memory is linear in
``N``. Targets are few in practice: the goal, the LPPOs, a predator's destination, the cell it chases.

Kernels read both forms through :func:`path_distance`, :func:`path_next` and :func:`reachable`, which
take a :class:`~hexplan.world.WorldArrays`: its ``distance``/``next_hop`` fields are the tables
(empty in a large world) and its ``route_*`` fields the store (empty in a small one). The fields keep
one type in both forms, so each kernel compiles once. The store is written by the kernels that read
it: a large world's :class:`WorldArrays` must not be shared by threads running at the same time
(processes each have their own copy).
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: The largest world (in cells) that holds all-pairs distance and next-hop tables; larger worlds
#: compute rows on demand (:class:`Routes`). Radius 50 (7,651 cells) is below it, radius 60 above.
ALL_PAIRS_LIMIT = 8192
#: Memory for the rows of a large world's route store (at least ``len(lppo) + 257`` rows are kept):
#: 6,110 rows of the 10,981 at radius 60, 2,214 of 30,301 at radius 100. Pages are touched as rows fill.
ROUTE_STORE_BYTES = 128 << 20
#: Most cells a world may have: distances and cell ids are int16 in every table and row.
MAX_CELLS = 32767


@numba.njit(cache=True, nogil=True)
def fill_row(neighbours, target, dist, queue):
    """Hop distances to ``target`` (``dist``; -1 out of reach), by breadth-first search from it.

    Equal, entry for entry, to column ``target`` of :func:`~hexplan.world.paths.hop_distances` (the
    graph is undirected). Returns how many cells it reached (the first ones of ``queue``, in order).
    """
    dist[:] = -1
    dist[target] = 0
    queue[0] = target
    head, tail = 0, 1
    while head < tail:
        c = queue[head]
        head += 1
        dc = dist[c] + 1
        for k in range(neighbours.shape[1]):
            a = neighbours[c, k]
            if a >= 0 and dist[a] < 0:
                dist[a] = dc
                queue[tail] = a
                tail += 1
    return tail


@numba.njit(cache=True, nogil=True)
def hop_from_row(neighbours, positions, tie, target, dist, s):
    """The next cell from ``s`` towards ``target`` given the distances to it (``dist``), by the rule of
    :func:`~hexplan.world.paths.next_hops`: ``s`` itself at the target, -1 out of reach."""
    ds = dist[s]
    if ds <= 0:
        return s if s == target else -1
    best = -1
    best_len = math.inf
    for k in range(neighbours.shape[1]):
        a = neighbours[s, k]
        if a < 0 or dist[a] != ds - 1:
            continue
        if tie == 0:
            return a
        # float64, as the tables compute it: exact ties are decided by this rounding
        dx = positions[a, 0] - positions[target, 0]
        dy = positions[a, 1] - positions[target, 1]
        length = math.sqrt(dx * dx + dy * dy)
        if length < best_len:
            best, best_len = a, length
    return best


@numba.njit(cache=True, nogil=True)
def _hop_row(neighbours, positions, tie, target, dist, hop):
    for s in range(dist.shape[0]):
        hop[s] = hop_from_row(neighbours, positions, tie, target, dist, s)


@numba.njit(cache=True, nogil=True)
def route_slot(w, target):
    """The store slot holding ``target``'s row, computed now if absent (evicting the least recently used)."""
    state = w.route_state  # [use clock, slots in use, rows computed]
    s = w.route_slot[target]
    if s < 0:
        if state[1] < w.route_target.shape[0]:
            s = state[1]
            state[1] += 1
        else:
            s = 0
            for i in range(1, w.route_stamp.shape[0]):
                if w.route_stamp[i] < w.route_stamp[s]:
                    s = i
            w.route_slot[w.route_target[s]] = -1
        queue = np.empty(w.neighbours.shape[0], dtype=np.int32)
        fill_row(w.neighbours, target, w.route_distance[s], queue)
        state[2] += 1
        w.route_target[s] = target
        w.route_slot[target] = s
    state[0] += 1
    w.route_stamp[s] = state[0]
    return s


# The three accessors take cells of any integer type (kernels pass int32 state entries and int64
# cells alike) and call their int64 bodies: each body compiles once, whoever calls it.
@numba.njit(inline="always", no_cfunc_wrapper=True)
def reachable(w, a, b):
    """Whether ``b`` can be reached from ``a`` (``distance[a, b] >= 0``): always for ``a == b``."""
    return _reachable(w, np.int64(a), np.int64(b))


@numba.njit(inline="always", no_cfunc_wrapper=True)
def path_distance(w, a, b):
    """Hop distance from ``a`` to ``b``, -1 when out of reach (``distance[a, b]``)."""
    return _path_distance(w, np.int64(a), np.int64(b))


@numba.njit(inline="always", no_cfunc_wrapper=True)
def path_next(w, a, b):
    """The next cell from ``a`` towards ``b`` (``next_hop[a, b]``): ``a`` when equal, -1 when out of reach."""
    return _path_next(w, np.int64(a), np.int64(b))


@numba.njit(cache=True, nogil=True, no_cfunc_wrapper=True)
def _reachable(w, a, b):
    if a == b:
        return True
    ca = w.component[a]
    return ca >= 0 and ca == w.component[b]


@numba.njit(cache=True, nogil=True, no_cfunc_wrapper=True)
def _path_distance(w, a, b):
    if w.distance.shape[0] > 0:
        return np.int64(w.distance[a, b])
    if not _reachable(w, a, b):
        return np.int64(-1)
    if a == b:
        return np.int64(0)
    return np.int64(w.route_distance[route_slot(w, b), a])


@numba.njit(cache=True, nogil=True, no_cfunc_wrapper=True)
def _path_next(w, a, b):
    if w.next_hop.shape[0] > 0:
        return np.int64(w.next_hop[a, b])
    if a == b:
        return np.int64(a)
    if not _reachable(w, a, b):
        return np.int64(-1)
    return np.int64(hop_from_row(w.neighbours, w.tie_positions, w.tie, b, w.route_distance[route_slot(w, b)], a))


def components(neighbours: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Connected component of each free cell in the movement graph (0, 1, ...), -1 on obstacles."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(free)
    rows, cols = np.nonzero(neighbours >= 0)
    graph = csr_matrix((np.ones(len(rows), dtype=np.int8), (rows, neighbours[rows, cols])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    # renumber by first appearance among free cells, so labels do not depend on scipy's numbering
    free_ids = np.flatnonzero(free)
    _, first, inverse = np.unique(labels[free_ids], return_index=True, return_inverse=True)
    rank = np.empty(len(first), dtype=np.int32)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first), dtype=np.int32)
    out = np.full(n, -1, dtype=np.int32)
    out[free_ids] = rank[inverse]
    return out


class Routes:
    """A large world's route store: per-target rows computed on demand (see the module docstring).

    ``rows`` slots of ``N`` int16 distances each (a next hop is read off its target's row, among the
    cell's six neighbours, when asked for). :meth:`distance` and
    :meth:`next_hop` give table-like views for Python callers; kernels use the ``WorldArrays`` fields.
    """

    def __init__(self, neighbours: np.ndarray, component: np.ndarray, tie_positions: np.ndarray, tie: int, rows: int):
        n = len(component)
        if n > MAX_CELLS:
            raise ValueError(f"a world of {n} cells exceeds the {MAX_CELLS} cells int16 tables can index")
        rows = max(1, min(int(rows), n))
        self.neighbours = np.ascontiguousarray(neighbours, dtype=np.int32)
        self.component = component
        self.tie_positions = np.ascontiguousarray(tie_positions, dtype=np.float64)
        self.tie = int(tie)
        self.slot = np.full(n, -1, dtype=np.int32)
        self.target = np.full(rows, -1, dtype=np.int32)
        self.stamp = np.zeros(rows, dtype=np.int64)
        self.state = np.zeros(3, dtype=np.int64)  # use clock, slots in use, rows computed
        self.distance_rows = np.zeros((rows, n), dtype=np.int16)
        self._w = None

    @staticmethod
    def default_rows(cells: int, lppo: int) -> int:
        """Slots for a world of ``cells`` cells and ``lppo`` LPPOs: :data:`ROUTE_STORE_BYTES` worth, and
        room for every LPPO, the goal and 256 more targets whatever that budget says."""
        return min(cells, max(ROUTE_STORE_BYTES // (2 * cells), lppo + 257))

    def bind(self, w) -> None:
        """The ``WorldArrays`` whose fields are this store (so Python and kernels share its rows)."""
        self._w = w

    def row(self, target: int) -> tuple[np.ndarray, np.ndarray]:
        """``target``'s distance and next-hop rows (entry ``c``: from ``c`` towards ``target``), as copies."""
        if self._w is None:  # not bound to kernels' arrays yet (while the world is computed): no store
            dist, hop = self.rows(np.array([target]))
            return dist[0], hop[0]
        s = int(route_slot(self._w, int(target)))
        dist = self.distance_rows[s].copy()
        hop = np.empty(len(dist), dtype=np.int16)
        _hop_row(self.neighbours, self.tie_positions, self.tie, int(target), dist, hop)
        return dist, hop

    def rows(self, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance and next-hop rows of ``targets`` as ``(len(targets), N)`` arrays, without the store."""
        n = len(self.component)
        dist = np.empty((len(targets), n), dtype=np.int16)
        hop = np.empty((len(targets), n), dtype=np.int16)
        queue = np.empty(n, dtype=np.int32)
        for i, t in enumerate(np.asarray(targets, dtype=np.int64)):
            fill_row(self.neighbours, int(t), dist[i], queue)
            _hop_row(self.neighbours, self.tie_positions, self.tie, int(t), dist[i], hop[i])
        return dist, hop

    def distance(self) -> "RouteTable":
        return RouteTable(self, 0)

    def next_hop(self) -> "RouteTable":
        return RouteTable(self, 1)


class RouteTable:
    """Reads like the ``(N, N)`` table it stands for (``t[a, b]``, ``t[:, b]``, ``t[a, cells]``), one
    target row at a time. ``np.asarray(t)`` builds the whole table: ``O(N^2)``, for exports only."""

    dtype = np.dtype(np.int16)
    ndim = 2

    def __init__(self, routes: Routes, which: int):
        self.routes = routes
        self.which = which  # 0: distances (symmetric), 1: next hops
        n = len(routes.component)
        self.shape = (n, n)

    def _row(self, target: int) -> np.ndarray:
        return self.routes.row(target)[self.which]

    def __getitem__(self, key):
        if not isinstance(key, tuple) or len(key) != 2:
            raise IndexError("a route table is indexed by [sources, target]")
        src, dst = key
        w = self.routes._w
        if w is not None and isinstance(src, (int, np.integer)) and isinstance(dst, (int, np.integer)):
            return np.int16(_path_distance(w, int(src), int(dst)) if self.which == 0 else _path_next(w, int(src), int(dst)))
        if np.ndim(dst) == 0 and not isinstance(dst, slice):
            return self._row(int(dst))[src]
        if self.which == 0 and np.ndim(src) == 0 and not isinstance(src, slice):
            return self._row(int(src))[dst]  # distances are symmetric: one row serves a whole source
        if isinstance(dst, slice):
            dst = np.arange(self.shape[1])[dst]
        dst = np.asarray(dst)
        if isinstance(src, slice):
            return np.stack([self._row(int(t))[src] for t in dst.ravel()], axis=-1).reshape(len(np.arange(self.shape[0])[src]), *dst.shape)
        s, d = np.broadcast_arrays(np.asarray(src), dst)
        out = np.empty(s.shape, dtype=self.dtype)
        for t in np.unique(d):
            at = d == t
            out[at] = self._row(int(t))[s[at]]
        return out

    def __array__(self, dtype=None, copy=None):
        full = np.stack([self._row(t) for t in range(self.shape[1])], axis=1)
        return full if dtype is None else full.astype(dtype)

    def astype(self, dtype) -> np.ndarray:
        return np.asarray(self).astype(dtype)
