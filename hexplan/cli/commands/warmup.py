"""``hexplan warmup``: compile the kernels once, before the first run needs them (CI, installers)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Optional

import typer

from hexplan.cli.groups import app, stderr
from hexplan.cli.options import split_commas


@app.command("warmup")
def warmup_command(
    planners: list[str] = typer.Option([], "--planner", "-p", callback=split_commas, help="Planner to compile (repeatable or a comma list; default: every installed planner)."),
    filters: list[str] = typer.Option([], "--filter", "-f", callback=split_commas, help="Belief filter to compile (repeatable or a comma list; default: every installed filter)."),
    arena: Optional[Path] = typer.Option(None, "--arena", help="Arena whose predator to compile with (default: a small arena with the reactive predator)."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout: what was compiled and how long it took."),
) -> None:
    """Compile the planners', filters' and predator's numba kernels now; later runs load them from the disk cache."""
    from hexplan.arena import load_arena
    from hexplan.warmup import where_cached, warm_up

    loaded = load_arena(arena) if arena is not None else None
    predator = loaded.predator.plugin if loaded is not None else "reactive"
    say = lambda text: stderr.print(text, markup=False, highlight=False, soft_wrap=True)  # noqa: E731
    say(f"hexplan warmup: compiling the kernels of planners {', '.join(planners) or '(every installed one)'}, "
        f"filters {', '.join(filters) or '(every installed one)'} and predator {predator}. This is done once per "
        f"machine (and after an upgrade): the compiled code is cached in {where_cached()}.")
    t0 = time.perf_counter()
    done = warm_up(planners or None, filters or None, loaded, on_start=lambda p, f: say(f"  {p} with {f}..."))
    total = time.perf_counter() - t0
    for c in done.compiled:
        say(f"  {c.planner} with {c.filter} ({c.predator}): {c.seconds:.1f} s")
    for s in done.skipped:
        say(f"  skipped {s.kind} {s.name}: {s.reason}")
    say(f"done in {total:.1f} s")
    if as_json:
        typer.echo(json.dumps({"seconds": round(total, 3), "cache": where_cached(),
                               "compiled": [{"planner": c.planner, "filter": c.filter, "predator": c.predator,
                                             "seconds": round(c.seconds, 3)} for c in done.compiled],
                               "skipped": [{"kind": s.kind, "name": s.name, "reason": s.reason} for s in done.skipped]}))
