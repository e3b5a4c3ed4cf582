"""Where the lab's coordinates meet hexplan's cells (see docs/habitat.md, "Coordinates").

On the wire a location is in canonical units (centre (0.5, 0.5), long diagonal 1); a destination is a
cell's coordinates, the doubled hex coordinates of ``world_configuration/hexagonal``, which are
hexplan's :attr:`hexplan.grid.HexGrid.coordinates` cell for cell. A tracked location is the nearest
free cell's (an obstacle's centre is never where an agent stands).
"""

from __future__ import annotations

import math

import numpy as np

from hexplan.components import Problem

#: metres across the lab's canonical unit (its long diagonal)
CANONICAL_M = 2.34


class Cells:
    """Canonical centres, coordinates and nearest-free-cell lookup of one arena."""

    def __init__(self, problem: Problem):
        grid = problem.world.grid
        self.xy = np.asarray(grid.canonical_positions, dtype=np.float64)
        self.coordinates = np.asarray(grid.coordinates, dtype=np.int64)
        self.free = np.asarray(problem.world.free, dtype=bool)
        self.free_ids = np.flatnonzero(self.free)
        self.free_xy = self.xy[self.free_ids]
        self.index = {(int(x), int(y)): i for i, (x, y) in enumerate(self.coordinates.tolist())}
        self.spacing = float(np.hypot(*self._neighbour_pair()))
        # metres per canonical unit, from the arena's own spacing (0.1097 m: the lab's 2.34 m across)
        self.metres = problem.arena.spacing / self.spacing

    def _neighbour_pair(self) -> np.ndarray:
        w = self.coordinates
        a = 0
        b = int(np.flatnonzero((np.abs(w[:, 0] - w[a, 0]) == 2) & (w[:, 1] == w[a, 1]))[0])
        return self.xy[b] - self.xy[a]

    def nearest(self, x: float, y: float) -> int:
        """The free cell whose centre is nearest to the canonical point ``(x, y)``."""
        d = (self.free_xy[:, 0] - x) ** 2 + (self.free_xy[:, 1] - y) ** 2
        return int(self.free_ids[int(np.argmin(d))])

    def nearest_distance(self, x: float, y: float) -> float:
        """Canonical distance from ``(x, y)`` to the nearest free cell's centre."""
        d = (self.free_xy[:, 0] - x) ** 2 + (self.free_xy[:, 1] - y) ** 2
        return float(math.sqrt(float(d.min())))

    def coordinates_of(self, cell: int) -> dict[str, int]:
        x, y = self.coordinates[cell]
        return {"x": int(x), "y": int(y)}

    def cell_of(self, coordinates: dict) -> int:
        """The cell at lab cell coordinates ``{"x", "y"}``; -1 if there is none."""
        try:
            return self.index.get((int(coordinates["x"]), int(coordinates["y"])), -1)
        except (KeyError, TypeError, ValueError):
            return -1

    def distance(self, a: tuple[float, float], b: tuple[float, float]) -> float:
        return math.hypot(a[0] - b[0], a[1] - b[1])
