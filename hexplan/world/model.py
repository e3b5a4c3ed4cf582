"""The precomputed world: every array a planner, predator or filter needs, indexed by cell id."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from hexplan.grid import HexGrid


class WorldArrays(NamedTuple):
    """The world as a tuple of plain arrays, for numba kernels (planners' and predators' hot loops).

    ``neighbours[c, k]``: the k-th neighbour of c if it is free, else -1 (the movement graph).
    ``distance[a, b]``: hop distance (-1 unreachable). ``next_hop[a, b]``: the next cell from a towards
    b (a itself when a == b, -1 unreachable). ``visible[a, b]``: line of sight between free cells.
    ``free_cells``: ids of free cells. ``destination_cells``: cells the predator may head to; ``spawn_cells``: where it may start.
    ``positions``: metric centres in units of the cell spacing (so capture radii are in cells).
    ``is_lppo``: LPPO mask. ``options_ptr``/``options_idx``: CSR lists of each cell's TLPPO options.

    A large world (:data:`hexplan.world.routes.ALL_PAIRS_LIMIT`) has empty tables and computes rows on
    demand into a store, the buffer of its empty ``next_hop``; kernels read either form through
    :func:`~hexplan.world.routes.path_distance`, :func:`~hexplan.world.routes.path_next`,
    :func:`~hexplan.world.routes.reachable` and :func:`~hexplan.world.routes.reachable_apart`. The
    store rides in a field the tuple already has because every field costs time in every kernel call
    that passes the tuple on (docs/planners.md, "Large arenas").
    """

    neighbours: np.ndarray
    distance: np.ndarray
    next_hop: np.ndarray
    visible: np.ndarray
    free_cells: np.ndarray
    destination_cells: np.ndarray
    spawn_cells: np.ndarray
    positions: np.ndarray
    is_lppo: np.ndarray
    options_ptr: np.ndarray
    options_idx: np.ndarray
    start: int
    goal: int


@dataclass(frozen=True, eq=False)
class World:
    """Everything precomputed from an arena (see :func:`hexplan.world.build_world`).

    All arrays are read-only numpy arrays indexed by cell id; ``key`` is the arena's content hash.
    In a world larger than :data:`hexplan.world.routes.ALL_PAIRS_LIMIT` cells, ``distance`` and
    ``next_hop`` are :class:`~hexplan.world.routes.RouteTable` views of ``routes``, computed on demand.
    """

    key: str
    grid: HexGrid
    free: np.ndarray  # (N,) bool
    neighbours: np.ndarray  # (N, 6) int32, -1 where off-grid or occluded
    distance: np.ndarray  # (N, N) int16, -1 unreachable (a RouteTable in a large world)
    next_hop: np.ndarray  # (N, N) int16, -1 unreachable (a RouteTable in a large world)
    visible: np.ndarray  # (N, N) bool
    centrality: np.ndarray  # (N,) float64, 0 on obstacles
    derivative_product: np.ndarray  # (N,) float64, 0 on obstacles
    lppo: np.ndarray  # (L,) int32 sorted
    options_ptr: np.ndarray  # (N+1,) int32
    options_idx: np.ndarray  # (M,) int32
    forward_options: np.ndarray  # (K, 2) int32: (cell, option) pairs added to keep a way to the goal
    spawn_cells: np.ndarray  # (S,) int32
    destination_cells: np.ndarray  # (D,) int32
    start: int
    goal: int
    component: np.ndarray | None = None  # (N,) int32 connected component, -1 on obstacles
    tie_positions: np.ndarray | None = None  # (N, 2) float64, the next-hop tie rule's cell centres
    tie: int = 1  # the next-hop tie rule (hexplan.world.paths.TIE_RULES)
    routes: object = None  # hexplan.world.routes.Routes in a large world, else None

    @property
    def size(self) -> int:
        return self.grid.size

    @property
    def obstacles(self) -> np.ndarray:
        return np.flatnonzero(~self.free).astype(np.int32)

    @property
    def free_cells(self) -> np.ndarray:
        return np.flatnonzero(self.free).astype(np.int32)

    @property
    def is_lppo(self) -> np.ndarray:
        mask = np.zeros(self.size, dtype=np.bool_)
        mask[self.lppo] = True
        return mask

    def options(self, cell: int) -> np.ndarray:
        """The LPPOs TLPPO may branch to from ``cell``."""
        return self.options_idx[self.options_ptr[cell] : self.options_ptr[cell + 1]]

    def path(self, src: int, dst: int) -> list[int]:
        """Cells of the shortest path from ``src`` to ``dst`` (both included); [] if unreachable."""
        if int(self.distance[src, dst]) < 0:
            return []
        cells = [src]
        while cells[-1] != dst:
            cells.append(int(self.next_hop[cells[-1], dst]))
        return cells

    def arrays(self) -> WorldArrays:
        """The world as plain arrays for numba kernels (positions in units of the cell spacing).

        The stored tables are passed as they are (int16, read-only), never widened: each field has one
        type for every world of a kind, so each kernel compiles once for worlds with all-pairs tables and
        once more, if ever, for large worlds, whose ``next_hop`` is the route store's ``uint16`` view.
        """
        cached = self.__dict__.get("_arrays")
        if cached is None:
            if self.routes is None:
                distance, next_hop = _table(self.distance), _table(self.next_hop)
            else:
                distance, next_hop = _table(np.zeros((0, 0), dtype=np.int16)), self.routes.kernel_view
            cached = WorldArrays(
                neighbours=np.ascontiguousarray(self.neighbours, dtype=np.int32),
                distance=distance,
                next_hop=next_hop,
                visible=np.ascontiguousarray(self.visible, dtype=np.bool_),
                free_cells=self.free_cells,
                destination_cells=np.ascontiguousarray(self.destination_cells, dtype=np.int32),
                spawn_cells=np.ascontiguousarray(self.spawn_cells, dtype=np.int32),
                positions=np.ascontiguousarray(self.grid.positions / self.grid.spacing),
                is_lppo=self.is_lppo,
                options_ptr=np.ascontiguousarray(self.options_ptr, dtype=np.int32),
                options_idx=np.ascontiguousarray(self.options_idx, dtype=np.int32),
                start=int(self.start),
                goal=int(self.goal),
            )
            object.__setattr__(self, "_arrays", cached)
        return cached


def _table(a: np.ndarray) -> np.ndarray:
    """A distance or next-hop table as the kernels type it: C-contiguous, read-only int16."""
    if a.dtype != np.int16:
        raise ValueError(f"distance and next-hop tables are int16, got {a.dtype}")
    a = np.ascontiguousarray(a)
    if a.flags.writeable:
        a = a.view()
        a.setflags(write=False)
    return a
