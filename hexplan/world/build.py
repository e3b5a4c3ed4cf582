"""World precomputation: pure functions of an arena, cached in memory and on disk by its content hash."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np

from hexplan.arena.model import Arena
from hexplan.errors import HexplanWarning
from hexplan.io import set_aside
from hexplan.grid import HexGrid
from hexplan.world import lppo as lppo_mod
from hexplan.world.model import World
from hexplan.world.paths import TIE_RULES, hop_distances, movement_neighbours, next_hops
from hexplan.world.routes import ALL_PAIRS_LIMIT, Routes, components
from hexplan.world.visibility import visibility_matrix

_ARRAYS = (
    "free", "neighbours", "distance", "next_hop", "visible", "centrality", "component",
    "derivative_product", "lppo", "options_ptr", "options_idx", "forward_options", "spawn_cells", "destination_cells",
)
#: What a large world's cache entry leaves out: its routes are computed on demand.
_TABLES = ("distance", "next_hop")
_memory: dict[str, World] = {}
#: Bumped whenever an algorithm's output or the cache layout changes, so that stale disk caches are never read.
#: 6: visibility stored bit-packed, connected components stored, no tables for large worlds.
CACHE_VERSION = 6


def cache_dir() -> Path | None:
    """Where worlds are cached on disk: ``$HEXPLAN_CACHE`` (``off`` disables), else ``~/.cache/hexplan``."""
    env = os.environ.get("HEXPLAN_CACHE")
    if env == "off":
        return None
    return Path(env) if env else Path.home() / ".cache" / "hexplan" / "worlds"


def destination_candidates(grid: HexGrid, free: np.ndarray, candidates: str) -> np.ndarray:
    """Cells the predator may head to: all free cells, or ``"open"`` ones (all 6 neighbours free)."""
    if candidates == "open":
        nb = grid.neighbours
        ok = free & (nb >= 0).all(axis=1) & free[np.where(nb >= 0, nb, 0)].all(axis=1)
        return np.flatnonzero(ok).astype(np.int32)
    return np.flatnonzero(free).astype(np.int32)


def spawn_candidates(arena: Arena, grid: HexGrid, free: np.ndarray, visible: np.ndarray, open_cells: np.ndarray) -> np.ndarray:
    """Cells the predator may spawn in, by the arena's spawn rule (see :class:`SpawnRule`); ``open_cells``:
    the free cells whose 6 neighbours are free, that the ``cellworld`` rule draws from."""
    rule = arena.predator.spawn
    hidden = free & ~visible[arena.start]
    if rule.rule == "cells":
        return np.array(sorted(rule.cells), dtype=np.int32)
    if rule.rule == "cellworld":
        canon = grid.canonical_positions
        far = np.hypot(*(canon - canon[arena.start]).T) > rule.min_distance
        mask = np.zeros(grid.size, dtype=bool)
        mask[open_cells] = True
        return np.flatnonzero(mask & far & hidden).astype(np.int32)
    # The paper: hidden from the prey's entrance, in the third of the arena furthest from it. A third
    # of the arena's area: the third of all cells (free or not) furthest from the entrance in metres.
    pos = grid.positions
    d = np.hypot(*(pos - pos[arena.start]).T)
    far = d >= np.quantile(d, 2.0 / 3.0)
    others = free & far & (np.arange(grid.size) != arena.goal)
    cells = np.flatnonzero(others & hidden)
    if len(cells) == 0:  # an open arena hides nothing: the far third, in view (hexplan validate warns)
        cells = np.flatnonzero(others)
    return cells.astype(np.int32)


def all_pairs(cells: int, limit: int | None = None) -> bool:
    """Whether a world of ``cells`` cells holds all-pairs tables (``limit``: :data:`ALL_PAIRS_LIMIT`)."""
    return cells <= (ALL_PAIRS_LIMIT if limit is None else limit)


def arena_cells(arena: Arena) -> int:
    """The cells of ``arena``'s layout (free or not): ``3 R (R + 1) + 1`` for radius ``R``."""
    return 3 * arena.radius * (arena.radius + 1) + 1


