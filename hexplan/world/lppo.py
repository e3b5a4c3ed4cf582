"""Locations where planning pays off: centrality, its derivative product, LPPO selection and TLPPO options.

Following Espinosa et al., a cell is worth planning at when the centrality of the movement graph
changes sharply across it along all three grid axes: the product of the three directional
derivatives is large there.
"""

from __future__ import annotations

import numba
import numpy as np

from hexplan.grid import OPPOSITE_PAIRS
from hexplan.world.paths import COMPILED_FROM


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
    zero_products: str = "skip",
) -> np.ndarray:
    """LPPO cell ids (sorted) from the derivative product.

    ``"top-k"``: walk the distinct values downward taking every cell at the current value until at least
    ``k`` are taken (the lab's rule). ``"percent"``: the same with ``k = ceil(percent% of free cells)``.
    ``"threshold"``: every free cell with product >= ``threshold``. ``endpoints`` are added.

    ``zero_products``: ``"skip"`` stops top-k and percent before the value 0, ``"keep"`` walks on into
    it as the lab's code does. A product of 0 means the centrality is flat along some axis: nothing
    there distinguishes the cell, and in an open arena most cells tie at 0, so keeping the tie makes
    every cell an LPPO (the lab's open world 00_00: 307 of 331 products are 0).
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
            if taken >= k or (v == 0 and zero_products == "skip"):
                break
            at = cells[values == v]
            chosen_list.append(at)
            taken += len(at)
        chosen = np.concatenate(chosen_list) if chosen_list else np.array([], dtype=np.int64)
    out = set(int(c) for c in chosen) | {int(e) for e in endpoints}
    return np.array(sorted(out), dtype=np.int32)


@numba.njit(cache=True, nogil=True)
def _unblocked_options(dist_rows, hop_rows, is_lppo, free, ok, j0):
    """Columns ``j0 ...`` of the options matrix ``ok``, from the distance and next-hop rows of their
    LPPOs (``dist_rows[j, c]``: from ``c`` to the ``j``-th LPPO given)."""
    n = free.shape[0]
    passes = np.zeros(n, dtype=np.bool_)
    order = np.empty(n, dtype=np.int64)
    for jj in range(dist_rows.shape[0]):
        j = j0 + jj
        dist = dist_rows[jj]
        hop = hop_rows[jj]
        # cells in increasing distance to the target (counting sort), so a cell's next hop is settled first
        top = 0
        for c in range(n):
            top = max(top, dist[c])
        counts = np.zeros(top + 2, dtype=np.int64)
        for c in range(n):
            d = dist[c]
            if d >= 0:
                counts[d + 1] += 1
        for d in range(1, top + 2):
            counts[d] += counts[d - 1]
        m = counts[top + 1]
        for c in range(n):
            d = dist[c]
            if d >= 0:
                order[counts[d]] = c
                counts[d] += 1
        for i in range(m):
            c = order[i]
            d = dist[c]
            if d <= 1:
                passes[c] = False
            else:
                h = hop[c]
                passes[c] = is_lppo[h] or passes[h]
            ok[c, j] = free[c] and not passes[c]


#: LPPOs whose rows are computed at a time for the options of a large world (bounds the memory).
_OPTION_CHUNK = 64


def _unblocked(lppo: np.ndarray, is_lppo: np.ndarray, distance, next_hop, free: np.ndarray) -> np.ndarray:
    from hexplan.world.routes import RouteTable

    n = len(free)
    ok = np.zeros((n, len(lppo)), dtype=np.bool_)
    for j0 in range(0, len(lppo), _OPTION_CHUNK):
        chunk = lppo[j0:j0 + _OPTION_CHUNK]
        if isinstance(distance, RouteTable):
            dist_rows, hop_rows = distance.routes.rows(chunk)
        else:
            dist_rows = np.ascontiguousarray(distance[:, chunk].T)
            hop_rows = np.ascontiguousarray(next_hop[:, chunk].T)
        _unblocked_options(dist_rows, hop_rows, is_lppo, free, ok, j0)
    return ok


def _unblocked_options_numpy(lppo, is_lppo, distance, next_hop, free):
    """:func:`_unblocked_options` with numpy: all targets at once, one distance layer at a time (a cell's
    next hop towards a target is one layer nearer, so it is settled before the cell)."""
    to = distance[:, lppo].astype(np.int64)  # (N, L): each cell's distance to each target
    hop = next_hop[:, lppo].astype(np.int64)
    passes = np.zeros(to.shape, dtype=np.bool_)
    flat = to.ravel()
    order = np.argsort(flat, kind="stable")
    layers = np.searchsorted(flat[order], np.arange(2, int(flat.max(initial=0)) + 2))
    for lo, hi in zip(layers[:-1], layers[1:]):  # distance 2, 3, ...: nearer cells pass through nothing
        cells, targets = np.divmod(order[lo:hi], to.shape[1])
        h = hop[cells, targets]
        passes[cells, targets] = is_lppo[h] | passes[h, targets]
    return (to >= 0) & free[:, None] & ~passes


def tlppo_options(lppo: np.ndarray, distance: np.ndarray, next_hop: np.ndarray, visible: np.ndarray, free: np.ndarray,
                  rule: str = "unblocked", goal: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each cell, the LPPOs TLPPO may branch to from there, as CSR arrays.

    Parameters
    ----------
    lppo : (L,) int array
        The LPPO cells (sorted).
    distance, next_hop : (N, N) int arrays, or :class:`~hexplan.world.routes.RouteTable`
        Hop distances and next hops (:mod:`hexplan.world.paths`, or a large world's on-demand rows);
        "the shortest path" below is the one these next hops trace.
    visible : (N, N) bool array
        Line of sight (used by ``rule="visible"``).
    free : (N,) bool array
        Free cells; occluded cells have no options.
    rule : {"unblocked", "visible"}
        ``"unblocked"`` (the lab's): LPPO ``l`` is an option of ``c`` iff the shortest path from ``c`` to
        ``l`` passes through no other LPPO (``c`` and ``l`` themselves excepted). ``"visible"`` (the
        paper's wording): the reachable LPPOs that ``c`` sees. Either way an LPPO is its own option (a
        "wait").
    goal : int, optional
        When given, every free cell that can reach ``goal`` keeps a way forward (:func:`forward_options`):
        a cell none of whose options is nearer the goal than itself gets the first LPPO on its shortest
        path to the goal as an extra option (the goal itself when no LPPO lies on that path). Following
        such options from any cell reaches the goal, whatever the LPPO and options rules chose.

    Returns
    -------
    ptr : (N + 1,) int32 array
    idx : (M,) int32 array
        The options of cell ``c`` are ``idx[ptr[c]:ptr[c + 1]]``, in increasing id order.
    added : (K, 2) int32 array
        The ``(cell, option)`` pairs added to keep a way forward (empty without ``goal``).
    """
    n = len(free)
    lppo = np.ascontiguousarray(lppo, dtype=np.int64)
    is_lppo = np.zeros(n, dtype=np.bool_)
    is_lppo[lppo] = True
    if rule == "unblocked":
        from hexplan.world.routes import RouteTable

        if n < COMPILED_FROM and not isinstance(distance, RouteTable):
            # numpy below that size: compiling the kernel costs more than numpy takes there
            ok = _unblocked_options_numpy(lppo, is_lppo, np.asarray(distance), np.asarray(next_hop),
                                          np.ascontiguousarray(free, dtype=np.bool_))
        else:
            ok = _unblocked(lppo, is_lppo, distance, next_hop, np.ascontiguousarray(free, dtype=np.bool_))
    elif rule == "visible":
        sub = distance[:, lppo]
        ok = (sub >= 0) & visible[:, lppo] & free[:, None]
    else:
        raise ValueError(f"unknown options rule {rule!r}; expected 'unblocked' or 'visible'")
    ok[lppo, np.arange(len(lppo))] = True
    targets = lppo
    added = np.zeros((0, 2), dtype=np.int32)
    if goal is not None:
        added = forward_options(ok, lppo, is_lppo, distance, next_hop, free, goal)
        if len(added):
            targets = np.union1d(lppo, added[:, 1]).astype(np.int64)
            if len(targets) > len(lppo):  # the goal, when it is no LPPO: one more column
                column = np.searchsorted(targets, lppo)
                wide = np.zeros((n, len(targets)), dtype=np.bool_)
                wide[:, column] = ok
                ok = wide
            ok[added[:, 0], np.searchsorted(targets, added[:, 1])] = True
    ptr = np.zeros(n + 1, dtype=np.int32)
    ptr[1:] = np.cumsum(ok.sum(axis=1))
    idx = np.nonzero(ok)[1]
    return ptr, targets[idx].astype(np.int32), added


