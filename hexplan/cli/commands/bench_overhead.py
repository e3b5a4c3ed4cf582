"""``hexplan bench overhead``: what a decision costs around its search, and what a belief sample costs.

What it measures, and how, is :mod:`hexplan.bench.overhead` (callable from Python, returning plain data);
this module parses the command line and prints.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any, Optional

import typer

from hexplan.cli.groups import bench_app, stderr
from hexplan.cli.options import split_commas


@bench_app.command("overhead")
def bench_overhead(
    budget: int = typer.Option(10, "--budget", "-b", min=1, help="Branches per decision (small: the fixed part shows)."),
    decisions: int = typer.Option(300, "--decisions", min=1, help="Searched decisions timed per planner."),
    planners: list[str] = typer.Option(["tlppo,pomcp"], "--planner", "--planners", "-p", callback=split_commas,
                                       help="Planner names (repeat, or a comma list)."),
    samples: int = typer.Option(1000, "--samples", min=1, help="States per belief sample."),
    repeats: int = typer.Option(500, "--repeats", min=1, help="Timed samples per filter (the median is reported)."),
    arena: Optional[Path] = typer.Option(None, "--arena", help="Arena (default: the shipped cluttered arena)."),
    baseline: Optional[Path] = typer.Option(None, "--baseline", help="A hexplan source tree whose decisions to time too, "
                                            "in alternating fresh processes (no sample times then)."),
    rounds: int = typer.Option(5, "--rounds", min=1, help="With --baseline: processes per version (medians)."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout."),
) -> None:
    """Per-decision overhead (decision time minus the planner's kernels) and belief sample times."""
    from hexplan.bench.overhead import versions_compared, decision_overhead, sample_time
    from hexplan.shipped import shipped_arena

    arena = arena or shipped_arena("cluttered")
    if baseline is not None:
        if not (baseline / "hexplan" / "__init__.py").is_file():
            from hexplan.errors import InputError

            raise InputError(f"--baseline {baseline}: not a hexplan source tree (no hexplan/__init__.py)")
        rows = [row for p in planners if p for row in versions_compared(arena, p, budget, decisions, baseline, rounds, lambda text: stderr.print(text))]
        _print_compared(arena, rows, as_json)
        return
    report: dict[str, Any] = {"arena": str(arena), "decisions": [], "samples": []}
    for planner in [p for p in planners if p]:
        stderr.print(f"timing {planner} decisions at {budget} branches...", markup=False, highlight=False)
        report["decisions"].append(decision_overhead(arena, planner, budget, decisions))
    for filter in ("particle", "occupancy"):
        stderr.print(f"timing {filter} sample({samples})...", markup=False, highlight=False)
        report["samples"].append(sample_time(arena, filter, samples, repeats))
    report["load_average"] = [round(x, 2) for x in os.getloadavg()]
    if as_json:
        typer.echo(json.dumps(report))
        return
    lines = [f"{'planner':<10} {'budget':>6} {'decisions':>9} {'decide us':>10} {'kernels us':>11} {'overhead us':>12} "
             f"{'kernels CPU us':>15}"]
    for r in report["decisions"]:
        lines.append(f"{r['planner']:<10} {r['budget']:>6} {r['decisions']:>9} {r['decide_us']!s:>10} {r['kernels_us']!s:>11} "
                     f"{r['overhead_us']!s:>12} {r['kernels_cpu_us']!s:>15}")
    for r in report["samples"]:
        lines.append(f"{r['filter']} sample({r['n']}): {r['sample_us']} us (median of {r['repeats']})")
    lines.append(f"load average {' '.join(map(str, report['load_average']))} ({os.cpu_count()} cores)")
    typer.echo("\n".join(lines))


def _print_compared(arena: Path, rows: list[dict], as_json: bool) -> None:
    load = [round(x, 2) for x in os.getloadavg()]
    if as_json:
        typer.echo(json.dumps({"arena": str(arena), "versions": rows, "load_average": load}))
        return
    lines = [f"{'planner':<10} {'budget':>6} {'version':<9} {'rounds':>6} {'decide us':>10} {'kernels us':>11} "
             f"{'kernels CPU us':>15}  tree"]
    for r in rows:
        lines.append(f"{r['planner']:<10} {r['budget']:>6} {r['version']:<9} {r['rounds']:>6} {r['decide_us']!s:>10} "
                     f"{r['kernels_us']!s:>11} {r['kernels_cpu_us']!s:>15}  {r['tree']}")
        lines.append(f"{'':<10} {'':>6} {'':<9} {'':>6} kernels CPU us by round: "
                     f"{' '.join(str(x) for x in r['kernels_cpu_rounds_us'])}")
    lines.append(f"medians over rounds of each round's median; load average {' '.join(map(str, load))} ({os.cpu_count()} cores)")
    typer.echo("\n".join(lines))