def _routes(world: World) -> World:
    """``world`` with an empty route store in place of its tables (a large world's form)."""
    routes = Routes(world.neighbours, world.component, world.tie_positions, world.tie,
                    Routes.default_rows(world.size, len(world.lppo)))
    object.__setattr__(world, "routes", routes)
    object.__setattr__(world, "distance", routes.distance())
    object.__setattr__(world, "next_hop", routes.next_hop())
    return world


def compute_world(arena: Arena, all_pairs_limit: int | None = None) -> World:
    """Precompute the world of ``arena`` (no caching): graph, paths, visibility, centrality, LPPO, options.

    Up to ``all_pairs_limit`` cells (default :data:`~hexplan.world.routes.ALL_PAIRS_LIMIT`) distances
    and next hops are all-pairs tables; above, they are computed on demand (:mod:`hexplan.world.routes`).
    """
    grid = HexGrid(arena.radius, arena.spacing)
    free = np.ones(grid.size, dtype=bool)
    free[list(arena.obstacles)] = False
    neighbours = movement_neighbours(grid.neighbours, free)
    component = components(neighbours, free)
    tie_positions = grid.canonical_positions
    if all_pairs(grid.size, all_pairs_limit):
        distance = hop_distances(neighbours)
        next_hop = next_hops(neighbours, distance, tie_positions, arena.paths.tie)
        routes = None
    else:
        routes = Routes(neighbours, component, tie_positions, TIE_RULES[arena.paths.tie], 1)
        distance, next_hop = routes.distance(), routes.next_hop()
    vis_rule = arena.visibility
    visible = visibility_matrix(
        grid.positions / grid.spacing, free, vis_rule.tiles, vis_rule.touch, vis_rule.tile_scale,
        coordinates=grid.coordinates, radius=grid.radius,
    )
    rule = arena.lppo
    if rule.centrality == "eigenvector":
        centrality = lppo_mod.eigenvector_centrality(neighbours, free)
    else:
        centrality = lppo_mod.truncated_centrality(neighbours, free, rule.depth)
    product = lppo_mod.derivative_product(centrality, grid.neighbours, free, rule.product == "absolute")
    endpoints = (arena.start, arena.goal) if rule.endpoints else ()
    lppo = lppo_mod.select_lppo(product, free, rule.select, rule.k, rule.threshold, rule.percent, endpoints, rule.zero_products)
    options_ptr, options_idx, forward = lppo_mod.tlppo_options(lppo, distance, next_hop, visible, free, rule.options,
                                                               arena.goal if rule.forward else None)
    destinations = destination_candidates(grid, free, arena.predator.candidates)
    # the lab's spawn rule draws from the open cells whatever the destination pool (spawn_locations_old)
    spawn = spawn_candidates(arena, grid, free, visible, destination_candidates(grid, free, "open"))
    world = _freeze(World(
        key=arena.world_key(), grid=grid, free=free, neighbours=neighbours, distance=distance,
        next_hop=next_hop, visible=visible, centrality=centrality, derivative_product=product,
        lppo=lppo, options_ptr=options_ptr, options_idx=options_idx, forward_options=forward, spawn_cells=spawn,
        destination_cells=destinations, start=arena.start, goal=arena.goal, component=component,
        tie_positions=None if routes is None else tie_positions, tie=TIE_RULES[arena.paths.tie],
    ))
    return world if routes is None else _routes(world)


def _freeze(world: World) -> World:
    for name in _ARRAYS:
        value = getattr(world, name)
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
    return world


#: What a shared world cache folder risks, in the refusal (:func:`hexplan.kernels.private_folder`).
WORLD_CACHE_RISK = ("world cache folder", "whoever can write it can hand every run a world of their making",
                    "point HEXPLAN_CACHE at one, or set HEXPLAN_CACHE=off to build worlds afresh")


