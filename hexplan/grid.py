"""The hexagonal grid: cell ids, doubled coordinates, axial/cube conversions and metric positions.

Cells are those of a regular hexagon of hex-radius ``R`` (``3R(R+1)+1`` cells; ``R = 10`` gives the
paper's 331). Coordinates are *doubled* (``x + y`` even), as in the MacIver lab's cellworld: the
corner cells sit at ``(-2R, 0)`` (the entrance) and ``(2R, 0)`` (the goal), and ids run over the cells
sorted by ``x`` then ``y`` so that id 0 is the entrance and id ``N-1`` the goal, exactly as in the
lab's ``world_configuration/hexagonal``.

See https://www.redblobgames.com/grids/hexagons/ ("doubled coordinates") for the conversions.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

#: Neighbour offsets in doubled coordinates, in the lab's order: W, NW, NE, E, SE, SW.
NEIGHBOUR_OFFSETS: tuple[tuple[int, int], ...] = ((-2, 0), (-1, 1), (1, 1), (2, 0), (1, -1), (-1, -1))

#: The three axes of the grid as pairs of opposite neighbour indices (p, -p).
OPPOSITE_PAIRS: tuple[tuple[int, int], ...] = ((3, 0), (2, 5), (1, 4))

#: Distance between neighbouring cell centres on the lab's real arena, in metres.
LAB_SPACING_M = 0.1097


def doubled_to_cube(x: int, y: int) -> tuple[int, int, int]:
    """Doubled-width coordinates -> cube coordinates (q, r, s) with q + r + s = 0."""
    q = (x - y) // 2
    r = y
    return q, r, -q - r


def cube_to_doubled(q: int, r: int, s: int | None = None) -> tuple[int, int]:
    """Cube (or axial, if ``s`` is omitted) coordinates -> doubled-width coordinates."""
    return 2 * q + r, r


def cell_count(radius: int) -> int:
    """Number of cells of a hexagon of hex-radius ``radius``."""
    return 3 * radius * (radius + 1) + 1


@dataclass(frozen=True)
class HexGrid:
    """The cells of a hexagon of hex-radius ``radius``, with ``spacing`` metres between neighbours.

    Attributes are plain numpy arrays indexed by cell id:

    - ``coordinates``: ``(N, 2)`` int doubled coordinates;
    - ``neighbours``: ``(N, 6)`` int32 neighbour ids in :data:`NEIGHBOUR_OFFSETS` order, -1 off the grid;
    - ``positions``: ``(N, 2)`` float64 centres in metres, the arena centre at the origin.
    """

    radius: int = 10
    spacing: float = LAB_SPACING_M
    coordinates: np.ndarray = field(init=False, repr=False, compare=False)
    neighbours: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.radius < 1:
            raise ValueError("radius must be at least 1")
        R = self.radius
        cells = [
            (x, y)
            for x in range(-2 * R, 2 * R + 1)
            for y in range(-R, R + 1)
            if (x + y) % 2 == 0 and abs(y) + max(0, (abs(x) - abs(y))) // 2 <= R
        ]
        coordinates = np.array(cells, dtype=np.int64)
        index = {c: i for i, c in enumerate(cells)}
        neighbours = np.full((len(cells), 6), -1, dtype=np.int32)
        for i, (x, y) in enumerate(cells):
            for k, (dx, dy) in enumerate(NEIGHBOUR_OFFSETS):
                neighbours[i, k] = index.get((x + dx, y + dy), -1)
        coordinates.setflags(write=False)
        neighbours.setflags(write=False)
        object.__setattr__(self, "coordinates", coordinates)
        object.__setattr__(self, "neighbours", neighbours)
        object.__setattr__(self, "_index", index)

    @property
    def size(self) -> int:
        """Number of cells."""
        return len(self.coordinates)

    @property
    def start(self) -> int:
        """Id of the west corner cell (the lab's entrance gate)."""
        return 0

    @property
    def goal(self) -> int:
        """Id of the east corner cell (the lab's goal)."""
        return self.size - 1

    def id_of(self, x: int, y: int) -> int:
        """Id of the cell at doubled coordinates (x, y); ``KeyError`` when it is not on the grid."""
        return self._index[(int(x), int(y))]  # type: ignore[attr-defined]

    def contains(self, x: int, y: int) -> bool:
        return (int(x), int(y)) in self._index  # type: ignore[attr-defined]

    def cube(self, cell: int) -> tuple[int, int, int]:
        x, y = self.coordinates[cell]
        return doubled_to_cube(int(x), int(y))

    def hex_distance(self, a: int, b: int) -> int:
        """Grid distance (in cells) between two cells, ignoring obstacles."""
        dx = abs(int(self.coordinates[a, 0] - self.coordinates[b, 0]))
        dy = abs(int(self.coordinates[a, 1] - self.coordinates[b, 1]))
        return dy + max(0, (dx - dy) // 2)

    @cached_property
    def positions(self) -> np.ndarray:
        """Cell centres in metres: neighbours ``spacing`` apart, the arena centre at the origin."""
        c = self.coordinates.astype(np.float64)
        pos = np.column_stack((c[:, 0] * self.spacing / 2.0, c[:, 1] * self.spacing * np.sqrt(3.0) / 2.0))
        pos.setflags(write=False)
        return pos

    @cached_property
    def canonical_positions(self) -> np.ndarray:
        """Cell centres in the lab's canonical units (the arena's long diagonal spans the unit interval)."""
        # The long diagonal (2R spacings plus the two corner tiles' outer halves) spans 1:
        # 0.046875 canonical units between neighbours for R = 10, as in the lab's files.
        spacing = 1.0 / (2 * self.radius + 4.0 / 3.0)
        c = self.coordinates.astype(np.float64)
        return np.column_stack((0.5 + c[:, 0] * spacing / 2.0, 0.5 + c[:, 1] * spacing * np.sqrt(3.0) / 2.0))

    def cell_at(self, x_m: float, y_m: float) -> int:
        """Id of the cell whose centre is nearest to the metric point (x_m, y_m)."""
        d = np.hypot(self.positions[:, 0] - x_m, self.positions[:, 1] - y_m)
        return int(np.argmin(d))
