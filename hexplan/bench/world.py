"""What ``hexplan bench world`` measures: world precomputation time, cold and cached, for 331 and 2,791 cells.

"Cold" has three meanings here, all printed:

- ``first ever``: a fresh process with an empty numba cache, so every kernel is compiled (what the
  very first run on a machine pays once; numba's ``cache=True`` keeps the compiled kernels);
- ``fresh process``: a new process with the numba cache filled, no world cache: what a user's
  ``hexplan run`` pays on its first world, loading the cached kernels included. Imports and numba's
  own start-up (about 0.3 s, paid once by any process that runs a numba kernel, the predator's and
  planners' too) are measured apart and printed beside it;
- ``warm process``: the computation alone, in a process whose kernels are loaded (median of repeats).

"Cached" is a second ``build_world`` of the same arena: from the in-process memory cache, and from
the disk cache (``$HEXPLAN_CACHE``) as a new process would read it.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

import numpy as np


_CHILD = """
import json, sys, time
t0 = time.perf_counter()
from hexplan.bench.world import bench_arena
arena = bench_arena(json.loads(sys.argv[1]))
t1 = time.perf_counter()
from hexplan.bench._numba_probe import numba_probe
from hexplan.world import compute_world
numba_probe(1)
t2 = time.perf_counter()
compute_world(arena)
t3 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "numba_start_s": t2 - t1, "build_s": t3 - t2}))
"""


# A fresh process building a large world as a user's first run does: computed, written to an empty
# world cache, then its kernel view made (``World.arrays()``, what the planners and predators read).
# Kernels are compiled beforehand on a small arena, so compilation is not counted.
_LARGE_CHILD = """
import json, os, resource, sys, time
from pathlib import Path
from typing import Callable
spec, cache = json.loads(sys.argv[1]), sys.argv[2]
from hexplan.bench.world import bench_arena
from hexplan.world import build, build_world
build_world(bench_arena({"radius": 4, "density": 0.1, "seed": 1}), cache=False).arrays()
arena = bench_arena(spec)
c0, t0 = time.process_time(), time.perf_counter()
world = build_world(arena)
world.arrays()
t1, c1 = time.perf_counter(), time.process_time()
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
files = [p for p in Path(cache).rglob("*.npz")]
print(json.dumps({"cells": int(world.size), "build_s": t1 - t0, "cpu_s": c1 - c0, "peak_rss_bytes": peak,
                  "cache_bytes": sum(p.stat().st_size for p in files)}))
"""


def bench_arena(spec: dict):
    """The arena a benchmark case describes: ``{"file": path}`` or a seeded random one.

    Random arenas: ``radius``, obstacle ``density`` (of all cells, start and goal kept free) and ``seed``,
    with the lab's rules (its tiles, tie rule, depth-1 centrality, top 10% plus endpoints).
    """
    from hexplan.arena import load_arena
    from hexplan.arena.model import Arena, LppoRule, PredatorRule, SpawnRule, VisibilityRule
    from hexplan.grid import HexGrid

    if "file" in spec:
        return load_arena(spec["file"], components=False)
    grid = HexGrid(spec["radius"])
    rng = np.random.default_rng(spec["seed"])
    inner = np.arange(1, grid.size - 1)
    blocked = rng.choice(inner, int(round(spec["density"] * grid.size)), replace=False)
    return Arena(
        name=f"bench-r{spec['radius']}", radius=spec["radius"], obstacles=tuple(sorted(int(c) for c in blocked)),
        visibility=VisibilityRule(tiles="lab"), lppo=LppoRule(depth=1, select="percent", percent=10.0),
        predator=PredatorRule(candidates="open", spawn=SpawnRule(rule="cellworld")),
    )


def _child(spec: dict, env: dict[str, str]) -> dict:
    done = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(spec)], capture_output=True, text=True, env=env, timeout=900)
    if done.returncode != 0:
        raise RuntimeError(done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "benchmark child failed")
    return json.loads(done.stdout.strip().splitlines()[-1])


def measure_large(spec: dict, source: str | None = None) -> dict:
    """A fresh process's build of ``spec``'s world (see ``_LARGE_CHILD``): wall and CPU seconds, peak RSS,
    world-cache bytes. ``source``: run that source tree instead (``PYTHONPATH``), to compare with another
    version of hexplan in the same run."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "HEXPLAN_CACHE": cache}
        if source is not None:
            env["PYTHONPATH"] = source
        cmd = [sys.executable, "-c", _LARGE_CHILD, json.dumps(spec), cache]
        # run outside any source tree: ``python -c`` puts the working folder first on the path
        done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=3600, cwd=cache)
    if done.returncode != 0:
        raise RuntimeError(done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "benchmark child failed")
    return json.loads(done.stdout.strip().splitlines()[-1])


