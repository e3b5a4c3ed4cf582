"""Kernels compile once per machine, for one set of argument types (issue 14, "Compile once, and less").

Both checks run ``hexplan run`` in fresh processes (the test process itself has called kernels from
many tests, with all sorts of argument types) and count numba's compile events
(:class:`hexplan.warmup.CompileCount`), never time.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

from hexplan.shipped import shipped_arena

_PROBE = textwrap.dedent("""
    import json, sys
    from hexplan.warmup import CompileCount, signatures
    from hexplan.cli import main
    runs = json.loads(sys.argv[1])
    with CompileCount() as counted:
        for argv in runs:
            code = main(argv)
            if code:
                sys.exit(code)
    print("PROBE " + json.dumps({"compiles": counted.total, "compiled": dict(counted.names), "signatures": signatures()}))
""")


def _probe(runs: list[list[str]], env: dict[str, str]) -> dict:
    done = subprocess.run([sys.executable, "-c", _PROBE, json.dumps(runs)], capture_output=True, text=True,
                          env={**os.environ, **env}, timeout=600)
    assert done.returncode == 0, done.stderr
    line = next(x for x in done.stdout.splitlines() if x.startswith("PROBE "))
    return json.loads(line[len("PROBE "):])


def _run(arena, planner: str, filter: str = "particle") -> list[str]:
    return ["run", str(arena), "--planner", planner, "--filter", filter, "--budget", "20", "--episodes", "1", "--quiet"]


def test_a_process_with_a_new_world_cache_compiles_nothing(tmp_path):
    arena = tmp_path / "small.yaml"
    arena.write_text("name: small\nlayout: {radius: 4}\nobstacles: [20, 21, 30]\n")
    # the user's kernel cache (compiled into now if it is cold): what a new HEXPLAN_CACHE used to miss
    _probe([_run(arena, "tlppo")], {"HEXPLAN_CACHE": str(tmp_path / "worlds-a")})
    # a new world cache: the world is built again, every kernel comes from the disk cache
    fresh = _probe([_run(arena, "tlppo")], {"HEXPLAN_CACHE": str(tmp_path / "worlds-b")})
    assert fresh["compiles"] == 0, fresh["compiled"]
    assert any("tlppo_kernels" in name for name in fresh["signatures"])  # the search ran, loaded from disk
    # and a world loaded from that cache has the same argument types as one just built
    loaded = _probe([_run(arena, "tlppo")], {"HEXPLAN_CACHE": str(tmp_path / "worlds-b")})
    assert loaded["compiles"] == 0, loaded["compiled"]


def test_every_kernel_is_compiled_for_one_set_of_argument_types(tmp_path):
    # empty caches: every kernel is compiled here, callees included (a caller loaded from the disk cache
    # brings its callees' code along without registering their signatures, which would hide a second one)
    arena = shipped_arena("cluttered")
    fresh = {"NUMBA_CACHE_DIR": str(tmp_path / "numba"), "HEXPLAN_KERNELS": str(tmp_path / "kernels"),
             "HEXPLAN_CACHE": str(tmp_path / "worlds")}
    seen = _probe([_run(arena, "tlppo"), _run(arena, "pomcp"), _run(arena, "tlppo", "occupancy")], fresh)
    sigs = seen["signatures"]
    assert any(".search" in name for name in sigs) and any("_reactive_kernels.substep_step" in name for name in sigs)
    many = {name: types for name, types in sigs.items() if len(types) > 1}
    assert not many, json.dumps(many, indent=1)
    # compiled now (a cold cache): each of hexplan's kernels once (numba's own helpers aside)
    assert all(n == 1 for name, n in seen["compiled"].items() if name.startswith("hexplan")), seen["compiled"]


def test_a_kernel_stream_is_the_array_draw_it_replaces():
    """:func:`hexplan.rng.stream` draws its two words one at a time (faster): the same words, so every
    random stream of a run, and the golden digests, stay as they were."""
    import numpy as np

    from hexplan.rng import stream

    for seed in range(200):
        a, b = np.random.default_rng(seed), np.random.default_rng(seed)
        for _ in range(5):
            fast = stream(a)
            assert fast.dtype == np.uint64 and fast.shape == (2,)
            assert fast.tolist() == b.integers(1, 2**63, size=2, dtype=np.uint64).tolist()
