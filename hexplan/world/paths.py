"""Shortest paths on the movement graph: hop distances and next-hop tables.

Both tables are dense ``(N, N)`` arrays (int16 while ``N < 32768``): 2 x 15.6 MB for the 2,791 cells of
a radius-30 arena. Up to :data:`COMPILED_FROM` cells they are computed with scipy and numpy (a few
milliseconds for a lab-sized world); larger worlds are filled by numba kernels, one breadth-first search
per source, so their cost is ``O(N * E)`` time and no temporaries beyond the tables themselves.
Compiling those kernels costs about half a second of a first run, more than scipy and numpy take below
that size; both give the same tables (``tests/test_world.py``). Worlds above
:data:`hexplan.world.routes.ALL_PAIRS_LIMIT` cells compute the same answers on demand instead
(:mod:`hexplan.world.routes`).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hexplan._numba_cache import install as _guard_numba_cache

_guard_numba_cache()  # before any cached kernel loads (a broken or shared numba cache never crashes a run)

#: Tie rules of :func:`next_hops`, as the kernels number them.
TIE_RULES = {"first": 0, "euclidean": 1}
#: Worlds of at least this many cells get their tables from the numba kernels (``method="auto"``).
COMPILED_FROM = 1500
#: Methods of :func:`hop_distances` and :func:`next_hops`.
METHODS = ("auto", "numpy", "kernel")


def _use_kernel(method: str, n: int) -> bool:
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    return method == "kernel" or (method == "auto" and n >= COMPILED_FROM)


def movement_neighbours(grid_neighbours: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Neighbour table of the movement graph: a neighbour is kept only when both cells are free.

    Parameters
    ----------
    grid_neighbours : (N, 6) int array
        Neighbour ids in the grid's neighbour order, -1 off the grid (``HexGrid.neighbours``).
    free : (N,) bool array
        Whether each cell is free of obstacles.

    Returns
    -------
    (N, 6) int32 array, -1 where the neighbour is off the grid or either cell is occluded.
    """
    nb = np.where(grid_neighbours >= 0, grid_neighbours, 0)
    ok = (grid_neighbours >= 0) & free[nb] & free[:, None]
    return np.where(ok, grid_neighbours, -1).astype(np.int32)


def _table_dtype(n: int) -> type:
    return np.int16 if n < 32768 else np.int32


@numba.njit(cache=True, nogil=True)
def fill_row(neighbours, target, dist, queue):
    """Hop distances to ``target`` (``dist``; -1 out of reach), by breadth-first search from it.

    Equal, entry for entry, to column ``target`` of :func:`hop_distances` (the graph is undirected):
    the all-pairs search is this, once per cell, and a large world's route store one row of it at a
    time (:mod:`hexplan.world.routes`). Returns how many cells it reached (the first ones of ``queue``,
    in order).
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
def _all_pairs_bfs(neighbours, out):
    queue = np.empty(neighbours.shape[0], dtype=np.int32)
    for s in range(neighbours.shape[0]):
        fill_row(neighbours, s, out[s], queue)
    return out


def hop_distances(neighbours: np.ndarray, method: str = "auto") -> np.ndarray:
    """All-pairs hop distances on the movement graph.

    Parameters
    ----------
    neighbours : (N, 6) int array
        The movement graph (:func:`movement_neighbours`).
    method : {"auto", "numpy", "kernel"}
        scipy's breadth-first shortest paths (``"numpy"``), or the numba kernel (``"kernel"``);
        ``"auto"``: the kernel from :data:`COMPILED_FROM` cells.

    Returns
    -------
    (N, N) int16 array (int32 from 32,768 cells): ``distance[a, b]`` in cells, -1 when ``b`` cannot be
    reached from ``a``; 0 on the diagonal, also for occluded cells.
    """
    n = len(neighbours)
    out = np.empty((n, n), dtype=_table_dtype(n))
    if _use_kernel(method, n):
        return _all_pairs_bfs(np.ascontiguousarray(neighbours, dtype=np.int32), out)
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import shortest_path

    rows, cols = np.nonzero(neighbours >= 0)
    graph = csr_matrix((np.ones(len(rows)), (rows, neighbours[rows, cols])), shape=(n, n))
    for start in range(0, n, 512):  # float64 rows: 512 at a time bounds the temporary
        block = shortest_path(graph, method="D", unweighted=True, indices=np.arange(start, min(n, start + 512)))
        out[start:start + 512] = np.where(np.isinf(block), -1, block)
    return out


# inlined: the all-pairs table calls it once per pair
@numba.njit(cache=True, nogil=True, inline="always")
def hop_from_row(neighbours, positions, tie, target, dist, s):
    """The next cell from ``s`` towards ``target`` given every cell's distance to it (``dist``), by the
    rule of :func:`next_hops`: ``s`` itself at the target, -1 out of reach. The all-pairs table is
    this for every pair, and a large world's route store one pair at a time."""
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
        # float64, as the lab computes it: its exact ties are decided by this rounding
        dx = positions[a, 0] - positions[target, 0]
        dy = positions[a, 1] - positions[target, 1]
        length = math.sqrt(dx * dx + dy * dy)
        if length < best_len:
            best, best_len = a, length
    return best


