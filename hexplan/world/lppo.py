"""Locations where planning pays off: centrality, its derivative product, LPPO selection and TLPPO options.

Following Espinosa et al., a cell is worth planning at when the centrality of the movement graph
changes sharply across it along all three grid axes: the product of the three directional
derivatives is large there.
"""

from __future__ import annotations

import numba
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
    """Eigenvector centrality of the movement graph: its adjacency matrix's principal eigenvector.

    Parameters
    ----------
    neighbours : (N, 6) int array
        The movement graph (``-1`` for no edge).
    free : (N,) bool array
        Free cells; occluded cells get 0.
    tol, max_iter :
        Convergence tolerance (sum of absolute changes) and iteration cap of the power-iteration fallback,
        used only when the sparse eigensolver does not converge.

    Returns
    -------
    (N,) float64 array, non-negative, summing to 1 over free cells (all zeros without free cells).

    Notes
    -----
    Computed with ARPACK (``scipy.sparse.linalg.eigsh``) on the symmetric adjacency matrix. On a
    disconnected graph the principal eigenvector lives on the component with the largest eigenvalue and
    is 0 elsewhere, as the definition implies (the lab's truncated iteration does not have this
    property: see :func:`truncated_centrality`). Unlike ``networkx.eigenvector_centrality`` the result is
    normalised to sum 1, the normalisation the lab uses, so both centralities are on one scale.

    References
    ----------
    P. Bonacich, "Power and centrality: a family of measures", American Journal of Sociology 92 (1987).
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.linalg import ArpackNoConvergence, eigsh

    n = len(free)
    rows, cols = np.nonzero(neighbours >= 0)
    if len(rows) == 0:
        c = free.astype(np.float64)
        return c / c.sum() if c.sum() > 0 else c
    adjacency = csr_matrix((np.ones(len(rows)), (rows, neighbours[rows, cols])), shape=(n, n))
    try:
        _, vectors = eigsh(adjacency, k=1, which="LA", tol=1e-14, maxiter=max(10 * n, 1000), v0=free.astype(np.float64) + 1e-3)
        c = np.abs(vectors[:, 0])
    except (ArpackNoConvergence, ValueError):
        # Power iteration on A + I: same eigenvectors as A, no oscillation on bipartite parts.
        nb = np.where(neighbours >= 0, neighbours, 0)
        has = neighbours >= 0
        c = free.astype(np.float64) / max(free.sum(), 1)
        for _ in range(max_iter):
            nxt = (c + np.where(has, c[nb], 0.0).sum(axis=1)) * free
            nxt /= nxt.sum()
            if np.abs(nxt - c).sum() < tol:
                break
            c = nxt
    c = np.where(free, c, 0.0)
    c[c < 1e-15 * c.max()] = 0.0  # ARPACK's round-off outside the leading component
    return c / c.sum()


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


@numba.njit(cache=True, nogil=True)
def _unblocked_options(lppo, is_lppo, distance, next_hop, free):
    n = free.shape[0]
    ok = np.zeros((n, lppo.shape[0]), dtype=np.bool_)
    passes = np.zeros(n, dtype=np.bool_)
    order = np.empty(n, dtype=np.int64)
    for j in range(lppo.shape[0]):
        target = lppo[j]
        # cells in increasing distance to the target (counting sort), so a cell's next hop is settled first
        top = 0
        for c in range(n):
            top = max(top, distance[c, target])
        counts = np.zeros(top + 2, dtype=np.int64)
        for c in range(n):
            d = distance[c, target]
            if d >= 0:
                counts[d + 1] += 1
        for d in range(1, top + 2):
            counts[d] += counts[d - 1]
        m = counts[top + 1]
        for c in range(n):
            d = distance[c, target]
            if d >= 0:
                order[counts[d]] = c
                counts[d] += 1
        for i in range(m):
            c = order[i]
            d = distance[c, target]
            if d <= 1:
                passes[c] = False
            else:
                h = next_hop[c, target]
                passes[c] = is_lppo[h] or passes[h]
            ok[c, j] = free[c] and not passes[c]
    return ok


def tlppo_options(lppo: np.ndarray, distance: np.ndarray, next_hop: np.ndarray, visible: np.ndarray, free: np.ndarray, rule: str = "unblocked") -> tuple[np.ndarray, np.ndarray]:
    """For each cell, the LPPOs TLPPO may branch to from there, as CSR arrays.

    Parameters
    ----------
    lppo : (L,) int array
        The LPPO cells (sorted).
    distance, next_hop : (N, N) int arrays
        Hop distances and next hops (:mod:`hexplan.world.paths`); "the shortest path" below is the one
        these next hops trace.
    visible : (N, N) bool array
        Line of sight (used by ``rule="visible"``).
    free : (N,) bool array
        Free cells; occluded cells have no options.
    rule : {"unblocked", "visible"}
        ``"unblocked"`` (the lab's): LPPO ``l`` is an option of ``c`` iff the shortest path from ``c`` to
        ``l`` passes through no other LPPO (``c`` and ``l`` themselves excepted). ``"visible"`` (the
        paper's wording): the reachable LPPOs that ``c`` sees. Either way an LPPO is its own option (a
        "wait").

    Returns
    -------
    ptr : (N + 1,) int32 array
    idx : (M,) int32 array
        The options of cell ``c`` are ``idx[ptr[c]:ptr[c + 1]]``, in increasing id order.
    """
    n = len(free)
    lppo = np.ascontiguousarray(lppo, dtype=np.int64)
    is_lppo = np.zeros(n, dtype=np.bool_)
    is_lppo[lppo] = True
    if rule == "unblocked":
        ok = _unblocked_options(lppo, is_lppo, np.ascontiguousarray(distance), np.ascontiguousarray(next_hop), np.ascontiguousarray(free, dtype=np.bool_))
    elif rule == "visible":
        sub = distance[:, lppo]
        ok = (sub >= 0) & visible[:, lppo] & free[:, None]
    else:
        raise ValueError(f"unknown options rule {rule!r}; expected 'unblocked' or 'visible'")
    ok[lppo, np.arange(len(lppo))] = True
    ptr = np.zeros(n + 1, dtype=np.int32)
    ptr[1:] = np.cumsum(ok.sum(axis=1))
    idx = np.nonzero(ok)[1]
    return ptr, lppo[idx].astype(np.int32)
