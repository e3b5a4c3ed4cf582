"""``hexplan bench startup``: how long commands take to start, whether they load numba, and the first run.

Every measurement is a fresh ``python -m hexplan ...`` process, timed by the wall clock:

1. ``--help``, ``plugins`` and ``validate`` (median of ``--repeats``), and whether each imported numba;
2. ``import hexplan`` alone;
3. a first-ever ``hexplan run`` (empty numba and hexplan caches in a temporary folder) and the same run
   again with those caches filled (a warm start): wall time, and the run's slowest decision.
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
from typing import Any, Optional

import typer

from hexplan.cli.app import bench_app, stderr

_PROBE = ("import sys, time; t0 = time.perf_counter(); from hexplan.cli import main; code = main(sys.argv[1:]); "
          "print('\\nPROBE', 'numba' in sys.modules, time.perf_counter() - t0, code)")


def _timed(args: list[str], env: dict[str, str] | None = None) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    done = subprocess.run(args, capture_output=True, text=True, env={**os.environ, **(env or {})}, timeout=1800)
    return time.perf_counter() - t0, done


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
            env = {"NUMBA_CACHE_DIR": str(Path(tmp) / "numba"), "HEXPLAN_CACHE": str(Path(tmp) / "hexplan")}
            run = [sys.executable, "-m", "hexplan", "run", str(arena), "-p", planner, "-n", "1", "-q", "--json"]
            for label in ("first_run", "warm_start"):
                stderr.print(f"timing {label.replace('_', ' ')}: hexplan run {arena.name} -p {planner} -n 1 ...", markup=False, highlight=False)
                wall, done = _timed(run, env)
                if done.returncode != 0:
                    stderr.print(done.stderr, markup=False, highlight=False)
                    raise typer.Exit(1)
                result = json.loads(done.stdout)
                report[label] = {"wall_s": round(wall, 2), "ms_max": result["ms_max"], "ms_p99": result["ms_p99"],
                                 "notice": [x for x in done.stderr.splitlines() if x.startswith(("compiling", "compiled"))]}
    if as_json:
        typer.echo(json.dumps(report))
        return
    lines = [f"{'command':<40} {'median s':>9} {'min s':>7}  numba"]
    for c in report["commands"]:
        lines.append(f"{c['command'][:40]:<40} {c['wall_s_median']:>9.3f} {c['wall_s_min']:>7.3f}  {'imported' if c['imports_numba'] else 'not imported'}")
    i = report["import_hexplan"]
    label = 'python -c "import hexplan"'
    lines.append(f"{label:<40} {i['wall_s_median']:>9.3f} {'':>7}  {'imported' if i['imports_numba'] else 'not imported'}")
    for label in ("first_run", "warm_start"):
        if label in report:
            r = report[label]
            lines.append(f"{label.replace('_', ' ')} ({planner}, 1 episode): {r['wall_s']:.1f} s wall, slowest decision {r['ms_max']} ms, p99 {r['ms_p99']} ms")
    typer.echo("\n".join(lines))