def forward_options(ok: np.ndarray, lppo: np.ndarray, is_lppo: np.ndarray, distance: np.ndarray, next_hop: np.ndarray,
                    free: np.ndarray, goal: int) -> np.ndarray:
    """The options to add so that every free cell that can reach ``goal`` has one nearer the goal.

    ``ok[c, j]`` says whether LPPO ``lppo[j]`` is an option of cell ``c``. A cell ``c`` with no option
    nearer the goal than itself is *stuck*: whatever TLPPO picks there, it cannot make progress through
    its options alone (an arena whose LPPOs are all far off its corridors, or the ``visible`` rule in a
    maze, leaves many such cells). Each stuck cell gets the first LPPO on its shortest path to the goal,
    or the goal if none lies on it. That option is strictly nearer the goal, and it has such an option
    in turn, so by induction the options graph leads every cell to the goal.

    Returns the ``(cell, option)`` pairs, as a (K, 2) int32 array sorted by cell.
    """
    to_goal = np.asarray(distance[:, goal]).astype(np.int64)
    hop_to_goal = np.asarray(next_hop[:, goal]).astype(np.int64)
    option_to_goal = to_goal[lppo]
    nearer = (option_to_goal[None, :] >= 0) & (option_to_goal[None, :] < to_goal[:, None])
    stuck = np.flatnonzero(free & (to_goal > 0) & ~(ok & nearer).any(axis=1))
    if len(stuck) == 0:
        return np.zeros((0, 2), dtype=np.int32)
    # walk every stuck cell's path to the goal at once, one hop per round, until an LPPO or the goal
    target = np.full(len(stuck), -1, dtype=np.int64)
    cur = stuck.copy()
    pending = np.arange(len(stuck))
    while len(pending):
        cur = hop_to_goal[cur]
        hit = is_lppo[cur] | (cur == goal)
        target[pending[hit]] = cur[hit]
        pending, cur = pending[~hit], cur[~hit]
    return np.stack([stuck, target], axis=1).astype(np.int32)