@numba.njit(cache=True, nogil=True)
def _next_hops(neighbours, distance, positions, tie, out):
    for s in range(neighbours.shape[0]):
        for d in range(neighbours.shape[0]):
            out[s, d] = hop_from_row(neighbours, positions, tie, d, distance[:, d], s)  # column d: distances to d
    return out


def next_hops(neighbours: np.ndarray, distance: np.ndarray, positions: np.ndarray, tie: str = "euclidean",
              method: str = "auto") -> np.ndarray:
    """Next cell on a shortest path from every source to every destination.

    Parameters
    ----------
    neighbours : (N, 6) int array
        The movement graph (:func:`movement_neighbours`); its column order is the neighbour order.
    distance : (N, N) int array
        Hop distances (:func:`hop_distances`).
    positions : (N, 2) float64 array
        Cell centres used by ``tie="euclidean"``. To reproduce the lab's ``astar`` tables pass
        ``HexGrid.canonical_positions``: many candidates are at exactly equal distance in exact
        arithmetic, and the lab's choice between them is decided by the rounding of its stored centres.
    tie : {"euclidean", "first"}
        Among the neighbours ``a`` of ``s`` with ``distance[a, d] == distance[s, d] - 1``: the one whose
        centre is nearest to ``d``'s (the first in neighbour order on equal float64 distance), as the
        lab's ``astar`` tables do; or simply the first in neighbour order.
    method : {"auto", "numpy", "kernel"}
        As :func:`hop_distances`'s (the same float64 arithmetic either way).

    Returns
    -------
    (N, N) int16 array (int32 from 32,768 cells): ``next_hop[s, d]``; ``s`` itself when ``s == d``
    (also for occluded cells), -1 when ``d`` cannot be reached from ``s``.
    """
    if tie not in TIE_RULES:
        raise ValueError(f"unknown tie rule {tie!r}; expected one of {sorted(TIE_RULES)}")
    n = len(neighbours)
    out = np.empty((n, n), dtype=_table_dtype(n))
    if _use_kernel(method, n):
        return _next_hops(
            np.ascontiguousarray(neighbours, dtype=np.int32), np.ascontiguousarray(distance),
            np.ascontiguousarray(positions, dtype=np.float64), TIE_RULES[tie], out,
        )
    # the kernel's loop, a neighbour column at a time over all pairs: the first qualifying neighbour,
    # or the one nearest the destination (strictly: the first on equal float64 length)
    positions = np.asarray(positions, dtype=np.float64)
    best = np.full((n, n), -1, dtype=np.int64)
    best_len = np.full((n, n), np.inf)
    below = distance.astype(np.int64) - 1
    for k in range(neighbours.shape[1]):
        a = np.asarray(neighbours[:, k], dtype=np.int64)
        has = a >= 0
        at = np.where(has, a, 0)
        qualifies = has[:, None] & (distance[at, :] == below)
        if tie == "first":
            take = qualifies & (best < 0)
        else:
            dx = positions[at, 0][:, None] - positions[None, :, 0]
            dy = positions[at, 1][:, None] - positions[None, :, 1]
            length = np.sqrt(dx * dx + dy * dy)
            take = qualifies & (length < best_len)
            best_len = np.where(take, length, best_len)
        best = np.where(take, a[:, None], best)
    own = np.broadcast_to(np.arange(n)[:, None], (n, n))
    out[:] = np.where(distance > 0, best, np.where(distance == 0, own, -1))
    return out
