"""A world cache entry that is damaged, tampered with or shared never crashes a run (issue 26, item 4).

Each tampered array below reached the kernels before (an out-of-range ``spawn_cells``, ``next_hop`` or
``options_idx`` was a segmentation fault in ``hexplan run``); now the entry is refused on load, moved
aside with one warning, and the world built again.
"""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest

from hexplan.arena.model import Arena
from hexplan.errors import HexplanWarning
from hexplan.grid import HexGrid
from hexplan.kernels import CacheError
from hexplan.world import build
from hexplan.world.build import build_world, compute_world

RADIUS = 4
N = 3 * RADIUS * (RADIUS + 1) + 1


def arena() -> Arena:
    grid = HexGrid(RADIUS)
    walls = tuple(sorted({grid.id_of(x, 0) for x in (-2, 0, 2)} | {grid.id_of(1, 1)}))
    return Arena(name="cache", radius=RADIUS, obstacles=walls)


@pytest.fixture
def entry(tmp_path, monkeypatch):
    """The path of a fresh cache entry of :func:`arena`'s world, and that world."""
    monkeypatch.setenv("HEXPLAN_CACHE", str(tmp_path / "worlds"))
    monkeypatch.setattr(build, "_memory", {})
    world = build_world(arena())
    (path,) = (tmp_path / "worlds").glob("*.npz")
    build._memory.clear()
    return path, world


def rewrite(path, **changes) -> None:
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays.update(changes)
    tmp = path.with_name("tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def loads_again(path, world) -> None:
    """The entry is refused with one warning and moved aside; the world built afresh is the true one."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        again = build_world(arena())
    mine = [w for w in caught if issubclass(w.category, HexplanWarning)]
    assert len(mine) == 1 and "could not be used" in str(mine[0].message), [str(w.message) for w in caught]
    assert path.with_name(path.name + ".bad").exists()
    for name in build._ARRAYS:
        assert np.array_equal(getattr(again, name), getattr(world, name)), name
    # and the entry written afresh loads without a warning
    build._memory.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("error", HexplanWarning)
        build_world(arena())


def _get(path, name):
    with np.load(path) as data:
        return data[name].copy()


TAMPERED = {
    "spawn_cells out of range": lambda p: {"spawn_cells": np.array([N + 5], dtype=np.int32)},
    "spawn_cells negative": lambda p: {"spawn_cells": np.array([-3], dtype=np.int32)},
    "spawn_cells of floats": lambda p: {"spawn_cells": _get(p, "spawn_cells").astype(np.float64)},
    "destination_cells on an obstacle": lambda p: {"destination_cells": np.array([int(np.flatnonzero(~_get(p, "free"))[0])], dtype=np.int32)},
    "next_hop out of range": lambda p: {"next_hop": _set(_get(p, "next_hop"), (0, 5), 30000)},
    "next_hop not a neighbour": lambda p: {"next_hop": _far_hop(p)},
    "distance below -1": lambda p: {"distance": _set(_get(p, "distance"), (0, 5), -7)},
    "distance of the wrong shape": lambda p: {"distance": _get(p, "distance")[:-1]},
    "options_idx out of range": lambda p: {"options_idx": _set(_get(p, "options_idx"), 0, N + 1)},
    "options_ptr past options_idx": lambda p: {"options_ptr": _set(_get(p, "options_ptr"), -1, 10**6)},
    "options_ptr decreasing": lambda p: {"options_ptr": _set(_get(p, "options_ptr"), 3, -1)},
    "lppo out of range": lambda p: {"lppo": np.array([N], dtype=np.int32)},
    "neighbours altered": lambda p: {"neighbours": _set(_get(p, "neighbours"), (0, 0), N + 9)},
    "free flipped": lambda p: {"free": ~_get(p, "free")},
    "component out of range": lambda p: {"component": _set(_get(p, "component"), 0, N)},
    "forward_options out of range": lambda p: {"forward_options": np.array([[0, N + 2]], dtype=np.int32)},
    "centrality NaN": lambda p: {"centrality": _set(_get(p, "centrality"), 0, np.nan)},
    "visible of the wrong shape": lambda p: {"visible": _get(p, "visible")[:, :1]},
}


def _set(a, index, value):
    a = a.copy()
    a[index] = value
    return a


def _far_hop(path):
    """next_hop[a, b] a free cell in range but not next to a: a walk along it would never end."""
    h, d = _get(path, "next_hop"), _get(path, "distance")
    a, b = np.argwhere(d > 2)[0]
    far = np.argwhere(d[a] > 1)[0][0]
    h[a, b] = far
    return h


@pytest.mark.parametrize("how", sorted(TAMPERED))
def test_a_tampered_array_is_refused_on_load(entry, how):
    path, world = entry
    rewrite(path, **TAMPERED[how](path))
    loads_again(path, world)


@pytest.mark.parametrize("damage", ["truncated", "flipped", "emptied", "missing array"])
def test_a_damaged_entry_is_rebuilt_and_moved_aside(entry, damage):
    path, world = entry
    data = path.read_bytes()
    if damage == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "flipped":
        flipped = bytearray(data)
        for i in range(len(data) // 3, len(data) // 3 + 64):
            flipped[i] ^= 0xFF
        path.write_bytes(bytes(flipped))
    elif damage == "emptied":
        path.write_bytes(b"")
    else:
        with np.load(path) as d:
            arrays = {k: d[k] for k in d.files if k != "lppo"}
        np.savez(path.with_name("tmp.npz"), **arrays)
        os.replace(path.with_name("tmp.npz"), path)
    loads_again(path, world)


def test_the_checks_accept_every_fresh_world():
    """No false alarm: worlds of several shapes pass the load checks as computed."""
    for a in (arena(), Arena(name="open", radius=3), Arena(name="one", radius=1)):
        world = compute_world(a)
        arrays = {name: getattr(world, name) for name in build._ARRAYS}
        build.check_arrays(arrays, a, world.grid)


@pytest.mark.parametrize("mode", [0o770, 0o777, 0o757])
def test_a_shared_world_cache_folder_is_refused(tmp_path, monkeypatch, mode):
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, mode)
    monkeypatch.setenv("HEXPLAN_CACHE", str(shared))
    monkeypatch.setattr(build, "_memory", {})
    with pytest.raises(CacheError, match="world cache folder .* writable by"):
        build_world(arena())
    assert not list(shared.rglob("*.npz"))