def measure(spec: dict, repeats: int, first_ever: bool) -> dict:
    """Timings (seconds) of one benchmark case; see the module docstring for what each means."""
    from hexplan.world import build, build_world, compute_world

    arena = bench_arena(spec)
    compute_world(arena)  # load (or compile) the kernels in this process
    warm = []
    for _ in range(repeats):
        t = time.perf_counter()
        world = compute_world(arena)
        warm.append(time.perf_counter() - t)
    row = {"cells": world.size, "obstacles": int((~world.free).sum()), "lppo": len(world.lppo), "warm_process_s": statistics.median(warm),
           "warm_process_min_s": min(warm)}
    env = {**os.environ, "HEXPLAN_CACHE": "off"}
    fresh = [_child(spec, env) for _ in range(max(1, min(repeats, 3)))]
    row["fresh_process_s"] = statistics.median(f["build_s"] for f in fresh)
    row["numba_start_s"] = statistics.median(f["numba_start_s"] for f in fresh)
    row["import_s"] = statistics.median(f["import_s"] for f in fresh)
    if first_ever:
        with tempfile.TemporaryDirectory() as numba_cache:
            row["first_ever_s"] = _child(spec, {**env, "NUMBA_CACHE_DIR": numba_cache})["build_s"]
    with tempfile.TemporaryDirectory() as cache:
        old = os.environ.get("HEXPLAN_CACHE")
        os.environ["HEXPLAN_CACHE"] = cache
        try:
            build._memory.pop(arena.world_key(), None)
            build_world(arena)  # computes and writes the disk cache
            memory = []
            for _ in range(repeats):
                t = time.perf_counter()
                build_world(arena)
                memory.append(time.perf_counter() - t)
            row["cached_memory_s"] = statistics.median(memory)
            disk = []
            for _ in range(repeats):
                build._memory.pop(arena.world_key(), None)
                t = time.perf_counter()
                build_world(arena)
                disk.append(time.perf_counter() - t)
            row["cached_disk_s"] = statistics.median(disk)
        finally:
            build._memory.pop(arena.world_key(), None)
            if old is None:
                os.environ.pop("HEXPLAN_CACHE", None)
            else:
                os.environ["HEXPLAN_CACHE"] = old
    return row


def large_worlds(radii: list[int], density: float, repeats: int, baseline: Path | None,
                 progress: Callable[[str], None] = lambda text: None) -> list[dict]:
    """Fresh builds of each large arena, this tree and ``baseline`` alternating (medians of ``repeats``);
    ``progress`` hears each measurement as it starts."""
    versions = [("this", None)] + ([("baseline", str(baseline.resolve()))] if baseline is not None else [])
    rows = []
    for r in radii:
        spec = {"radius": r, "density": density, "seed": 1}
        runs: dict[str, list[dict]] = {name: [] for name, _ in versions}
        for i in range(repeats):
            for name, source in versions if i % 2 == 0 else versions[::-1]:
                progress(f"timing radius {r} ({name}, {i + 1}/{repeats}) ...")
                runs[name].append(measure_large(spec, source))
        for name, _ in versions:
            done = runs[name]
            rows.append({"case": f"radius {r}", "version": name, "cells": done[0]["cells"],
                         **{k: statistics.median(d[k] for d in done) for k in ("build_s", "cpu_s", "peak_rss_bytes", "cache_bytes")}})
    return rows
