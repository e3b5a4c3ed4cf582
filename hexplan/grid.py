"""The hexagonal grid: cell ids, doubled coordinates, axial/cube conversions and metric positions.

Cells are those of a regular hexagon of hex-radius ``R`` (``3R(R+1)+1`` cells; ``R = 10`` gives the
paper's 331). Coordinates are *doubled* (``x + y`` even), as in the MacIver lab's cellworld: the
corner cells sit at ``(-2R, 0)`` (the entrance) and ``(2R, 0)`` (the goal), and ids run over the cells
sorted by ``x`` then ``y`` so that id 0 is the entrance and id ``N-1`` the goal, exactly as in the
lab's ``world_configuration/hexagonal``.

See https://www.redblobgames.com/grids/hexagons/ ("doubled coordinates") for the conversions.
"""

from __future__ import annotations

import math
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


#: Directions of the lab's neighbour offsets, in degrees from +y clockwise, in NEIGHBOUR_OFFSETS order.
LAB_OFFSET_ANGLES_DEG: tuple[float, ...] = (-90.0, -30.0, 30.0, 90.0, 150.0, 210.0)


def lab_walk_positions(coordinates: np.ndarray, index: dict[tuple[int, int], int], spacing: float, centre: tuple[float, float]) -> np.ndarray:
    """Cell centres as the lab's ``World_implementation.create`` lays them out (see ``canonical_positions``).

    A depth-first walk from cell (0, 0): on entering a cell, each neighbour in turn gets the entered
    cell's location plus that neighbour's offset and is then entered (if not yet entered). An explicit
    stack keeps the exact visiting order of the lab's recursion without Python's recursion limit.
    """
    offsets = [(math.sin(math.radians(a)) * spacing, math.cos(math.radians(a)) * spacing) for a in LAB_OFFSET_ANGLES_DEG]
    n = len(coordinates)
    xs = [0.0] * n
    ys = [0.0] * n
    entered = [False] * n
    start = index[(0, 0)]
    xs[start], ys[start] = float(centre[0]), float(centre[1])
    # frame: (cell, its location when entered, next neighbour slot)
    stack = [(start, xs[start], ys[start], 0)]
    entered[start] = True
    while stack:
        cell, lx, ly, k = stack.pop()
        x, y = int(coordinates[cell, 0]), int(coordinates[cell, 1])
        while k < 6:
            dx, dy = NEIGHBOUR_OFFSETS[k]
            j = index.get((x + dx, y + dy), -1)
            k += 1
            if j < 0:
                continue
            xs[j] = lx + offsets[k - 1][0]
            ys[j] = ly + offsets[k - 1][1]
            if not entered[j]:
                entered[j] = True
                stack.append((cell, lx, ly, k))
                stack.append((j, xs[j], ys[j], 0))
                break
    return np.column_stack((np.array(xs), np.array(ys)))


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
        """Cell centres in the lab's canonical units, bit for bit as the lab's files hold them.

        The lab's canonical space has size 1 and holds ``2R + 4/3`` spacings across (``3 / (6R + 4)``
        units between neighbours: 0.046875 for R = 10); the centre cell sits at (0.5, 0.5). The lab did not compute these
        centres from the coordinates: its ``World_implementation.create`` walks the grid depth-first
        from the centre, in neighbour order, and sets each neighbour to the current cell's location plus
        the neighbour's offset (``sin``/``cos`` of -90, -30, 30, 90, 150, 210 degrees times the
        spacing), overwriting cells it reaches again. That walk is reproduced here because its rounding
        decides exact ties in the lab's shortest paths (see :func:`hexplan.world.paths.next_hops`).
        """
        pos = lab_walk_positions(self.coordinates, self._index, 3.0 / (6 * self.radius + 4), (0.5, 0.5))  # type: ignore[attr-defined]
        pos.setflags(write=False)
        return pos

    def cell_at(self, x_m: float, y_m: float) -> int:
        """Id of the cell whose centre is nearest to the metric point (x_m, y_m)."""
        d = np.hypot(self.positions[:, 0] - x_m, self.positions[:, 1] - y_m)
        return int(np.argmin(d))
