"""``hexplan bench startup``: how long commands take to start, whether they load numba, and the first run.

Every measurement is a fresh ``python -m hexplan ...`` process, timed by the wall clock:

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
from typing import Any, Optional

import typer

from hexplan.cli.app import bench_app, stderr

_PROBE = ("import sys, time; t0 = time.perf_counter(); from hexplan.cli import main; code = main(sys.argv[1:]); "
          "print('\\nPROBE', 'numba' in sys.modules, time.perf_counter() - t0, code)")


_COUNTED = ("import json, sys; from hexplan.warmup import CompileCount; counter = CompileCount().__enter__(); "
            "from hexplan.cli import main; code = main(sys.argv[1:]); "
            "sys.stderr.write('\\nCOMPILES %d\\n' % counter.total); "
            "sys.stderr.write('COMPILE_SECONDS %s\\n' % json.dumps(dict(counter.seconds))); sys.exit(code)")


def _timed(args: list[str], env: dict[str, str] | None = None) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    done = subprocess.run(args, capture_output=True, text=True, env={**os.environ, **(env or {})}, timeout=1800)
    return time.perf_counter() - t0, done


def _cpu_timed(args: list[str], env: dict[str, str]) -> tuple[float, float, subprocess.CompletedProcess]:
    """Wall seconds, CPU seconds (user + system of the child) and the finished process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall, done = _timed(args, env)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), done


def _command(argv: list[str], repeats: int) -> dict[str, Any]:
    walls = [_timed([sys.executable, "-m", "hexplan", *argv])[0] for _ in range(repeats)]
    _, probe = _timed([sys.executable, "-c", _PROBE, *argv])
    line = next((x for x in probe.stdout.splitlines() if x.startswith("PROBE ")), "PROBE ? nan ?")
    _, numba, _, code = line.split()
    return {"command": "hexplan " + " ".join(argv), "wall_s_median": round(statistics.median(walls), 3),
            "wall_s_min": round(min(walls), 3), "repeats": repeats, "imports_numba": numba == "True", "status": code}


@bench_app.command("startup")
def bench_startup(
    repeats: int = typer.Option(5, "--repeats", min=1, help="Processes per command (the median is reported)."),
    first_run: bool = typer.Option(True, "--first-run/--no-first-run", help="Also time a first-ever run (empty caches) and a warm start."),
    planner: str = typer.Option("tlppo", "--planner", "-p", help="Planner of the first-run measurement."),
    arena: Optional[Path] = typer.Option(None, "--arena", help="Arena of the first-run measurement (default: the shipped cluttered arena)."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout."),
    breakdown: int = typer.Option(0, "--breakdown", min=0, help="Also list the first run's N costliest compiled functions (CPU seconds of their own compiles)."),
) -> None:
    """Start-up time of --help, plugins and validate (and whether they import numba); first-ever and warm runs."""
    from hexplan.shipped import shipped_arena

    arena = arena or shipped_arena("cluttered")
    report: dict[str, Any] = {"python": sys.version.split()[0], "commands": []}
    for argv in (["--help"], ["plugins"], ["validate", str(arena)]):
        stderr.print(f"timing hexplan {' '.join(argv)} ({repeats} processes)...", markup=False, highlight=False)
        report["commands"].append(_command(argv, repeats))
    walls = [_timed([sys.executable, "-c", "import hexplan"])[0] for _ in range(repeats)]
    _, probe = _timed([sys.executable, "-c", "import sys, hexplan; print('numba' in sys.modules)"])
    report["import_hexplan"] = {"wall_s_median": round(statistics.median(walls), 3), "imports_numba": probe.stdout.strip() == "True"}
    if first_run:
        with tempfile.TemporaryDirectory(prefix="hexplan-first-run-") as tmp:
            env = {"NUMBA_CACHE_DIR": str(Path(tmp) / "numba"), "HEXPLAN_CACHE": str(Path(tmp) / "worlds"),
                   "HEXPLAN_KERNELS": str(Path(tmp) / "kernels")}
            run = [sys.executable, "-c", _COUNTED, "run", str(arena), "-p", planner, "-n", "1", "-q", "--json"]
            for label in ("first_run", "warm_start", "new_world_cache"):
                if label == "new_world_cache":
                    env["HEXPLAN_CACHE"] = str(Path(tmp) / "other-worlds")
                stderr.print(f"timing {label.replace('_', ' ')}: hexplan run {arena.name} -p {planner} -n 1 ...", markup=False, highlight=False)
                wall, cpu, done = _cpu_timed(run, env)
                if done.returncode != 0:
                    stderr.print(done.stderr, markup=False, highlight=False)
                    raise typer.Exit(1)
                result = json.loads(done.stdout)
                counted = [x for x in done.stderr.splitlines() if x.startswith("COMPILES ")]
                timed = [x for x in done.stderr.splitlines() if x.startswith("COMPILE_SECONDS ")]
                seconds = json.loads(timed[-1][len("COMPILE_SECONDS "):]) if timed else {}
                report[label] = {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
                                 "compiles": int(counted[-1].split()[1]) if counted else None,
                                 "compile_cpu_s": round(sum(seconds.values()), 2),
                                 "compile_cpu_s_by_function": {k: round(v, 3) for k, v in sorted(seconds.items(), key=lambda kv: -kv[1])},
                                 "ms_max": result["ms_max"], "ms_p99": result["ms_p99"],
                                 "notice": [x for x in done.stderr.splitlines() if x.startswith(("compiling", "compiled"))]}
            report["load_average"] = [round(x, 2) for x in os.getloadavg()]
    if as_json:
        typer.echo(json.dumps(report))
        return
    lines = [f"{'command':<40} {'median s':>9} {'min s':>7}  numba"]
    for c in report["commands"]:
        lines.append(f"{c['command'][:40]:<40} {c['wall_s_median']:>9.3f} {c['wall_s_min']:>7.3f}  {'imported' if c['imports_numba'] else 'not imported'}")
    i = report["import_hexplan"]
    label = 'python -c "import hexplan"'
    lines.append(f"{label:<40} {i['wall_s_median']:>9.3f} {'':>7}  {'imported' if i['imports_numba'] else 'not imported'}")
    for label in ("first_run", "warm_start", "new_world_cache"):
        if label in report:
            r = report[label]
            lines.append(f"{label.replace('_', ' ')} ({planner}, 1 episode): {r['wall_s']:.1f} s wall, {r['cpu_s']:.1f} CPU-s, "
                         f"{r['compiles']} kernels compiled, slowest decision {r['ms_max']} ms, p99 {r['ms_p99']} ms")
    if breakdown and "first_run" in report:
        r = report["first_run"]
        lines.append(f"first run's compiles: {r['compile_cpu_s']:.1f} CPU-s in all; the {breakdown} costliest (own CPU-s, callees' compiles left out):")
        for name, sec in list(r["compile_cpu_s_by_function"].items())[:breakdown]:
            lines.append(f"  {sec:7.2f}  {name}")
    if "load_average" in report:
        lines.append(f"load average {' '.join(map(str, report['load_average']))} ({os.cpu_count()} cores)")
    typer.echo("\n".join(lines))
