"""``hexplan lppo`` (table, JSON, figure), ``hexplan export cellworld`` on a hexplan arena, and the bench."""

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

ARENA = """\
name: small
layout: {radius: 5}
obstacles: [20, 21, 22, 40, 41, 55, 56, 57]
lppo: {centrality: truncated, depth: 2, k: 6}
"""


def hexplan(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hexplan", *args], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "HEXPLAN_CACHE": "off"})


@pytest.fixture()
def arena_file(tmp_path) -> Path:
    path = tmp_path / "small.yaml"
    path.write_text(ARENA)
    return path


def test_lppo_json_and_table(arena_file, tmp_path):
    world = build_world(load_arena(arena_file, components=False), cache=False)
    done = hexplan("lppo", str(arena_file), "--json")
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    assert [r["cell"] for r in data["lppo"]] == world.lppo.tolist()
    assert data["rule"]["depth"] == 2 and data["rule"]["k"] == 6
    for r in data["lppo"]:
        c = r["cell"]
        assert (r["x"], r["y"]) == tuple(world.grid.coordinates[c].tolist())
        assert r["centrality"] == pytest.approx(world.centrality[c])
        assert r["product"] == pytest.approx(world.derivative_product[c])
        assert r["options"] == len(world.options(c))
    assert {world.start, world.goal} <= {r["cell"] for r in data["lppo"] if r["endpoint"]}

    done = hexplan("lppo", str(arena_file), "--set", "lppo.k=1", "--set", "lppo.endpoints=false")
    assert done.returncode == 0, done.stderr
    assert "LPPOs" in done.stdout
    changed = build_world(load_arena(arena_file, [("lppo.k", 1), ("lppo.endpoints", False)], components=False), cache=False)
    for c in changed.lppo.tolist():
        assert f"│ {c} " in done.stdout


def test_lppo_plot(arena_file, tmp_path):
    figure = tmp_path / "lppo.png"
    done = hexplan("lppo", str(arena_file), "--plot", str(figure))
    assert done.returncode == 0, done.stderr
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    from PIL import Image

    with Image.open(figure) as im:
        width, height = im.size
        assert width > 2 * height  # three panels side by side
        colours = len(np.unique(np.asarray(im.convert("RGB")).reshape(-1, 3), axis=0))
        assert colours > 50  # colour maps, not a blank canvas


def test_lppo_errors(arena_file, tmp_path):
    done = hexplan("lppo", str(arena_file), "--plot", str(tmp_path / "x.gif"))
    assert done.returncode != 0 and "Traceback" not in done.stderr and ".png" in done.stderr
    done = hexplan("lppo", str(tmp_path / "missing.yaml"))
    assert done.returncode == 2 and "Traceback" not in done.stderr


def test_export_of_a_hexplan_arena(arena_file, tmp_path):
    out = tmp_path / "out"
    done = hexplan("export", "cellworld", str(arena_file), "--out", str(out))
    assert done.returncode == 0, done.stderr
    world = build_world(load_arena(arena_file, components=False), cache=False)
    cfg = "hexplan_r5"
    assert json.loads((out / "cell_group" / f"{cfg}.small.occlusions").read_text()) == [20, 21, 22, 40, 41, 55, 56, 57]
    assert json.loads((out / "cell_group" / f"{cfg}.small.lppo").read_text()) == world.lppo.tolist()
    vis = json.loads((out / "graph" / f"{cfg}.small.cell_visibility").read_text())
    assert vis == [np.flatnonzero(r).tolist() for r in world.visible]
    astar = json.loads((out / "paths" / f"{cfg}.small.astar").read_text())
    n = world.size
    coords = world.grid.coordinates
    s, d = world.start, world.goal
    # following the exported moves from start reaches the goal in `steps` moves
    cell, steps = s, astar["steps"][s * n + d]
    for _ in range(steps):
        m = astar["moves"][cell * n + d]
        cell = int(np.flatnonzero((coords == coords[cell] + [m["x"], m["y"]]).all(axis=1))[0])
    assert cell == d
    config = json.loads((out / "world_configuration" / cfg).read_text())
    assert len(config["cell_coordinates"]) == n


def test_bench_measure_runs():
    from hexplan.bench.world import measure

    row = measure({"radius": 3, "density": 0.1, "seed": 0}, repeats=1, first_ever=False)
    assert row["cells"] == 37
    for key in ("warm_process_s", "fresh_process_s", "numba_start_s", "cached_memory_s", "cached_disk_s"):
        assert row[key] >= 0


def test_bench_world_large_reports_time_memory_and_cache(tmp_path, capsys):
    """``bench world --only-large`` on a small radius: a fresh process's build, its peak RSS and cache
    size, for this tree and a baseline tree (here the same sources, to exercise the interleaving)."""
    import hexplan
    from hexplan.cli import main

    source = Path(hexplan.__file__).resolve().parents[1]
    assert main(["bench", "world", "--only-large", "--large-radius", "4", "--baseline", str(source), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["version"] for r in out["large"]] == ["this", "baseline"]
    for r in out["large"]:
        assert r["cells"] == 61 and r["build_s"] > 0 and r["peak_rss_bytes"] > 10_000_000 and r["cache_bytes"] > 0
    assert len(out["load_average"]) == 3
    assert main(["bench", "world", "--only-large", "--baseline", str(tmp_path)]) == 2  # not a source tree
