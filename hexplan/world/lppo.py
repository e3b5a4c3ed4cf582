"""Locations where planning pays off: centrality, its derivative product, LPPO selection and TLPPO options.

Following Espinosa et al., a cell is worth planning at when the centrality of the movement graph
changes sharply across it along all three grid axes: the product of the three directional
derivatives is large there.
"""

from __future__ import annotations

import numpy as np

from hexplan.grid import OPPOSITE_PAIRS


def truncated_centrality(neighbours: np.ndarray, free: np.ndarray, depth: int) -> np.ndarray:
    """The lab's centrality: from ones on free cells, ``depth`` times ``c_i <- sum of c_j`` over free
    neighbours ``j``, then normalised to sum 1. Depth 1 is the normalised count of free neighbours."""
    c = free.astype(np.float64)
    nb = np.where(neighbours >= 0, neighbours, 0)
    has = neighbours >= 0
    for _ in range(depth):
        c = np.where(has, c[nb], 0.0).sum(axis=1) * free
    total = c.sum()
    return c / total if total > 0 else c


def eigenvector_centrality(neighbours: np.ndarray, free: np.ndarray, tol: float = 1e-12, max_iter: int = 100_000) -> np.ndarray:
    """Eigenvector centrality of the movement graph (the principal eigenvector, normalised to sum 1).

    Power iteration on ``A + I`` (same eigenvectors as ``A``, but no oscillation on bipartite parts).
    On a disconnected graph the result concentrates on the component with the largest eigenvalue,
    as the definition implies.
    """
    nb = np.where(neighbours >= 0, neighbours, 0)
    has = neighbours >= 0
    c = free.astype(np.float64)
    c /= max(c.sum(), 1.0)
    for _ in range(max_iter):
        nxt = (c + np.where(has, c[nb], 0.0).sum(axis=1)) * free
        nxt /= nxt.sum()
        if np.abs(nxt - c).sum() < tol:
            return nxt
        c = nxt
    return c


def derivative_product(centrality: np.ndarray, grid_neighbours: np.ndarray, free: np.ndarray, absolute: bool = True) -> np.ndarray:
    """Product over the 3 grid axes of ``c[cell + p] - c[cell - p]`` (a missing or occluded neighbour
    counts 0); absolute values of the derivatives when ``absolute``. 0 on occluded cells."""
    c = np.where(free, centrality, 0.0)
    nb = np.where(grid_neighbours >= 0, grid_neighbours, 0)
    val = np.where(grid_neighbours >= 0, c[nb], 0.0)
    prod = np.ones(len(c))
    for p, q in OPPOSITE_PAIRS:
        d = val[:, p] - val[:, q]
        prod *= np.abs(d) if absolute else d
    return np.where(free, prod, 0.0)


def select_lppo(
    product: np.ndarray,
    free: np.ndarray,
    select: str = "top-k",
    k: int = 33,
    threshold: float = 0.0,
    percent: float = 10.0,
    endpoints: tuple[int, ...] = (),
) -> np.ndarray:
    """LPPO cell ids (sorted) from the derivative product.

    ``"top-k"``: walk the distinct values downward taking every cell at the current value until at least
    ``k`` are taken (the lab's rule). ``"percent"``: the same with ``k = ceil(percent% of free cells)``.
    ``"threshold"``: every free cell with product >= ``threshold``. ``endpoints`` are added.
    """
    cells = np.flatnonzero(free)
    values = product[cells]
    if select == "threshold":
        chosen = cells[values >= threshold]
    else:
        if select == "percent":
            k = int(np.ceil(percent / 100.0 * len(cells)))
        chosen_list: list[np.ndarray] = []
        taken = 0
        for v in np.unique(values)[::-1]:
            if taken >= k:
                break
            at = cells[values == v]
            chosen_list.append(at)
            taken += len(at)
        chosen = np.concatenate(chosen_list) if chosen_list else np.array([], dtype=np.int64)
    out = set(int(c) for c in chosen) | {int(e) for e in endpoints}
    return np.array(sorted(out), dtype=np.int32)


def tlppo_options(lppo: np.ndarray, distance: np.ndarray, next_hop: np.ndarray, visible: np.ndarray, free: np.ndarray, rule: str = "unblocked") -> tuple[np.ndarray, np.ndarray]:
    """For each cell, the LPPOs TLPPO may branch to, as CSR arrays ``(ptr, idx)``.

    ``"unblocked"`` (the lab's): LPPO ``l`` is an option of ``c`` iff the shortest path ``c -> l`` passes no
    other LPPO (endpoints excluded); ``"visible"`` (the paper's wording): the reachable LPPOs visible from
    ``c``. Either way ``c`` is its own option when it is an LPPO (a "wait"); occluded cells have none.
    """
    n = len(free)
    is_lppo = np.zeros(n, dtype=bool)
    is_lppo[lppo] = True
    ok = np.zeros((n, len(lppo)), dtype=bool)
    for j, l in enumerate(lppo):
        d = distance[:, l].astype(np.int64)
        reach = (d >= 0) & free
        if rule == "visible":
            ok[:, j] = reach & visible[:, l]
            continue
        # passes[c]: the path c -> l meets an LPPO strictly between c and l; filled in distance order.
        passes = np.zeros(n, dtype=bool)
        hop = next_hop[:, l].astype(np.int64)
        for dist in range(2, int(d.max()) + 1 if reach.any() else 0):
            layer = np.flatnonzero(d == dist)
            h = hop[layer]
            passes[layer] = is_lppo[h] | passes[h]
        ok[:, j] = reach & ~passes
    for j, l in enumerate(lppo):
        ok[l, j] = True
    ptr = np.zeros(n + 1, dtype=np.int32)
    ptr[1:] = np.cumsum(ok.sum(axis=1))
    idx = np.nonzero(ok)[1]
    return ptr, lppo[idx].astype(np.int32)