def _make_folder(folder: Path) -> None:
    """The world cache folder, made 0700 like the kernel cache beside it; one that belongs to another user or
    that group or others may write is refused (:class:`~hexplan.kernels.CacheError`, exit status 2)."""
    from hexplan.kernels import cache_root, private_folder

    private_folder(folder, cache_root(), WORLD_CACHE_RISK)


#: The largest cached world read back (docs/cli.md, "Input limits"): a radius-100 world is ~120 MB.
MAX_CACHE_ENTRY_BYTES = 1 << 30


def _cache_entry_ok(path: Path) -> bool:
    """A cache entry is read only if it is a regular file of at most :data:`MAX_CACHE_ENTRY_BYTES`."""
    import stat

    try:
        info = os.stat(path)
    except OSError:
        return False
    return stat.S_ISREG(info.st_mode) and info.st_size <= MAX_CACHE_ENTRY_BYTES


def _saved(world: World) -> dict[str, np.ndarray]:
    """The arrays of a cache entry: visibility bit-packed (8x smaller), a large world's tables left out."""
    names = [n for n in _ARRAYS if world.routes is None or n not in _TABLES]
    out = {n: getattr(world, n) for n in names}
    out["visible"] = np.packbits(world.visible, axis=1)
    return out


def _loaded(data, key: str, arena: Arena) -> World:
    grid = HexGrid(arena.radius, arena.spacing)
    large = "distance" not in data.files
    arrays = {name: data[name] for name in _ARRAYS if not (large and name in _TABLES)}
    packed = arrays["visible"]
    if packed.dtype != np.uint8 or packed.shape != (grid.size, (grid.size + 7) // 8):
        raise ValueError("visibility of the wrong shape")
    arrays["visible"] = np.unpackbits(packed, axis=1, count=grid.size).view(np.bool_)
    check_arrays(arrays, arena, grid)
    if large:
        arrays["distance"] = arrays["next_hop"] = np.zeros((0, 0), dtype=np.int16)  # replaced by _routes
    world = _freeze(World(key=key, grid=grid, start=arena.start, goal=arena.goal,
                          tie_positions=grid.canonical_positions if large else None, tie=TIE_RULES[arena.paths.tie], **arrays))
    return _routes(world) if large else world


def check_arrays(arrays: dict[str, np.ndarray], arena: Arena, grid: HexGrid) -> None:
    """Raise ``ValueError`` unless a cache entry's arrays could be ``arena``'s world: shapes, dtypes and ranges
    the kernels index with unchecked (cell ids, CSR pointers, next hops), and what is cheap to recompute
    (the free cells, the movement graph) equal to it. A kernel reading a tampered entry would read out of bounds."""
    n = grid.size

    def cells(name: str, values: np.ndarray, low: int = 0) -> None:
        if values.dtype.kind != "i":
            raise ValueError(f"{name}: {values.dtype}, not integers")
        if values.size and (int(values.min()) < low or int(values.max()) >= n):
            raise ValueError(f"{name}: values outside [{low}, {n})")

    def shape(name: str, *dims: int) -> np.ndarray:
        a = arrays[name]
        if not isinstance(a, np.ndarray) or a.shape[1:] != dims[1:] or (dims[0] >= 0 and a.shape[0] != dims[0]) or a.ndim != len(dims):
            raise ValueError(f"{name}: shape {getattr(a, 'shape', None)}, expected {dims}")
        return a

    free = np.ones(n, dtype=bool)
    free[list(arena.obstacles)] = False
    if shape("free", n).dtype != np.bool_ or not np.array_equal(arrays["free"], free):
        raise ValueError("free: not the arena's free cells")
    if not np.array_equal(shape("neighbours", n, 6), movement_neighbours(grid.neighbours, free)):
        raise ValueError("neighbours: not the arena's movement graph")
    for name in ("centrality", "derivative_product"):
        if shape(name, n).dtype != np.float64 or not np.isfinite(arrays[name]).all():
            raise ValueError(f"{name}: not finite float64")
    cells("component", shape("component", n), -1)
    for name in ("lppo", "spawn_cells", "destination_cells"):
        cells(name, shape(name, -1))
        if not free[arrays[name]].all():
            raise ValueError(f"{name}: an obstacle among them")
    if (np.diff(arrays["lppo"]) <= 0).any():
        raise ValueError("lppo: not sorted")
    ptr, idx = shape("options_ptr", n + 1), shape("options_idx", -1)
    cells("options_idx", idx)
    if ptr.dtype.kind != "i" or ptr[0] != 0 or ptr[-1] != len(idx) or (np.diff(ptr) < 0).any():
        raise ValueError("options_ptr: not pointers into options_idx")
    cells("forward_options", shape("forward_options", -1, 2))
    if "distance" in arrays:
        _check_tables(shape("distance", n, n), shape("next_hop", n, n), arrays["neighbours"])


def _check_tables(distance: np.ndarray, next_hop: np.ndarray, neighbours: np.ndarray, rows: int = 256) -> None:
    """All-pairs tables that kernels may walk: int16; ``next_hop[a, b]`` -1 exactly where ``distance[a, b]``
    is, ``a`` itself at distance 0, else a neighbour of ``a`` one step nearer to ``b`` (so every walk ends)."""
    n = len(distance)
    if distance.dtype != np.int16 or next_hop.dtype != np.int16:
        raise ValueError("distance and next_hop: not int16")
    for r0 in range(0, n, rows):
        d, h = distance[r0:r0 + rows].astype(np.int64), next_hop[r0:r0 + rows].astype(np.int64)
        if d.min() < -1 or d.max() >= n or h.min() < -1 or h.max() >= n:
            raise ValueError("distance or next_hop: values out of range")
        a = np.arange(r0, r0 + len(d))[:, None]
        if ((h < 0) != (d < 0)).any() or ((d == 0) & (h != a)).any() or ((h == a) & (d != 0)).any():
            raise ValueError("next_hop: does not match distance")
        step = d > 0
        rows_a, cols_b = np.nonzero(step)
        hop = h[rows_a, cols_b]
        if not (neighbours[rows_a + r0] == hop[:, None]).any(axis=1).all():
            raise ValueError("next_hop: not a neighbour")
        if (distance[hop, cols_b] != d[rows_a, cols_b] - 1).any():
            raise ValueError("next_hop: not a step nearer")


def _set_aside(path: Path, exc: BaseException) -> None:
    """Move a cache entry that failed to load aside (:func:`hexplan.io.set_aside`), with one warning."""
    warnings.warn(f"world cache entry {path} could not be used ({type(exc).__name__}: {str(exc)[:120]}); {set_aside(path)}, "
                  "and the world is built again", HexplanWarning, stacklevel=3)


def build_world(arena: Arena, cache: bool = True) -> World:
    """The world of ``arena``, from the in-memory or on-disk cache when its content hash is known."""
    key = arena.world_key()
    if cache and key in _memory:
        return _memory[key]
    folder = cache_dir() if cache else None
    # a large world's entry holds no tables: another name, so that a changed limit never reads the wrong layout
    form = "" if all_pairs(arena_cells(arena)) else "-routes"
    path = folder / f"{key}-v{CACHE_VERSION}{form}.npz" if folder else None
    world = None
    if path is not None:
        try:
            _make_folder(path.parent)  # refused (CacheError) if others may write it: before anything is read
        except OSError:
            path = None  # a read-only home is not an error: the cache is an optimisation
    if path is not None and _cache_entry_ok(path):
        try:
            with np.load(path, allow_pickle=False) as data:
                world = _loaded(data, key, arena)
        except Exception as exc:  # a truncated, altered or foreign file: anything may fail in reading it
            _set_aside(path, exc)
            world = None
    if world is None:
        world = compute_world(arena)
        if path is not None:
            try:
                tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
                np.savez(tmp, **_saved(world))
                os.replace(tmp, path)
            except OSError:
                pass  # a read-only home is not an error: the cache is an optimisation
    if cache:
        _memory[key] = world
    return world
