"""Line of sight between cell centres, blocked by the hexagonal tiles of occluded cells."""

from __future__ import annotations

import math

import numba
import numpy as np

from hexplan._numba_cache import install as _guard_numba_cache

_guard_numba_cache()  # before any cached kernel loads (a broken or shared numba cache never crashes a run)

#: The lab's tile rotation: 30 degrees converted to radians twice (see the reference README).
LAB_TILE_ROTATION_DEG = math.radians(30.0)
#: Offset applied to tile edges so that a sight line that only touches a tile is blocked (>0) or not (<0).
TOUCH_EPSILON = 1e-9


def tile_vertices(centres: np.ndarray, radius: float, rotation_deg: float) -> np.ndarray:
    """Vertices ``(M, 6, 2)`` of hexagonal tiles: ``centre + radius * (sin t, cos t)``, t = rotation + k*60 deg.

    Angles are measured from +y, clockwise, as the lab's code does.
    """
    t = np.radians(rotation_deg + 60.0 * np.arange(6))
    offsets = radius * np.column_stack((np.sin(t), np.cos(t)))
    return centres[:, None, :] + offsets[None, :, :]


@numba.njit(cache=True, nogil=True)
def _segment_hits_convex(px, py, qx, qy, verts, eps):
    """Cyrus-Beck clipping of segment p->q against a convex polygon grown (eps>0) or shrunk (eps<0)."""
    n = verts.shape[0]
    # Orientation of the polygon, so that edge normals point outwards whatever the vertex order.
    area = 0.0
    for i in range(n):
        j = (i + 1) % n
        area += verts[i, 0] * verts[j, 1] - verts[j, 0] * verts[i, 1]
    sign = 1.0 if area > 0 else -1.0
    t0, t1 = 0.0, 1.0
    dx, dy = qx - px, qy - py
    for i in range(n):
        j = (i + 1) % n
        ex, ey = verts[j, 0] - verts[i, 0], verts[j, 1] - verts[i, 1]
        norm = math.hypot(ex, ey)
        # outward unit normal
        nx, ny = sign * ey / norm, -sign * ex / norm
        # f(t) = n . (p + t d - v) - eps <= 0 inside
        f0 = nx * (px - verts[i, 0]) + ny * (py - verts[i, 1]) - eps
        fd = nx * dx + ny * dy
        if fd == 0.0:
            if f0 > 0.0:
                return False
        else:
            t = -f0 / fd
            if fd < 0.0:
                if t > t0:
                    t0 = t
            else:
                if t < t1:
                    t1 = t
            if t0 > t1:
                return False
    return True


@numba.njit(cache=True, nogil=True)
def _blocked(ax, ay, bx, by, ox, oy, verts, reach, eps, inner=-1.0):
    """Whether the tile ``verts`` (centre o) meets segment a-b; cheap distance tests first.

    A segment farther than ``reach`` from o misses the tile; one nearer than ``inner`` (a radius inside
    the tile's inscribed circle, -1: no such shortcut) meets it; only those in between are clipped.
    """
    dx, dy = bx - ax, by - ay
    seg2 = dx * dx + dy * dy
    t = ((ox - ax) * dx + (oy - ay) * dy) / seg2 if seg2 > 0.0 else 0.0
    t = min(1.0, max(0.0, t))
    cx, cy = ax + t * dx - ox, ay + t * dy - oy
    d2 = cx * cx + cy * cy
    if d2 > reach * reach:
        return False
    if d2 < inner * inner and inner > 0.0:
        return True
    return _segment_hits_convex(ax, ay, bx, by, verts, eps)


@numba.njit(cache=True, nogil=True)
def _visibility_all_obstacles(centres, free, obstacle_ids, verts, reach, eps):
    """Reference kernel: every pair against every obstacle tile (O(N^2 M)); used by the tests."""
    n = centres.shape[0]
    vis = np.zeros((n, n), dtype=np.bool_)
    for a in range(n):
        if not free[a]:
            continue
        vis[a, a] = True
        for b in range(a + 1, n):
            if not free[b]:
                continue
            blocked = False
            for k in range(obstacle_ids.shape[0]):
                o = obstacle_ids[k]
                if _blocked(centres[a, 0], centres[a, 1], centres[b, 0], centres[b, 1], centres[o, 0], centres[o, 1], verts[k], reach, eps):
                    blocked = True
                    break
            if not blocked:
                vis[a, b] = True
                vis[b, a] = True
    return vis


