"""``hexplan bench gym``: steps per second of the gymnasium environments, one env and a batch.

What it measures, and how, is :mod:`hexplan.bench.gym` (callable from Python, returning plain data);
this module parses the command line and prints.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from hexplan.cli.groups import bench_app, say, stderr
from hexplan.cli.options import split_commas
from hexplan.errors import HexplanError


@bench_app.command("gym")
def bench_gym(
    arenas: list[Path] = typer.Option([], "--arena", callback=split_commas, help="Arena files (repeatable; default: the lab's 21_05 if its data is present, and cluttered)."),
    steps: int = typer.Option(50_000, "--steps", min=100, help="Steps per timing of a single env (the batch takes ten times as many)."),
    envs: int = typer.Option(64, "--envs", min=1, help="Rows of the vector env."),
    repeats: int = typer.Option(3, "--repeats", min=1, help="Timings per case (best and median printed)."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout."),
) -> None:
    """Time hexplan/Arena-v0: steps per second for one env and for a batch of --envs on one core."""
    from hexplan.bench._worlds import bench_worlds
    from hexplan.bench.gym import measure

    try:
        import gymnasium  # noqa: F401
    except ImportError:
        raise HexplanError("hexplan bench gym needs gymnasium: pip install 'hexplan[gym]'") from None
    out = []
    for label, arena in bench_worlds(arenas, [], say):
        stderr.print(f"timing {label} ...")
        for row in measure(arena, steps, envs, repeats):
            out.append({"world": label, **row})
    targets = {"single": 20_000, "batched": 200_000}
    if as_json:
        typer.echo(json.dumps({"cases": out, "targets_steps_per_s": targets}, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table("world", "case", "envs", "best steps/s", "median steps/s",
                  title="hexplan/Arena-v0 stepping, one core (best and median of repeats; the machine is shared)")
    for r in out:
        table.add_row(r["world"], r["case"], str(r["envs"]), f"{r['best']:,.0f}", f"{r['median']:,.0f}")
    Console().print(table)
    typer.echo("targets: >= 20,000 steps/s for one env, >= 200,000 for a batch of 64. Actions are drawn beforehand "
               "(uniform over the seven); resets are included.")
