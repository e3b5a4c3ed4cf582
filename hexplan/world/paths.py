"""Shortest paths on the movement graph: hop distances and next-hop tables."""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path


def movement_neighbours(grid_neighbours: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Neighbour table of the movement graph: a neighbour is kept only when both cells are free."""
    nb = np.where(grid_neighbours >= 0, grid_neighbours, 0)
    ok = (grid_neighbours >= 0) & free[nb] & free[:, None]
    return np.where(ok, grid_neighbours, -1).astype(np.int32)


def hop_distances(neighbours: np.ndarray) -> np.ndarray:
    """All-pairs hop distances (int16; -1 when unreachable, 0 on the diagonal even for obstacles)."""
    n = len(neighbours)
    rows, cols = np.nonzero(neighbours >= 0)
    graph = csr_matrix((np.ones(len(rows)), (rows, neighbours[rows, cols])), shape=(n, n))
    d = shortest_path(graph, method="D", unweighted=True, directed=False)
    out = np.where(np.isfinite(d), d, -1).astype(np.int16)
    return out


def next_hops(neighbours: np.ndarray, distance: np.ndarray, positions: np.ndarray, tie: str = "euclidean") -> np.ndarray:
    """Next cell on a shortest path from every source to every destination.

    Among the neighbours ``a`` of ``s`` with ``distance[a, d] == distance[s, d] - 1``, ``tie="euclidean"``
    takes the one nearest in straight line to ``d`` (first in neighbour order on equal distance), as the
    lab's ``astar`` tables do; ``tie="first"`` takes the first in neighbour order. ``next_hop[s, s] = s``;
    -1 when ``d`` is unreachable from ``s``.
    """
    n = len(neighbours)
    dist = distance.astype(np.int32)
    best = np.full((n, n), -1, dtype=np.int32)
    best_len = np.full((n, n), np.inf)
    for k in range(neighbours.shape[1]):
        a = neighbours[:, k]
        has = a >= 0
        a_safe = np.where(has, a, 0)
        on_path = has[:, None] & (dist[a_safe, :] == dist - 1) & (dist > 0)
        if tie == "euclidean":
            # float64, computed as the lab does, so that its exact ties stay ties.
            dx = positions[a_safe, 0][:, None] - positions[None, :, 0]
            dy = positions[a_safe, 1][:, None] - positions[None, :, 1]
            length = np.sqrt(dx * dx + dy * dy)
        else:
            length = np.zeros((n, n))
        take = on_path & (length < best_len)
        best = np.where(take, a_safe[:, None], best)
        best_len = np.where(take, length, best_len)
    idx = np.arange(n)
    best[idx, idx] = idx
    return best.astype(np.int16 if n < 32768 else np.int32)
