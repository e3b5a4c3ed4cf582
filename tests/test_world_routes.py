"""Large worlds' routes on demand (hexplan.world.routes) answer exactly as the all-pairs tables do."""

from __future__ import annotations

import numpy as np
import pytest

from hexplan.arena import load_arena
from hexplan.world import build as world_build
from hexplan.world import compute_world
from hexplan.world.routes import Routes, path_distance, path_next, reachable, reachable_apart

ARENAS = ["arenas/maze.yaml", "arenas/cluttered.yaml"]


@pytest.fixture(scope="module", params=ARENAS)
def both(request):
    """The same arena's world with all-pairs tables and with routes on demand."""
    arena = load_arena(request.param, components=False)
    return compute_world(arena), compute_world(arena, all_pairs_limit=0)


def test_on_demand_world_equals_the_tables(both):
    full, lazy = both
    assert full.routes is None and lazy.routes is not None
    for name in ("visible", "lppo", "options_ptr", "options_idx", "forward_options", "spawn_cells",
                 "destination_cells", "component", "centrality"):
        assert np.array_equal(getattr(full, name), getattr(lazy, name)), name
    assert np.array_equal(np.asarray(lazy.distance), full.distance)
    assert np.array_equal(np.asarray(lazy.next_hop), full.next_hop)
    assert lazy.arrays().distance.shape == (0, 0)  # no table behind the kernels' view


def test_the_two_forms_differ_in_type_by_next_hop_alone(both):
    """Each world kind has one argument type (each kernel compiles once per kind), and the kinds differ
    in the one field that tells a kernel, when it is compiled, which form to read."""
    import numba

    full, lazy = both
    wf, wl = full.arrays(), lazy.arrays()
    tf, tl = numba.typeof(wf), numba.typeof(wl)
    assert numba.typeof(wf.distance).dtype == numba.int16  # the stored tables, not widened copies
    differ = [name for name, a, b in zip(type(wf)._fields, tf.types, tl.types) if a != b]
    assert differ == ["next_hop"] and numba.typeof(wl.next_hop).dtype == numba.uint16


def test_a_tables_world_kernel_holds_no_code_of_the_route_store(both):
    """The form is chosen when a kernel compiles: a lab-sized world's kernels compile none of the store."""
    import numba

    full, lazy = both

    @numba.njit
    def hop(w, a, b):
        return path_next(w, a, b) + path_distance(w, a, b) + reachable_apart(w, a, b)

    wf, wl = full.arrays(), lazy.arrays()
    assert hop(wf, 0, 1) == hop(wl, 0, 1)
    ir = {numba.typeof(w): hop.inspect_llvm(hop.signatures[i]) for i, w in enumerate((wf, wl))}
    assert "route_next" not in ir[numba.typeof(wf)] and "route_next" in ir[numba.typeof(wl)]


def test_kernel_accessors_agree_in_both_forms(both):
    full, lazy = both
    wf, wl = full.arrays(), lazy.arrays()
    rng = np.random.default_rng(3)
    for a, b in rng.integers(full.size, size=(2000, 2)):
        assert path_distance(wf, a, b) == path_distance(wl, a, b) == full.distance[a, b]
        assert path_next(wf, a, b) == path_next(wl, a, b) == full.next_hop[a, b]
        assert reachable(wf, a, b) == reachable(wl, a, b) == (full.distance[a, b] >= 0)
        assert reachable_apart(wf, a, b) == reachable_apart(wl, a, b) == (full.distance[a, b] > 0)


def test_the_world_tuple_carries_a_store_in_its_own_fields(both):
    """Every field of the kernels' world tuple costs time in every kernel call that passes it on
    (docs/planners.md, "Large arenas"): a large world's store rides in the empty ``next_hop``."""
    import pickle

    from hexplan.world import WorldArrays

    full, lazy = both
    wf, wl = full.arrays(), lazy.arrays()
    assert WorldArrays._fields == ("neighbours", "distance", "next_hop", "visible", "free_cells", "destination_cells",
                                   "spawn_cells", "positions", "is_lppo", "options_ptr", "options_idx", "start", "goal")
    assert wf.next_hop.shape == (full.size, full.size) and wl.next_hop.shape == (0, lazy.size)
    assert wl.next_hop.ctypes.data == lazy.routes.address == lazy.routes.header.ctypes.data
    assert not wl.next_hop.flags.writeable
    with pytest.raises(TypeError, match="cannot leave its process"):
        pickle.dumps(wl)
    pickle.dumps(wf)  # a small world's tuple is plain arrays and integers


def test_route_table_indexes_like_numpy(both):
    full, lazy = both
    cells = np.array([0, 5, int(full.goal), 17, 5])
    for table, routes in ((full.distance, lazy.distance), (full.next_hop, lazy.next_hop)):
        assert routes[3, 40] == table[3, 40]
        assert np.array_equal(routes[:, 40], table[:, 40])
        assert np.array_equal(routes[3, cells], table[3, cells])
        assert np.array_equal(routes[cells, 40], table[cells, 40])
        assert np.array_equal(routes[cells, cells[::-1]], table[cells, cells[::-1]])
        assert np.array_equal(routes[:, cells], table[:, cells])
        assert routes[3, -1] == table[3, -1] and np.array_equal(routes[:, -2], table[:, -2])  # numpy's negatives
        with pytest.raises(IndexError):  # the store's kernels check no bounds: Python's lookups do
            routes[3, full.size]
        with pytest.raises(IndexError):
            routes[:, -full.size - 1]
    assert lazy.path(int(lazy.start), int(lazy.goal)) == full.path(int(full.start), int(full.goal))


