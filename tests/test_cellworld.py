"""Import and export of the lab's cellworld data: the imported worlds reproduce the lab's stored files.

These tests read the lab's data from ../shared/reference/cellworld_data and skip when it is absent.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hexplan.arena import load_arena
from hexplan.world import build_world
from hexplan.world.visibility import visibility_matrix
from hexplan_plugins.interop import cellworld as cw

REFERENCE = (Path(__file__).parents[1] / ".." / "shared" / "reference" / "cellworld_data").resolve()
GRAPH_WORLDS = ("00_00", "01_01", "02_02", "03_03", "04_04", "05_05", "05_07", "06_06", "07_07",
                "08_08", "09_09", "10_03", "10_10", "20_05", "21_05")

pytestmark = pytest.mark.skipif(not REFERENCE.is_dir(), reason=f"reference data not available: {REFERENCE}")


def stored(*parts: str):
    return json.loads(REFERENCE.joinpath(*parts).read_text())


def hexplan(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hexplan", *args], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "HEXPLAN_CACHE": "off"})


def import_arena(world: str, folder: Path):
    path = folder / f"{world}.yaml"
    path.write_text(cw.import_world(REFERENCE, world))
    return load_arena(path, components=False)


@pytest.fixture(scope="module")
def exported_21_05(tmp_path_factory):
    """21_05 imported and exported through the command line, as a user would."""
    tmp = tmp_path_factory.mktemp("cellworld")
    arena = tmp / "arena.yaml"
    done = hexplan("import", "cellworld", str(REFERENCE), "--world", "21_05", "-o", str(arena))
    assert done.returncode == 0, done.stderr
    out = tmp / "out"
    done = hexplan("export", "cellworld", str(arena), "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "hexagonal.21_05.astar" in done.stdout
    return arena, out


def test_imported_arena_carries_the_labs_rules(exported_21_05):
    arena = load_arena(exported_21_05[0], components=False)
    assert arena.rules == "cellworld-2022"
    assert arena.obstacles == tuple(sorted(stored("cell_group", "hexagonal.21_05.occlusions")))
    assert arena.visibility.tiles == "lab"
    assert arena.paths.tie == "euclidean"
    lp = arena.lppo
    assert (lp.centrality, lp.depth, lp.product, lp.select, lp.k, lp.endpoints, lp.options) == (
        "truncated", 1, "absolute", "top-k", 33, True, "unblocked")
    assert arena.predator.candidates == "free"  # the 2022 simulator draws from every cell it sees (the preset)
    assert (arena.predator.spawn.rule, arena.predator.spawn.min_distance) == ("cellworld", 0.5)
    assert arena.spacing == pytest.approx(0.1096875)
    # the rest of the 2022 preset comes with `rules: cellworld-2022`
    assert arena.predator.destinations == "visible" and arena.capture.rule == "same-cell"


@pytest.mark.parametrize("kind, folder, stored_name", [
    ("cell_visibility", "graph", "cell_visibility"),
    ("options", "graph", "options"),
    ("astar", "paths", "astar"),
    ("lppo", "cell_group", "lppo"),
    ("predator_destinations", "cell_group", "predator_destinations"),
    ("occlusions", "cell_group", "occlusions"),
    # the spawn rule's cells are the set the 2022 simulations used; `spawn_locations` is a later hand edit
    ("spawn_locations_old", "cell_group", "spawn_locations_old"),
])
def test_export_of_21_05_equals_the_stored_files(exported_21_05, kind, folder, stored_name):
    ours = json.loads((exported_21_05[1] / folder / f"hexagonal.21_05.{kind}").read_text())
    assert ours == stored(folder, f"hexagonal.21_05.{stored_name}")


def test_export_writes_the_labs_layout(exported_21_05):
    out = exported_21_05[1]
    assert json.loads((out / "world_configuration" / "hexagonal").read_text()) == stored("world_configuration", "hexagonal")
    canonical = json.loads((out / "world_implementation" / "hexagonal.canonical").read_text())
    lab = stored("world_implementation", "hexagonal.canonical")
    assert canonical["cell_locations"] == lab["cell_locations"]  # bit for bit
    assert canonical["space"] == lab["space"]
    assert canonical["cell_transformation"]["size"] == pytest.approx(lab["cell_transformation"]["size"], rel=1e-12)
    mice = json.loads((out / "world_implementation" / "hexagonal.mice").read_text())
    lab_mice = stored("world_implementation", "hexagonal.mice")
    ours_m = np.array([[c["x"], c["y"]] for c in mice["cell_locations"]])
    lab_m = np.array([[c["x"], c["y"]] for c in lab_mice["cell_locations"]])
    assert np.allclose(ours_m, lab_m, atol=1e-12)
    assert mice["space"]["transformation"]["size"] == pytest.approx(2.34)


def test_20_05_paths_equal_the_stored_astar(tmp_path):
    world = build_world(import_arena("20_05", tmp_path), cache=False)
    table = cw.astar_table(world)
    lab = stored("paths", "hexagonal.20_05.astar")
    assert table["steps"] == lab["steps"]
    assert table["moves"] == lab["moves"]


def visibility_rows(world) -> list[list[int]]:
    return [np.flatnonzero(world.visible[i]).tolist() for i in range(world.size)]


@pytest.mark.parametrize("world_name", [w for w in GRAPH_WORLDS if w != "01_01"])
def test_visibility_equals_the_stored_graph(tmp_path, world_name):
    world = build_world(import_arena(world_name, tmp_path), cache=False)
    assert visibility_rows(world) == stored("graph", f"hexagonal.{world_name}.cell_visibility")


def test_01_01_graph_was_made_from_another_occlusion_set():
    """The stored 01_01 graph is not that of 01_01's occlusion file: it was made with occluded cells
    108, 193, 298, 314 (its empty rows), while the file now lists 65, 73, 108, 193. With the cells it was
    made from, hexplan's visibility reproduces it exactly."""
    graph = stored("graph", "hexagonal.01_01.cell_visibility")
    occluded = [i for i, row in enumerate(graph) if not row]
    assert occluded == [108, 193, 298, 314]
    assert sorted(stored("cell_group", "hexagonal.01_01.occlusions")) == [65, 73, 108, 193]
    from hexplan.grid import HexGrid

    grid = HexGrid(10)
    free = np.ones(grid.size, dtype=bool)
    free[occluded] = False
    vis = visibility_matrix(grid.positions / grid.spacing, free, "lab", "blocks", coordinates=grid.coordinates, radius=10)
    assert [np.flatnonzero(r).tolist() for r in vis] == graph


