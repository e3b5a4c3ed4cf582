"""What ``hexplan bench startup`` measures: how long commands take to start, whether they load numba, and the first run.

Every measurement is a fresh ``python -m hexplan ...`` process, timed by the wall clock (and, for the
commands, by the child's CPU time, which a loaded machine inflates much less):

1. ``--help``, ``plugins`` and ``validate`` (median of ``--repeats``), and whether each imported numba;
2. ``import hexplan`` alone;
3. a first-ever ``hexplan run`` (empty numba, kernel and world caches in a temporary folder), the same
   run again with those caches filled (a warm start), and once more with a new, empty world cache
   (``HEXPLAN_CACHE``) and the same compiled code: wall time, the process's CPU time (user + system,
   of the child), how many kernels numba compiled in it (:class:`hexplan.warmup.CompileCount`; a later
   process should compile none), and the run's slowest decision.
"""

from __future__ import annotations

import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable

_PROBE = ("import sys, time; t0 = time.perf_counter(); from hexplan.cli import main; code = main(sys.argv[1:]); "
          "print('\\nPROBE', 'numba' in sys.modules, time.perf_counter() - t0, code)")


_COUNTED = ("import json, sys; from hexplan.warmup import CompileCount; counter = CompileCount().__enter__(); "
            "from hexplan.cli import main; code = main(sys.argv[1:]); "
            "sys.stderr.write('\\nCOMPILES %d\\n' % counter.total); "
            "sys.stderr.write('COMPILE_SECONDS %s\\n' % json.dumps(dict(counter.seconds))); sys.exit(code)")


def timed(args: list[str], env: dict[str, str] | None = None) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    done = subprocess.run(args, capture_output=True, text=True, env={**os.environ, **(env or {})}, timeout=1800)
    return time.perf_counter() - t0, done


def cpu_timed(args: list[str], env: dict[str, str]) -> tuple[float, float, subprocess.CompletedProcess]:
    """Wall seconds, CPU seconds (user + system of the child) and the finished process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall, done = timed(args, env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), done


def command(argv: list[str], repeats: int) -> dict[str, Any]:
    """``hexplan ARGV`` in ``repeats`` fresh processes: median and least wall seconds, the median CPU seconds
    (user + system of the child: what a loaded machine does not inflate), and whether it imported numba."""
    runs = [cpu_timed([sys.executable, "-m", "hexplan", *argv], {}) for _ in range(repeats)]
    walls, cpus = [w for w, _, _ in runs], [c for _, c, _ in runs]
    _, probe = timed([sys.executable, "-c", _PROBE, *argv])
    line = next((x for x in probe.stdout.splitlines() if x.startswith("PROBE ")), "PROBE ? nan ?")
    _, numba, _, code = line.split()
    return {"command": "hexplan " + " ".join(argv), "wall_s_median": round(statistics.median(walls), 3),
            "wall_s_min": round(min(walls), 3), "cpu_s_median": round(statistics.median(cpus), 3), "repeats": repeats,
            "imports_numba": numba == "True", "status": code}


def first_runs(arena: Path, planner: str, progress: Callable[[str], None] = lambda text: None) -> dict[str, Any]:
    """A first-ever run (empty caches), a warm start, and a start with a new, empty world cache, each a fresh
    ``hexplan run ARENA -p PLANNER -n 1`` process: ``{"first_run": {...}, "warm_start": ..., "new_world_cache": ...}``.

    Raises :class:`RuntimeError` with the child's stderr if a run fails.
    """
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="hexplan-first-run-") as tmp:
        env = {"NUMBA_CACHE_DIR": str(Path(tmp) / "numba"), "HEXPLAN_CACHE": str(Path(tmp) / "worlds"),
               "HEXPLAN_KERNELS": str(Path(tmp) / "kernels")}
        run = [sys.executable, "-c", _COUNTED, "run", str(arena), "-p", planner, "-n", "1", "-q", "--json"]
        for label in ("first_run", "warm_start", "new_world_cache"):
            if label == "new_world_cache":
                env["HEXPLAN_CACHE"] = str(Path(tmp) / "other-worlds")
            progress(f"timing {label.replace('_', ' ')}: hexplan run {arena.name} -p {planner} -n 1 ...")
            wall, cpu, done = cpu_timed(run, env)
            if done.returncode != 0:
                raise RuntimeError(done.stderr)
            result = json.loads(done.stdout)
            counted = [x for x in done.stderr.splitlines() if x.startswith("COMPILES ")]
            spent = [x for x in done.stderr.splitlines() if x.startswith("COMPILE_SECONDS ")]
            seconds = json.loads(spent[-1][len("COMPILE_SECONDS "):]) if spent else {}
            out[label] = {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
                          "compiles": int(counted[-1].split()[1]) if counted else None,
                          "compile_cpu_s": round(sum(seconds.values()), 2),
                          "compile_cpu_s_by_function": {k: round(v, 3) for k, v in sorted(seconds.items(), key=lambda kv: -kv[1])},
                          "ms_max": result["ms_max"], "ms_p99": result["ms_p99"],
                          "notice": [x for x in done.stderr.splitlines() if x.startswith(("compiling", "compiled"))]}
    return out


def measure(arena: Path, repeats: int = 5, first_run: bool = True, planner: str = "tlppo",
            progress: Callable[[str], None] = lambda text: None) -> dict[str, Any]:
    """Everything ``hexplan bench startup`` prints, as plain data (see the module docstring)."""
    report: dict[str, Any] = {"python": sys.version.split()[0], "commands": []}
    for argv in (["--help"], ["plugins"], ["validate", str(arena)]):
        progress(f"timing hexplan {' '.join(argv)} ({repeats} processes)...")
        report["commands"].append(command(argv, repeats))
    walls = [timed([sys.executable, "-c", "import hexplan"])[0] for _ in range(repeats)]
    _, probe = timed([sys.executable, "-c", "import sys, hexplan; print('numba' in sys.modules)"])
    report["import_hexplan"] = {"wall_s_median": round(statistics.median(walls), 3), "imports_numba": probe.stdout.strip() == "True"}
    if first_run:
        report.update(first_runs(arena, planner, progress))
    report["load_average"] = [round(x, 2) for x in os.getloadavg()]
    return report