def test_store_evicts_least_recently_used_rows_and_stays_exact():
    arena = load_arena("arenas/maze.yaml", components=False)
    full = compute_world(arena)
    lazy = compute_world(arena, all_pairs_limit=0)
    small = Routes(lazy.neighbours, lazy.component, lazy.tie_positions, lazy.tie, 3)
    object.__setattr__(lazy, "routes", small)  # a 3-row store: nearly every new target evicts one
    w = lazy.arrays()
    rng = np.random.default_rng(5)
    targets = rng.choice(np.flatnonzero(full.free), 40)
    for t in targets:
        for a in rng.integers(full.size, size=20):
            assert path_next(w, a, t) == full.next_hop[a, t]
            assert path_distance(w, a, t) == full.distance[a, t]
        held = small.target[small.target >= 0]
        assert len(held) <= 3 and t in held
        assert (small.slot[held] == np.flatnonzero(small.target >= 0)).all()  # the index matches the slots
    # the most recently used target survives a new one; the least recently used goes
    a, b, c, d = (int(x) for x in np.flatnonzero(full.free & (full.component == full.component[full.goal]))[:4])
    for t in (a, b, c, a, d):
        path_next(w, int(full.goal), t)
    assert a in small.target and b not in small.target


def test_large_world_cache_round_trip(tmp_path, monkeypatch):
    arena = load_arena("arenas/cluttered.yaml", components=False)
    monkeypatch.setenv("HEXPLAN_CACHE", str(tmp_path))
    monkeypatch.setattr(world_build, "ALL_PAIRS_LIMIT", 0)
    world_build._memory.pop(arena.world_key(), None)
    try:
        first = world_build.build_world(arena)
        world_build._memory.pop(arena.world_key(), None)
        again = world_build.build_world(arena)  # from the disk cache
    finally:
        world_build._memory.pop(arena.world_key(), None)
    entries = list(tmp_path.rglob("*.npz"))
    assert len(entries) == 1
    with np.load(entries[0]) as data:
        assert "distance" not in data.files and data["visible"].dtype == np.uint8  # no tables, bits
    assert again is not first and again.routes is not None
    assert np.array_equal(again.visible, first.visible) and np.array_equal(again.component, first.component)
    assert np.array_equal(np.asarray(again.next_hop), compute_world(arena).next_hop)
    import numba

    assert numba.typeof(again.arrays()) == numba.typeof(first.arrays()) == numba.typeof(compute_world(arena).arrays())


@pytest.mark.parametrize("case", ["tlppo-particle-default", "pomcp-occupancy-fast", "tlppo-lab-2022"])
def test_golden_episodes_unchanged_on_routes_on_demand(tmp_path, monkeypatch, case):
    """The golden cases, played on a world forced to compute its routes on demand, give the digests
    the all-pairs tables gave: the same decisions and beliefs, through planner, predator and filter."""
    from test_planners_golden import GOLDEN, play

    monkeypatch.setattr(world_build, "ALL_PAIRS_LIMIT", 0)  # its cache entries get names of their own
    saved = dict(world_build._memory)
    world_build._memory.clear()
    try:
        digest, decisions = play(case, tmp_path)
        played = list(world_build._memory.values())
    finally:
        world_build._memory.clear()
        world_build._memory.update(saved)
    assert played and all(w.routes is not None for w in played)  # the episodes ran on routes on demand
    assert decisions > 10
    assert digest == GOLDEN[case]


@pytest.mark.parametrize("within", [1.0, 1.655, 2.3])
def test_near_obstacle_lists_equal_the_dense_distances(within):
    """The visibility's per-cell obstacle lists, built box by box, equal a dense distance test's."""
    from hexplan.grid import HexGrid
    from hexplan.world.visibility import _near_obstacles

    grid = HexGrid(7)
    rng = np.random.default_rng(11)
    ids = np.sort(rng.choice(grid.size, 30, replace=False)).astype(np.int64)
    centres = grid.positions / grid.spacing
    lookup = np.full((4 * 7 + 1, 2 * 7 + 1), -1, dtype=np.int64)
    lookup[grid.coordinates[:, 0] + 14, grid.coordinates[:, 1] + 7] = np.arange(grid.size)
    near = ((centres[:, None, :] - centres[ids][None, :, :]) ** 2).sum(axis=2) <= within * within
    ptr, idx = _near_obstacles(centres, np.ascontiguousarray(grid.coordinates, dtype=np.int64), ids, lookup, 7, within)
    assert np.array_equal(np.diff(ptr), near.sum(axis=1))
    assert np.array_equal(idx, np.nonzero(near)[1])
