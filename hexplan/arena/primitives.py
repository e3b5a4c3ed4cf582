"""Obstacle primitives: the cells of lines, rings, blobs and seeded random fills on a :class:`HexGrid`.

Each primitive is a pure function of the grid and its parameters returning cell ids, clipped to the
arena (cells that would fall outside it are left out). Randomness comes only from the ``seed`` given,
so the same arena file always yields the same obstacles.

See https://www.redblobgames.com/grids/hexagons/ (line drawing, rings, ranges).
"""

from __future__ import annotations

from collections import deque
from typing import Iterable

import numpy as np

from hexplan.grid import HexGrid

# Nudges the line's interpolation off exact cell boundaries so that ties always break the same way.
_NUDGE = (1e-6, 2e-6, -3e-6)


def _cube_round(q: float, r: float, s: float) -> tuple[int, int, int]:
    rq, rr, rs = round(q), round(r), round(s)
    dq, dr, ds = abs(rq - q), abs(rr - r), abs(rs - s)
    if dq > dr and dq > ds:
        rq = -rr - rs
    elif dr > ds:
        rr = -rq - rs
    else:
        rs = -rq - rr
    return rq, rr, rs


def _cell_of_cube(grid: HexGrid, q: int, r: int) -> int | None:
    x, y = 2 * q + r, r
    return grid.id_of(x, y) if grid.contains(x, y) else None


def hex_line(grid: HexGrid, a: int, b: int) -> list[int]:
    """The cells on the straight line from ``a`` to ``b``, both included, in order."""
    qa, ra, sa = grid.cube(a)
    qb, rb, sb = grid.cube(b)
    n = grid.hex_distance(a, b)
    if n == 0:
        return [a]
    qa, ra, sa = qa + _NUDGE[0], ra + _NUDGE[1], sa + _NUDGE[2]
    out: list[int] = []
    for i in range(n + 1):
        t = i / n
        q, r, _ = _cube_round(qa + (qb - qa) * t, ra + (rb - ra) * t, sa + (sb - sa) * t)
        cell = _cell_of_cube(grid, q, r)
        if cell is not None and (not out or out[-1] != cell):
            out.append(cell)
    return out


def polyline(grid: HexGrid, cells: Iterable[int]) -> list[int]:
    """The cells of the straight segments joining consecutive ``cells``."""
    cells = list(cells)
    out: list[int] = []
    for a, b in zip(cells, cells[1:]):
        out.extend(hex_line(grid, a, b))
    return out if len(cells) > 1 else cells


def _distances_from(grid: HexGrid, centre: int) -> np.ndarray:
    x0, y0 = grid.coordinates[centre]
    dx = np.abs(grid.coordinates[:, 0] - x0)
    dy = np.abs(grid.coordinates[:, 1] - y0)
    return dy + np.maximum(0, (dx - dy) // 2)


def ring(grid: HexGrid, centre: int, radius: int) -> list[int]:
    """The cells exactly ``radius`` steps from ``centre`` (``radius`` 0: the centre itself)."""
    return np.flatnonzero(_distances_from(grid, centre) == radius).tolist()


def blob(grid: HexGrid, centre: int, radius: int, density: float = 1.0, seed: int = 0) -> list[int]:
    """The cells within ``radius`` steps of ``centre``; with ``density`` < 1 a seeded random share of them.

    ``density`` is the fraction of the blob's cells kept (rounded to the nearest whole cell), drawn
    without replacement by ``numpy.random.default_rng(seed)``.
    """
    cells = np.flatnonzero(_distances_from(grid, centre) <= radius)
    if density >= 1.0:
        return cells.tolist()
    keep = int(round(density * len(cells)))
    chosen = np.random.default_rng(seed).choice(len(cells), size=keep, replace=False)
    return sorted(cells[chosen].tolist())


def splits_free_space(grid: HexGrid, blocked: np.ndarray, cell: int) -> bool:
    """Whether blocking ``cell`` might split its free neighbours apart.

    The six neighbours, in :data:`hexplan.grid.NEIGHBOUR_OFFSETS` order, go round the cell and each
    touches the next, so if the free ones form a single run they stay connected around the cell.
    Two or more runs (the cell bridges obstacles, or an obstacle and the wall) might not: that is
    the conservative answer.
    """
    nb = grid.neighbours[cell]
    free = [(n >= 0 and not blocked[n]) for n in nb]
    runs = sum(1 for k in range(6) if free[k] and not free[k - 1])
    return runs > 1


def random_fill(grid: HexGrid, blocked: np.ndarray, density: float, seed: int, keep_free: Iterable[int] = (),
                connected: bool = True) -> list[int]:
    """Cells to block, in a seeded random order, until ``density`` of all cells are obstacles.

    ``blocked`` marks the obstacles already placed (they count towards the density); ``keep_free``
    cells are never chosen. With ``connected`` a cell is chosen only if blocking it cannot split the
    free cells into more pieces (see :func:`splits_free_space`), so the fill may stop short of the
    target: compare the result's length with what was asked.
    """
    blocked = blocked.copy()
    target = int(round(density * grid.size)) - int(blocked.sum())
    if target <= 0:
        return []
    excluded = set(int(c) for c in keep_free)
    order = np.random.default_rng(seed).permutation(grid.size)
    out: list[int] = []
    for c in order.tolist():
        if len(out) == target:
            break
        if blocked[c] or c in excluded:
            continue
        if connected and splits_free_space(grid, blocked, c):
            continue
        blocked[c] = True
        out.append(c)
    return out


def fill_target(grid: HexGrid, blocked: np.ndarray, density: float) -> int:
    """How many more cells :func:`random_fill` is asked to block."""
    return max(0, int(round(density * grid.size)) - int(blocked.sum()))


def reachable(grid: HexGrid, blocked: np.ndarray, start: int) -> np.ndarray:
    """Mask of the cells reachable from ``start`` through free cells (breadth-first search)."""
    seen = np.zeros(grid.size, dtype=bool)
    if blocked[start]:
        return seen
    seen[start] = True
    queue = deque([start])
    nb = grid.neighbours.tolist()
    while queue:
        c = queue.popleft()
        for n in nb[c]:
            if n >= 0 and not seen[n] and not blocked[n]:
                seen[n] = True
                queue.append(n)
    return seen