@numba.njit(cache=True, nogil=True)
def _nearest_cell(px, py, lookup, radius):
    """Id of the cell whose centre is nearest to (px, py) (units of the spacing), -1 off the grid."""
    r_f = py / (math.sqrt(3.0) / 2.0)
    q_f = (2.0 * px - r_f) / 2.0
    s_f = -q_f - r_f
    q, r, s = round(q_f), round(r_f), round(s_f)
    dq, dr, ds = abs(q - q_f), abs(r - r_f), abs(s - s_f)
    if dq > dr and dq > ds:
        q = -r - s
    elif dr > ds:
        r = -q - s
    x, y = int(2 * q + r) + 2 * radius, int(r) + radius
    if x < 0 or y < 0 or x >= lookup.shape[0] or y >= lookup.shape[1]:
        return -1
    return lookup[x, y]


@numba.njit(cache=True, nogil=True)
def _corridor_row(a, centres, free, lookup, radius, near_ptr, near_idx, verts, reach, inner, step, eps, vis, tested):
    """Pairs ``(a, b > a)`` of :func:`_visibility_corridor`, each against only the tiles near its segment."""
    n = centres.shape[0]
    if not free[a]:
        return
    vis[a, a] = True
    ax, ay = centres[a, 0], centres[a, 1]
    hint = -1  # the tile that blocked the last pair: cells in id order are neighbours, often behind it too
    for b in range(a + 1, n):
        if not free[b]:
            continue
        bx, by = centres[b, 0], centres[b, 1]
        pair = a * n + b
        if hint >= 0:
            if _blocked(ax, ay, bx, by, verts[hint, 6, 0], verts[hint, 6, 1], verts[hint, :6], reach, eps, inner):
                continue
            tested[hint] = pair
        length = math.sqrt((bx - ax) ** 2 + (by - ay) ** 2)
        samples = int(math.ceil(length / step)) + 1
        blocked = False
        last = -2
        for i in range(samples):
            t = i / (samples - 1)
            c = _nearest_cell(ax + t * (bx - ax), ay + t * (by - ay), lookup, radius)
            if c == last or c < 0:
                continue
            last = c
            for j in range(near_ptr[c], near_ptr[c + 1]):
                k = near_idx[j]
                if tested[k] == pair:
                    continue
                tested[k] = pair
                o_x, o_y = verts[k, 6, 0], verts[k, 6, 1]
                if _blocked(ax, ay, bx, by, o_x, o_y, verts[k, :6], reach, eps, inner):
                    blocked = True
                    hint = k
                    break
            if blocked:
                break
        if not blocked:
            vis[a, b] = True
            vis[b, a] = True


