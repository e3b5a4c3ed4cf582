"""World precomputation: paths, visibility, centrality, derivative products, LPPO selection, options, cache."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexplan.arena.model import Arena, LppoRule, PathRule, VisibilityRule
from hexplan.errors import HexplanWarning
from hexplan.grid import HexGrid
from hexplan.world import build, build_world, compute_world
from hexplan.world.lppo import derivative_product, eigenvector_centrality, select_lppo, tlppo_options, truncated_centrality
from hexplan.world.paths import hop_distances, movement_neighbours, next_hops
from hexplan.world.visibility import visibility_matrix


def random_free(grid: HexGrid, density: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    free = rng.random(grid.size) >= density
    free[[grid.start, grid.goal]] = True
    return free


def graph_of(neighbours: np.ndarray, free: np.ndarray) -> nx.Graph:
    g = nx.Graph()
    g.add_nodes_from(range(len(free)))  # occluded cells as isolated nodes
    g.add_edges_from((i, int(j)) for i in range(len(neighbours)) for j in neighbours[i] if j >= 0)
    return g


# -- paths ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hop_distances_equal_networkx(seed):
    grid = HexGrid(6)
    free = random_free(grid, 0.3, seed)
    nb = movement_neighbours(grid.neighbours, free)
    assert all(free[i] and free[j] for i in range(grid.size) for j in nb[i] if j >= 0)
    d = hop_distances(nb)
    lengths = dict(nx.all_pairs_shortest_path_length(graph_of(nb, free)))
    for a in range(grid.size):
        for b in range(grid.size):
            expected = lengths.get(a, {}).get(b, -1) if a != b else 0
            assert d[a, b] == expected


@pytest.mark.parametrize("tie", ["euclidean", "first"])
def test_next_hops_trace_shortest_paths(tie):
    grid = HexGrid(6)
    free = random_free(grid, 0.25, 3)
    nb = movement_neighbours(grid.neighbours, free)
    d = hop_distances(nb)
    nh = next_hops(nb, d, grid.canonical_positions, tie)
    for s in range(grid.size):
        for t in range(grid.size):
            if s == t:
                assert nh[s, t] == s
            elif d[s, t] < 0:
                assert nh[s, t] == -1
            else:
                h = nh[s, t]
                assert h in nb[s] and d[h, t] == d[s, t] - 1
                candidates = [a for a in nb[s] if a >= 0 and d[a, t] == d[s, t] - 1]
                if tie == "first":
                    assert h == candidates[0]
                else:
                    # float64 as the lab computes it: sqrt(dx*dx + dy*dy); np.hypot or numpy's scalar
                    # ** 2 round differently and would decide some exact ties otherwise
                    p = grid.canonical_positions.tolist()
                    dist = [math.sqrt((p[a][0] - p[t][0]) * (p[a][0] - p[t][0]) + (p[a][1] - p[t][1]) * (p[a][1] - p[t][1])) for a in candidates]
                    assert dist[candidates.index(h)] == min(dist) and min(dist) not in dist[:candidates.index(h)]


def test_euclidean_tie_prefers_the_straighter_route():
    grid = HexGrid(3)
    free = np.ones(grid.size, dtype=bool)
    nb = movement_neighbours(grid.neighbours, free)
    d = hop_distances(nb)
    a, b = grid.id_of(-4, 0), grid.id_of(3, 1)  # both NE and E start a shortest path
    first = next_hops(nb, d, grid.canonical_positions, "first")[a, b]
    euclid = next_hops(nb, d, grid.canonical_positions, "euclidean")[a, b]
    assert tuple(grid.coordinates[first] - grid.coordinates[a]) == (1, 1)  # NE: first in neighbour order
    assert tuple(grid.coordinates[euclid] - grid.coordinates[a]) == (2, 0)  # E: nearer to b
    with pytest.raises(ValueError):
        next_hops(nb, d, grid.canonical_positions, "shortest")


@pytest.mark.parametrize("radius, density, seed", [(3, 0.1, 0), (6, 0.25, 1), (8, 0.4, 2), (10, 0.15, 3)])
@pytest.mark.parametrize("tie", ["first", "euclidean"])
def test_numpy_paths_equal_the_kernels(radius, density, seed, tie):
    """Below ``COMPILED_FROM`` cells the tables come from scipy and numpy: the kernels' tables exactly
    (dtype included), next hops' float64 ties too (the lab's canonical centres)."""
    grid = HexGrid(radius)
    nb = movement_neighbours(grid.neighbours, random_free(grid, density, seed))
    d = hop_distances(nb, method="kernel")
    d_numpy = hop_distances(nb, method="numpy")
    assert d_numpy.dtype == d.dtype and np.array_equal(d_numpy, d)
    assert np.array_equal(hop_distances(nb), d)  # "auto" at this size: numpy
    h = next_hops(nb, d, grid.canonical_positions, tie, method="kernel")
    h_numpy = next_hops(nb, d, grid.canonical_positions, tie, method="numpy")
    assert h_numpy.dtype == h.dtype and np.array_equal(h_numpy, h)
    with pytest.raises(ValueError, match="unknown method"):
        hop_distances(nb, method="fast")


@pytest.mark.parametrize("radius, density, seed", [(4, 0.1, 0), (8, 0.3, 1), (10, 0.2, 2)])
def test_numpy_unblocked_options_equal_the_kernel(radius, density, seed):
    from hexplan.world.lppo import _unblocked, _unblocked_options_numpy

    grid = HexGrid(radius)
    free = random_free(grid, density, seed)
    nb = movement_neighbours(grid.neighbours, free)
    d = hop_distances(nb)
    h = next_hops(nb, d, grid.canonical_positions)
    rng = np.random.default_rng(seed)
    lppo = np.sort(rng.choice(np.flatnonzero(free), size=min(33, int(free.sum())), replace=False)).astype(np.int64)
    is_lppo = np.zeros(len(free), dtype=bool)
    is_lppo[lppo] = True
    assert np.array_equal(_unblocked_options_numpy(lppo, is_lppo, d, h, free), _unblocked(lppo, is_lppo, d, h, free))


# -- visibility -----------------------------------------------------------------------------------------


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), density=st.floats(0.0, 0.6), tiles=st.sampled_from(["exact", "lab"]),
       touch=st.sampled_from(["blocks", "passes"]), scale=st.sampled_from([0.6, 1.0, 1.4]))
def test_corridor_visibility_equals_all_obstacles(seed, density, tiles, touch, scale):
    grid = HexGrid(5)
    free = random_free(grid, density, seed)
    centres = grid.positions / grid.spacing
    fast = visibility_matrix(centres, free, tiles, touch, scale, coordinates=grid.coordinates, radius=grid.radius,
                             method="corridor")
    ref = visibility_matrix(centres, free, tiles, touch, scale, method="all")
    assert (fast == ref).all()
    # numpy, what worlds of this size get by default (no kernel compiled): the same matrix
    assert (visibility_matrix(centres, free, tiles, touch, scale, method="numpy") == ref).all()
    assert (visibility_matrix(centres, free, tiles, touch, scale, coordinates=grid.coordinates, radius=grid.radius) == ref).all()
    assert (fast == fast.T).all()
    assert not fast[~free].any() and not fast[:, ~free].any()
    assert fast[free][:, free].diagonal().all()


@pytest.mark.parametrize("seed", [0, 1])
def test_parallel_and_serial_visibility_agree(seed, monkeypatch):
    """Small worlds test their pairs on one core, large ones on all: the same matrix either way."""
    from hexplan.world import visibility

    grid = HexGrid(8)
    free = random_free(grid, 0.3, seed)
    centres = grid.positions / grid.spacing
    args = (centres, free, "lab", "blocks", 1.0)
    serial = visibility_matrix(*args, coordinates=grid.coordinates, radius=grid.radius)
    monkeypatch.setattr(visibility, "PARALLEL_CELLS", 0)
    parallel = visibility_matrix(*args, coordinates=grid.coordinates, radius=grid.radius)
    assert (serial == parallel).all() and serial[free][:, free].sum() > free.sum()


@pytest.mark.parametrize("chunk", [1, 7, 500])
@pytest.mark.parametrize("seed", [0, 3])
def test_numpy_visibility_in_blocks_of_pairs_is_the_same_matrix(seed, chunk):
    """The numpy method takes the pairs a block of rows at a time (its memory bounded whatever the
    world's size): any block size gives the matrix of the all-obstacles kernel."""
    from hexplan.world.visibility import _visibility_numpy, tile_vertices

    grid = HexGrid(6)
    free = random_free(grid, 0.2, seed)
    centres = grid.positions / grid.spacing
    ref = visibility_matrix(centres, free, "lab", "blocks", method="all")
    obstacles = np.flatnonzero(~free)
    tile = 1 / np.sqrt(3.0)
    verts = tile_vertices(centres[obstacles], tile, np.radians(30.0))
    packed = np.concatenate([verts, centres[obstacles][:, None, :]], axis=1)
    got = _visibility_numpy(centres, free, packed, tile + 1e-9 + 1e-12, 1e-9, chunk=chunk)
    assert ref[free][:, free].sum() < free.sum() ** 2  # something is blocked
    assert (got == ref).all()


def test_an_open_world_is_not_tested_pair_by_pair():
    """No obstacle: every method answers all-visible; auto/numpy/corridor without testing pairs (a radius-60
    open layout took 6.8 GB of temporaries in the numpy method)."""
    grid = HexGrid(5)
    free = np.ones(grid.size, dtype=bool)
    centres = grid.positions / grid.spacing
    ref = visibility_matrix(centres, free, method="all")
    assert ref.all()
    for method in ("auto", "numpy", "corridor"):
        got = visibility_matrix(centres, free, coordinates=grid.coordinates, radius=grid.radius, method=method)
        assert got.shape == ref.shape and got.dtype == np.bool_ and (got == ref).all()


def test_open_arena_sees_everything():
    grid = HexGrid(4)
    free = np.ones(grid.size, dtype=bool)
    vis = visibility_matrix(grid.positions / grid.spacing, free, coordinates=grid.coordinates, radius=4)
    assert vis.all()


def test_an_obstacle_between_two_cells_blocks():
    grid = HexGrid(3)
    free = np.ones(grid.size, dtype=bool)
    free[grid.id_of(0, 0)] = False
    vis = visibility_matrix(grid.positions / grid.spacing, free, coordinates=grid.coordinates, radius=3)
    assert not vis[grid.id_of(-4, 0), grid.id_of(4, 0)]
    assert not vis[grid.id_of(-1, -1), grid.id_of(1, 1)]
    assert vis[grid.id_of(-4, 0), grid.id_of(-2, 2)]


def test_touch_rule_decides_lines_along_a_tile_edge():
    """From (0,0) to (3,1) the sight line runs exactly along an edge of the exact tile of (1,1)."""
    grid = HexGrid(3)
    free = np.ones(grid.size, dtype=bool)
    free[grid.id_of(1, 1)] = False
    a, b = grid.id_of(0, 0), grid.id_of(3, 1)
    centres = grid.positions / grid.spacing
    kw = dict(coordinates=grid.coordinates, radius=3)
    assert not visibility_matrix(centres, free, "exact", "blocks", **kw)[a, b]
    assert visibility_matrix(centres, free, "exact", "passes", **kw)[a, b]
    # the lab's tiles are turned by half a degree: the line clearly misses or crosses them
    lab = [visibility_matrix(centres, free, "lab", t, **kw)[a, b] for t in ("blocks", "passes")]
    assert lab[0] == lab[1]


def test_bad_visibility_rule():
    grid = HexGrid(2)
    with pytest.raises(ValueError):
        visibility_matrix(grid.positions, np.ones(grid.size, bool), tiles="round")


# -- centrality, derivative product, selection ---------------------------------------------------------


def test_truncated_centrality_is_the_power_iteration():
    grid = HexGrid(5)
    free = random_free(grid, 0.2, 7)
    nb = movement_neighbours(grid.neighbours, free)
    degree = (nb >= 0).sum(axis=1) * free
    assert np.allclose(truncated_centrality(nb, free, 1), degree / degree.sum())
    adjacency = nx.to_numpy_array(graph_of(nb, free), nodelist=range(grid.size))
    for depth in (2, 3, 5):
        c = np.linalg.matrix_power(adjacency, depth) @ free.astype(float)
        assert np.allclose(truncated_centrality(nb, free, depth), c / c.sum())


def test_eigenvector_centrality_equals_networkx():
    grid = HexGrid(6)
    free = random_free(grid, 0.15, 11)
    nb = movement_neighbours(grid.neighbours, free)
    g = graph_of(nb, free)
    main = max((c for c in nx.connected_components(g) if len(c) > 1), key=len)
    sub = g.subgraph(main)
    expected = np.zeros(grid.size)
    for k, v in nx.eigenvector_centrality_numpy(sub).items():
        expected[k] = abs(v)
    free_main = np.zeros(grid.size, dtype=bool)
    free_main[list(main)] = True
    ours = eigenvector_centrality(movement_neighbours(grid.neighbours, free_main), free_main)
    assert np.allclose(ours, expected / expected.sum(), atol=1e-12)
    assert ours.sum() == pytest.approx(1.0)


def test_derivative_product_by_hand():
    grid = HexGrid(2)
    free = np.ones(grid.size, dtype=bool)
    c = np.arange(grid.size, dtype=float)
    cell = grid.id_of(0, 0)
    nbrs = grid.neighbours[cell]
    # pairs (E, W), (NE, SW), (NW, SE)
    expected = (c[nbrs[3]] - c[nbrs[0]]) * (c[nbrs[2]] - c[nbrs[5]]) * (c[nbrs[1]] - c[nbrs[4]])
    assert derivative_product(c, grid.neighbours, free, absolute=False)[cell] == expected
    assert derivative_product(c, grid.neighbours, free, absolute=True)[cell] == abs(expected)
    # a missing or occluded neighbour counts 0; occluded cells get 0
    free[nbrs[0]] = False
    p = derivative_product(c, grid.neighbours, free, absolute=False)
    assert p[cell] == c[nbrs[3]] * (c[nbrs[2]] - c[nbrs[5]]) * (c[nbrs[1]] - c[nbrs[4]])
    assert p[nbrs[0]] == 0
    corner = grid.start  # W, NW and SW are off the grid
    n = grid.neighbours[corner]
    assert derivative_product(c, grid.neighbours, np.ones(grid.size, bool), False)[corner] == c[n[3]] * c[n[2]] * (-c[n[4]])


def test_select_lppo_rules():
    free = np.ones(8, dtype=bool)
    free[7] = False
    product = np.array([5.0, 9.0, 9.0, 1.0, 7.0, 7.0, 2.0, 100.0])  # cell 7 occluded: never chosen
    assert select_lppo(product, free, "top-k", k=1).tolist() == [1, 2]  # ties kept
    assert select_lppo(product, free, "top-k", k=3).tolist() == [1, 2, 4, 5]
    assert select_lppo(product, free, "top-k", k=2, endpoints=(0, 3)).tolist() == [0, 1, 2, 3]
    assert select_lppo(product, free, "threshold", threshold=7.0).tolist() == [1, 2, 4, 5]
    assert select_lppo(product, free, "percent", percent=30.0).tolist() == [1, 2, 4, 5]  # ceil(2.1) = 3
    assert select_lppo(product, free, "top-k", k=0).tolist() == []


def test_options_rules_on_a_corridor():
    """A straight corridor 0-1-2-3-4 with LPPOs 0, 2 and 4: from 1 the options are 0 and 2, not 4."""
    n = 5
    nb = np.full((n, 6), -1, dtype=np.int32)
    for i in range(n - 1):
        nb[i, 3], nb[i + 1, 0] = i + 1, i
    free = np.ones(n, dtype=bool)
    d = hop_distances(nb)
    nh = next_hops(nb, d, np.column_stack((np.arange(n, dtype=float), np.zeros(n))), "first")
    lppo = np.array([0, 2, 4])
    vis = np.ones((n, n), dtype=bool)
    ptr, idx, _ = tlppo_options(lppo, d, nh, vis, free, "unblocked")
    rows = [idx[ptr[i]:ptr[i + 1]].tolist() for i in range(n)]
    assert rows == [[0, 2], [0, 2], [0, 2, 4], [2, 4], [2, 4]]
    ptr, idx, _ = tlppo_options(lppo, d, nh, vis, free, "visible")
    assert [idx[ptr[i]:ptr[i + 1]].tolist() for i in range(n)] == [[0, 2, 4]] * n
    vis[1, 4] = vis[4, 1] = False
    ptr, idx, _ = tlppo_options(lppo, d, nh, vis, free, "visible")
    assert idx[ptr[1]:ptr[2]].tolist() == [0, 2]


# -- assembly and cache ---------------------------------------------------------------------------------


def small_arena(**kw) -> Arena:
    grid = HexGrid(5)
    free = random_free(grid, 0.15, 5)
    blocked = tuple(int(c) for c in np.flatnonzero(~free))
    return Arena(name="t", radius=5, obstacles=blocked, **kw)


def test_compute_world_is_consistent():
    arena = small_arena(visibility=VisibilityRule(tiles="exact", touch="passes"), lppo=LppoRule(depth=2, k=8))
    w = compute_world(arena)
    assert w.size == HexGrid(5).size
    assert set(w.obstacles.tolist()) == set(arena.obstacles)
    assert w.centrality[~w.free].sum() == 0 and w.centrality.sum() == pytest.approx(1.0)
    assert {arena.start, arena.goal} <= set(w.lppo.tolist())
    for c in w.lppo:
        assert c in w.options(int(c))
    for c in w.obstacles:
        assert len(w.options(int(c))) == 0
    path = w.path(arena.start, arena.goal)
    assert path[0] == arena.start and path[-1] == arena.goal and len(path) == w.distance[arena.start, arena.goal] + 1
    for name in ("distance", "next_hop", "visible", "lppo"):
        assert not getattr(w, name).flags.writeable


def test_rules_change_the_world():
    a = compute_world(small_arena(paths=PathRule(tie="first")))
    b = compute_world(small_arena(paths=PathRule(tie="euclidean")))
    assert (a.distance == b.distance).all() and (a.next_hop != b.next_hop).any()
    c = compute_world(small_arena(lppo=LppoRule(centrality="eigenvector")))
    assert not np.allclose(c.centrality, a.centrality)


def test_cache_memory_and_disk(tmp_path, monkeypatch):
    monkeypatch.setenv("HEXPLAN_CACHE", str(tmp_path))
    monkeypatch.setattr(build, "_memory", {})
    arena = small_arena()
    first = build_world(arena)
    assert build_world(arena) is first
    files = list(tmp_path.glob("*.npz"))
    assert len(files) == 1
    build._memory.clear()
    again = build_world(arena)
    assert again is not first
    for name in build._ARRAYS:
        assert (getattr(again, name) == getattr(first, name)).all()
    # a damaged cache file is recomputed, never trusted
    build._memory.clear()
    files[0].write_bytes(b"not a zip file")
    with pytest.warns(HexplanWarning, match="could not be used.*moved to"):
        third = build_world(arena)
    assert (third.visible == first.visible).all() and files[0].with_name(files[0].name + ".bad").exists()
    # another arena has another key
    other = small_arena(lppo=LppoRule(depth=1))
    assert other.world_key() != arena.world_key()


def test_cache_off(tmp_path, monkeypatch):
    monkeypatch.setenv("HEXPLAN_CACHE", "off")
    monkeypatch.setattr(build, "_memory", {})
    arena = small_arena()
    build_world(arena)
    assert not list(tmp_path.iterdir())


def test_radius_30_world():
    grid = HexGrid(30)
    free = random_free(grid, 0.1, 1)
    arena = Arena(name="big", radius=30, obstacles=tuple(int(c) for c in np.flatnonzero(~free)), lppo=LppoRule(percent=5.0, select="percent"))
    w = compute_world(arena)
    assert w.size == 2791
    assert w.distance.dtype == np.int16 and w.next_hop.dtype == np.int16
    reachable = w.distance[arena.start] >= 0
    assert reachable[arena.goal]
    assert len(w.lppo) >= int(np.ceil(0.05 * w.free.sum()))
