"""The hex grid: ids, neighbour order, coordinate conversions and positions, against the lab's files."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hexplan.grid import NEIGHBOUR_OFFSETS, OPPOSITE_PAIRS, HexGrid, cell_count, cube_to_doubled, doubled_to_cube

REFERENCE = (Path(__file__).parents[1] / ".." / "shared" / "reference" / "cellworld_data").resolve()


def reference(*parts: str):
    path = REFERENCE.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"reference data not available: {path}")
    return json.loads(path.read_text())


@pytest.mark.parametrize("radius", [1, 2, 5, 10, 30])
def test_cell_count_and_corners(radius):
    g = HexGrid(radius)
    assert g.size == cell_count(radius) == 3 * radius * (radius + 1) + 1
    assert tuple(g.coordinates[g.start]) == (-2 * radius, 0)
    assert tuple(g.coordinates[g.goal]) == (2 * radius, 0)
    assert ((g.coordinates.sum(axis=1)) % 2 == 0).all()
    # every cell within hex distance `radius` of the centre, and no other
    centre = g.id_of(0, 0)
    assert max(g.hex_distance(centre, c) for c in range(g.size)) == radius
    # ids run over the cells sorted by x then y
    order = np.lexsort((g.coordinates[:, 1], g.coordinates[:, 0]))
    assert (order == np.arange(g.size)).all()


def test_ids_and_neighbour_order_equal_the_labs():
    config = reference("world_configuration", "hexagonal")
    g = HexGrid(10)
    coords = np.array([[c["x"], c["y"]] for c in config["cell_coordinates"]])
    assert (g.coordinates == coords).all()
    assert [(c["x"], c["y"]) for c in config["connection_pattern"]] == list(NEIGHBOUR_OFFSETS)


def test_neighbours():
    g = HexGrid(10)
    for cell in range(g.size):
        x, y = g.coordinates[cell]
        for k, (dx, dy) in enumerate(NEIGHBOUR_OFFSETS):
            n = g.neighbours[cell, k]
            if g.contains(x + dx, y + dy):
                assert n == g.id_of(x + dx, y + dy)
                assert g.hex_distance(cell, n) == 1
            else:
                assert n == -1
    # neighbour k and its opposite are inverse offsets
    for p, q in OPPOSITE_PAIRS:
        assert tuple(-v for v in NEIGHBOUR_OFFSETS[p]) == NEIGHBOUR_OFFSETS[q]
    inner = (g.neighbours >= 0).all(axis=1).sum()
    assert inner == cell_count(9)  # all cells but the outer ring have 6 neighbours
    assert g.neighbours[g.start].tolist() == [-1, -1, 2, 4, 1, -1]


@given(st.integers(-40, 40), st.integers(-40, 40))
def test_cube_round_trip(q, r):
    x, y = cube_to_doubled(q, r, -q - r)
    assert (x + y) % 2 == 0
    assert doubled_to_cube(x, y) == (q, r, -q - r)
    assert cube_to_doubled(q, r) == (x, y)


def test_hex_distance_is_cube_distance():
    g = HexGrid(4)
    for a in range(g.size):
        qa = np.array(g.cube(a))
        for b in range(g.size):
            assert g.hex_distance(a, b) == int(np.abs(qa - np.array(g.cube(b))).max())


def test_metric_positions():
    g = HexGrid(10, spacing=0.1097)
    p = g.positions
    for cell in range(g.size):
        for n in g.neighbours[cell]:
            if n >= 0:
                assert np.hypot(*(p[n] - p[cell])) == pytest.approx(0.1097)
    assert np.allclose(p.mean(axis=0), 0.0, atol=1e-12)
    assert g.cell_at(*p[123]) == 123


def test_metric_positions_match_the_labs_mice_layout():
    """The lab's metric layout spans 2.34 m on its long diagonal: 0.046875 * 2.34 = 0.1096875 m spacing.

    Its space is rotated by 270 degrees with respect to nothing we use: the cell centres are laid out
    in the same orientation as the canonical file (west = -x, the +y neighbours NW and NE), which the
    comparison below shows.
    """
    mice = reference("world_implementation", "hexagonal.mice")
    assert mice["space"]["transformation"]["rotation"] == 270.0
    locs = np.array([[c["x"], c["y"]] for c in mice["cell_locations"]])
    g = HexGrid(10, spacing=0.046875 * 2.34)
    assert np.allclose(g.positions, locs, atol=1e-12)


def test_canonical_positions_are_the_labs_bit_for_bit():
    canonical = reference("world_implementation", "hexagonal.canonical")
    locs = np.array([[c["x"], c["y"]] for c in canonical["cell_locations"]])
    g = HexGrid(10)
    assert (g.canonical_positions == locs).all()  # exact equality: the lab's ties depend on it
    spacing = np.hypot(*(g.canonical_positions[4] - g.canonical_positions[0]))
    assert spacing == pytest.approx(0.046875)
    # circumscribed tile diameter, as the lab's cell_transformation gives it
    assert canonical["cell_transformation"]["size"] == pytest.approx(2 * 0.046875 / np.sqrt(3), rel=1e-6)


@pytest.mark.parametrize("radius", [3, 30])
def test_canonical_positions_other_radii(radius):
    g = HexGrid(radius)
    c = g.canonical_positions
    expected = 0.5 + (g.positions / g.spacing) * (3.0 / (6 * radius + 4))
    assert np.allclose(c, expected, atol=1e-12)
    # the lab's canonical space (size 1) holds 2R + 4/3 spacings across, as for R = 10 (0.046875)
    assert (c[g.goal, 0] - c[g.start, 0]) / (2 * radius) * (2 * radius + 4 / 3) == pytest.approx(1.0)


def test_bad_radius():
    with pytest.raises(ValueError):
        HexGrid(0)
