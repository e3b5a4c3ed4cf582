"""``hexplan bench startup``: how long commands take to start, whether they load numba, and the first run.

What it measures, and how, is :mod:`hexplan.bench.startup` (callable from Python, returning plain data);
this module parses the command line and prints.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Optional

import typer

from hexplan.cli.groups import bench_app, stderr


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
    from hexplan.bench.startup import measure
    from hexplan.shipped import shipped_arena

    arena = arena or shipped_arena("cluttered")
    try:
        report = measure(arena, repeats, first_run, planner, lambda text: stderr.print(text, markup=False, highlight=False))
    except RuntimeError as exc:  # a child run failed: its own stderr says why
        stderr.print(str(exc), markup=False, highlight=False)
        raise typer.Exit(1) from None
    if as_json:
        typer.echo(json.dumps(report))
        return
    lines = [f"{'command':<40} {'median s':>9} {'min s':>7} {'cpu s':>7}  numba"]
    for c in report["commands"]:
        lines.append(f"{c['command'][:40]:<40} {c['wall_s_median']:>9.3f} {c['wall_s_min']:>7.3f} {c['cpu_s_median']:>7.3f}  "
                     f"{'imported' if c['imports_numba'] else 'not imported'}")
    i = report["import_hexplan"]
    label = 'python -c "import hexplan"'
    lines.append(f"{label:<40} {i['wall_s_median']:>9.3f} {'':>7} {'':>7}  {'imported' if i['imports_numba'] else 'not imported'}")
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
    lines.append("median s, min s: wall clock of each fresh process; cpu s: its user + system CPU time (median)")
    if "load_average" in report:
        lines.append(f"load average {' '.join(map(str, report['load_average']))} ({os.cpu_count()} cores)")
    typer.echo("\n".join(lines))