@numba.njit(cache=True, nogil=True, parallel=True)
def _visibility_corridor(centres, free, lookup, radius, near_ptr, near_idx, verts, reach, inner, step, eps):
    """Each pair against only the obstacle tiles near its segment, rows spread over all cores.

    The segment is sampled every ``step`` at most; the obstacles whose tiles can meet it are among those
    listed near the cell containing some sample (``near_ptr``/``near_idx``, built with a radius that
    covers ``reach + step / 2`` plus the farthest point of a cell from its centre). Row ``a`` tests the
    pairs ``(a, b > a)``, so rows shorten down the table: each parallel task takes row ``i`` and row
    ``n - 1 - i``, an equal share. Every pair is decided by one task alone and writes its own two
    entries, so the result does not depend on the number of threads or their order.
    """
    n = centres.shape[0]
    vis = np.zeros((n, n), dtype=np.bool_)
    for i in numba.prange((n + 1) // 2):
        tested = np.full(verts.shape[0], -1, dtype=np.int64)
        _corridor_row(i, centres, free, lookup, radius, near_ptr, near_idx, verts, reach, inner, step, eps, vis, tested)
        if n - 1 - i != i:
            _corridor_row(n - 1 - i, centres, free, lookup, radius, near_ptr, near_idx, verts, reach, inner, step, eps, vis, tested)
    return vis


#: Below this many cells the pairs are tested on one core: compiling the parallel loop costs more CPU
#: (about 3 s on the first run) than the visibility of a lab-sized world takes to compute.
PARALLEL_CELLS = 2_000


@numba.njit(cache=True, nogil=True)
def _visibility_corridor_serial(centres, free, lookup, radius, near_ptr, near_idx, verts, reach, inner, step, eps):
    """:func:`_visibility_corridor` on one core: the same pairs in the same tasks, the same result."""
    n = centres.shape[0]
    vis = np.zeros((n, n), dtype=np.bool_)
    tested = np.full(verts.shape[0], -1, dtype=np.int64)
    for a in range(n):
        _corridor_row(a, centres, free, lookup, radius, near_ptr, near_idx, verts, reach, inner, step, eps, vis, tested)
    return vis


#: ``method="auto"`` tests with numpy up to this many (pair, obstacle) tests, with the corridor kernel
#: beyond: compiling the kernels costs about 1.3 s of a first run, more than numpy takes below it.
NUMPY_TESTS = 20_000_000


#: Pairs the numpy method tests at once: its intermediates (a dozen float arrays of this length) stay
#: near 100 MB whatever the world's size, where one batch of every pair took 6.8 GB at radius 60.
NUMPY_CHUNK_PAIRS = 1 << 20


def _visibility_numpy(centres, free, verts, reach, eps, chunk=NUMPY_CHUNK_PAIRS):
    """:func:`_visibility_all_obstacles` with numpy: every pair of free cells against every tile, one
    tile at a time, with the kernels' float64 arithmetic in their order (the same matrix). The pairs are
    taken a block of rows at a time, about ``chunk`` pairs each: each pair's answer is its own."""
    n = centres.shape[0]
    cells = np.flatnonzero(free)
    vis = np.zeros((n, n), dtype=np.bool_)
    vis[cells, cells] = True
    m = len(cells)
    row = 0
    while row < m - 1:
        # rows row..end-1 of the upper triangle: row i holds m - 1 - i pairs
        end, pairs = row, 0
        while end < m - 1 and (pairs == 0 or pairs + (m - 1 - end) <= chunk):
            pairs += m - 1 - end
            end += 1
        lengths = m - 1 - np.arange(row, end)
        first = np.repeat(np.arange(row, end), lengths)
        starts = np.cumsum(lengths) - lengths
        second = np.arange(pairs) - np.repeat(starts, lengths) + first + 1
        _numpy_pairs(cells[first], cells[second], centres, verts, reach, eps, vis)
        row = end
    return vis


def _numpy_pairs(a, b, centres, verts, reach, eps, vis):
    """The pairs ``(a[i], b[i])`` of :func:`_visibility_numpy`, their answers written into ``vis``."""
    ax, ay, bx, by = centres[a, 0], centres[a, 1], centres[b, 0], centres[b, 1]
    dx, dy = bx - ax, by - ay
    seg2 = dx * dx + dy * dy
    long = seg2 > 0.0
    seg2_safe = np.where(long, seg2, 1.0)
    blocked = np.zeros(len(a), dtype=np.bool_)
    for k in range(verts.shape[0]):
        ox, oy = verts[k, 6, 0], verts[k, 6, 1]
        # _blocked's cheap test: the segment's nearest point to the tile's centre
        t = np.where(long, ((ox - ax) * dx + (oy - ay) * dy) / seg2_safe, 0.0)
        t = np.minimum(1.0, np.maximum(0.0, t))
        cx, cy = ax + t * dx - ox, ay + t * dy - oy
        near = np.flatnonzero(~blocked & ~(cx * cx + cy * cy > reach * reach))
        if len(near):
            blocked[near] = _hits_convex(ax[near], ay[near], bx[near], by[near], verts[k, :6], eps)
    vis[a[~blocked], b[~blocked]] = True
    vis[b[~blocked], a[~blocked]] = True


def _hits_convex(px, py, qx, qy, verts, eps):
    """:func:`_segment_hits_convex` for many segments against one polygon (the kernel's arithmetic)."""
    m = verts.shape[0]
    area = 0.0
    for i in range(m):
        j = (i + 1) % m
        area += verts[i, 0] * verts[j, 1] - verts[j, 0] * verts[i, 1]
    sign = 1.0 if area > 0 else -1.0
    t0 = np.zeros(len(px))
    t1 = np.ones(len(px))
    out = np.ones(len(px), dtype=np.bool_)
    dx, dy = qx - px, qy - py
    for i in range(m):
        j = (i + 1) % m
        ex, ey = verts[j, 0] - verts[i, 0], verts[j, 1] - verts[i, 1]
        norm = math.hypot(ex, ey)
        nx, ny = sign * ey / norm, -sign * ex / norm
        f0 = nx * (px - verts[i, 0]) + ny * (py - verts[i, 1]) - eps
        fd = nx * dx + ny * dy
        parallel = fd == 0.0
        out &= ~(parallel & (f0 > 0.0))
        t = -f0 / np.where(parallel, 1.0, fd)
        t0 = np.where(~parallel & (fd < 0.0) & (t > t0), t, t0)
        t1 = np.where(~parallel & (fd > 0.0) & (t < t1), t, t1)
        out &= ~(t0 > t1)  # the kernel returns at once; its bounds only tighten, so it would stay out
    return out
@numba.njit(cache=True, nogil=True)
def _near_obstacles(centres, coordinates, obstacle_ids, lookup, radius, within):
    """For each cell, the obstacles (indices into ``obstacle_ids``) whose centres are within ``within``
    of its centre, as CSR arrays in increasing index order. Each obstacle visits only the cells of its
    bounding box in doubled coordinates (x steps half a spacing, y steps sqrt 3 / 2)."""
    n = centres.shape[0]
    reach_x = int(math.ceil(within / 0.5))
    reach_y = int(math.ceil(within / (math.sqrt(3.0) / 2.0)))
    counts = np.zeros(n + 1, dtype=np.int64)
    for rnd in range(2):
        if rnd == 1:
            for c in range(n):
                counts[c + 1] += counts[c]
            near_idx = np.empty(counts[n], dtype=np.int64)
            fill = counts[:n].copy()
        for k in range(obstacle_ids.shape[0]):
            o = obstacle_ids[k]
            ox, oy = coordinates[o, 0], coordinates[o, 1]
            for x in range(ox - reach_x, ox + reach_x + 1):
                if x + 2 * radius < 0 or x + 2 * radius >= lookup.shape[0]:
                    continue
                for y in range(oy - reach_y, oy + reach_y + 1):
                    if y + radius < 0 or y + radius >= lookup.shape[1]:
                        continue
                    c = lookup[x + 2 * radius, y + radius]
                    if c < 0:
                        continue
                    dx, dy = centres[c, 0] - centres[o, 0], centres[c, 1] - centres[o, 1]
                    if dx * dx + dy * dy <= within * within:
                        if rnd == 0:
                            counts[c + 1] += 1
                        else:
                            near_idx[fill[c]] = k
                            fill[c] += 1
    return counts, near_idx


def visibility_matrix(
    centres: np.ndarray,
    free: np.ndarray,
    tiles: str = "exact",
    touch: str = "blocks",
    tile_scale: float = 1.0,
    coordinates: np.ndarray | None = None,
    radius: int | None = None,
    method: str = "auto",
) -> np.ndarray:
    """Line of sight between the centres of every two free cells.

    Parameters
    ----------
    centres : (N, 2) float array
        Cell centres in units of the neighbour spacing (``HexGrid.positions / spacing``).
    free : (N,) bool array
        Whether each cell is free; every occluded cell's hexagonal tile blocks sight.
    tiles : {"exact", "lab"}
        ``"exact"``: pointy-top tiles (vertices at 0 + k*60 degrees from +y, clockwise) that tile the
        layout. ``"lab"``: the lab's tiles, rotated by 0.5236 degrees (its C++ converts 30 degrees to
        radians twice); they reproduce its stored ``cell_visibility`` graphs.
    touch : {"blocks", "passes"}
        Whether a sight line that only touches a tile (through a vertex or along an edge) is blocked.
        Implemented by growing (or shrinking) each tile by 1e-9 spacings.
    tile_scale : float
        Tile circumradius as a multiple of the exact one (spacing / sqrt 3).
    coordinates, radius :
        The grid's doubled coordinates and hex radius (``HexGrid.coordinates``, ``HexGrid.radius``), needed
        by ``method="corridor"``; without them the all-obstacles method is used.
    method : {"auto", "numpy", "corridor", "all"}
        ``"corridor"`` (a numba kernel) tests each pair only against the tiles near its segment (about
        ``O(N^2 L)`` for segments of ``L`` cells), on all cores (numba's threads, ``NUMBA_NUM_THREADS``);
        ``"all"`` (a kernel too) against every tile (``O(N^2 M)`` for ``M`` obstacles); ``"numpy"`` does
        what ``"all"`` does with numpy. All give the same matrix; ``"all"`` is the reference the tests
        compare with. ``"auto"``: ``"numpy"`` up to :data:`NUMPY_TESTS` pair and tile tests (a lab-sized
        world takes tens of milliseconds, where compiling the kernels takes a second), else ``"corridor"``.

    Returns
    -------
    (N, N) bool array, symmetric; ``True`` on the diagonal of free cells. Occluded cells see nothing,
    not even themselves.
    """
    if tiles not in ("exact", "lab"):
        raise ValueError(f"unknown tiles {tiles!r}; expected 'exact' or 'lab'")
    if touch not in ("blocks", "passes"):
        raise ValueError(f"unknown touch rule {touch!r}; expected 'blocks' or 'passes'")
    centres = np.ascontiguousarray(centres, dtype=np.float64)
    free = np.ascontiguousarray(free, dtype=np.bool_)
    tile_radius = tile_scale / math.sqrt(3.0)
    rotation = LAB_TILE_ROTATION_DEG if tiles == "lab" else 0.0
    obstacle_ids = np.flatnonzero(~free).astype(np.int64)
    verts = tile_vertices(centres[obstacle_ids], tile_radius, rotation)
    eps = TOUCH_EPSILON if touch == "blocks" else -TOUCH_EPSILON
    reach = tile_radius + abs(eps) + 1e-12
    if method not in ("auto", "numpy", "corridor", "all"):
        raise ValueError(f"unknown method {method!r}; expected 'auto', 'numpy', 'corridor' or 'all'")
    n_free = int(free.sum())
    if len(obstacle_ids) == 0 and method != "all":
        # nothing blocks: every cell sees every other (the tests compare this with method="all")
        return np.ones((len(free), len(free)), dtype=np.bool_)
    if method == "auto":
        method = "numpy" if n_free * (n_free - 1) // 2 * len(obstacle_ids) <= NUMPY_TESTS else "corridor"
    if method == "numpy":
        oc = centres[obstacle_ids]
        packed = np.concatenate([verts, oc[:, None, :]], axis=1) if len(oc) else np.zeros((0, 7, 2))
        return _visibility_numpy(centres, free, packed, reach, eps)
    if method == "all" or coordinates is None or radius is None:
        return _visibility_all_obstacles(centres, free, obstacle_ids, np.ascontiguousarray(verts), reach, eps)
    # The tiles that can meet a segment lie within `reach` of it; the nearest sample is within step/2
    # of any point of it, and a sample lies within 1/sqrt(3) (a Voronoi cell's circumradius) of the
    # centre of the cell it falls in: list, for each cell, the obstacles within the sum of the three.
    step = 1.0
    near_radius = reach + step / 2.0 + 1.0 / math.sqrt(3.0) + 1e-9
    lookup = np.full((4 * radius + 1, 2 * radius + 1), -1, dtype=np.int64)
    lookup[coordinates[:, 0] + 2 * radius, coordinates[:, 1] + radius] = np.arange(len(coordinates))
    oc = centres[obstacle_ids]
    near_ptr, near_idx = _near_obstacles(centres, np.ascontiguousarray(coordinates, dtype=np.int64), obstacle_ids, lookup,
                                         int(radius), near_radius)
    # verts[k, 6] carries tile k's centre for the kernel's cheap distance test
    packed = np.concatenate([verts, oc[:, None, :]], axis=1) if len(oc) else np.zeros((0, 7, 2))
    # a segment within the inscribed circle's radius (tile_radius * sqrt 3 / 2) meets the tile, whether
    # grown or shrunk by eps: with a margin far above rounding, those pairs skip the clipping
    inner = tile_radius * math.sqrt(3.0) / 2.0 - 1e-6
    corridor = _visibility_corridor if len(centres) >= PARALLEL_CELLS else _visibility_corridor_serial
    return corridor(centres, free, lookup, int(radius), near_ptr, near_idx, np.ascontiguousarray(packed), reach, inner, step, eps)