def test_world_statistics_of_21_05(tmp_path):
    """Depth-1 truncated centrality and its absolute derivative product are the lab's spatial statistics."""
    world = build_world(import_arena("21_05", tmp_path), cache=False)
    stats = stored("world_statistics", "hexagonal.21_05")
    connections = np.array(stats["spatial_connections"])
    free_neighbours = (world.neighbours >= 0).sum(axis=1)
    assert (np.where(world.free, free_neighbours, 0) == connections).all()
    # the stored floats have 6 significant digits
    assert np.allclose(world.centrality, stats["spatial_centrality"], rtol=1e-5, atol=1e-8)
    assert np.allclose(world.derivative_product, stats["spatial_centrality_derivative"], rtol=1e-5, atol=1e-14)
    assert (world.derivative_product * connections.sum() ** 3).round().astype(int).tolist() == stats["spatial_connections_derivative"]


def test_every_occlusion_set_reads_and_validates_and_a_spread_of_them_imports(tmp_path):
    """All 754 occlusion sets are read and their arena files validated; the whole import (which also
    builds each world to check its LPPO set against the stored one, 0.14 s a world) runs on every 30th
    and on the worlds with stored graphs, which keeps this test at seconds rather than 100 s."""
    names = cw.available_worlds(REFERENCE)
    assert len(names) >= 724
    grid = cw.check_layout(REFERENCE)
    spacing = cw.lab_spacing(REFERENCE)
    for name in names:
        obstacles = cw.read_occlusions(REFERENCE, name, grid.size)
        path = tmp_path / f"{name}.yaml"
        path.write_text(cw.arena_yaml(name, obstacles, spacing, str(REFERENCE), dict(cw.LAB_RULES["lppo"])))
        arena = load_arena(path, components=False)
        assert list(arena.obstacles) == sorted(set(stored("cell_group", f"hexagonal.{name}.occlusions")))
        assert arena.name == f"cellworld-{name}"
    for name in sorted(set(names[::30]) | set(GRAPH_WORLDS)):
        arena = import_arena(name, tmp_path)
        assert list(arena.obstacles) == sorted(set(stored("cell_group", f"hexagonal.{name}.occlusions")))


def test_import_errors(tmp_path):
    done = hexplan("import", "cellworld", str(REFERENCE), "--world", "21_5")
    assert done.returncode == 2
    assert "did you mean '21_05'" in done.stderr and "Traceback" not in done.stderr
    done = hexplan("import", "cellworld", str(tmp_path), "--world", "21_05")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    (tmp_path / "world_configuration").mkdir()
    (tmp_path / "world_configuration" / "hexagonal").write_text("{not json")
    done = hexplan("import", "cellworld", str(tmp_path), "--world", "21_05")
    assert done.returncode == 2 and "not JSON" in done.stderr and "Traceback" not in done.stderr


def test_import_to_stdout_round_trips(tmp_path):
    done = hexplan("import", "cellworld", str(REFERENCE), "--world", "10_10")
    assert done.returncode == 0, done.stderr
    path = tmp_path / "a.yaml"
    path.write_text(done.stdout)
    assert load_arena(path, components=False).obstacles == tuple(sorted(stored("cell_group", "hexagonal.10_10.occlusions")))
