"""``hexplan reproduce``: check every documented figure's game digest, or rerun one figure."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from hexplan.cli.groups import app, stderr


@app.command("reproduce")
def reproduce_command(
    name: Optional[str] = typer.Argument(None, help="The figure to rerun (a name in the registry).", show_default=False),
    check: bool = typer.Option(False, "--check", help="Recompute every figure's game digest (no episode played); exit 1 naming every stale one."),
    stamp_only: bool = typer.Option(False, "--stamp", help="With NAME: record the figure's digest under today's code without rerunning it."),
    registry_path: Optional[Path] = typer.Option(None, "--registry", help="The registry (default: docs/results/registry.yaml of this checkout)."),
    workdir: Path = typer.Option(Path("."), "--workdir", help="Where NAME's commands run (its arenas are made there; results paths are relative to it)."),
    executor: Optional[str] = typer.Option(None, "--executor", "-x", help="Executor for NAME's sweeps (replaces the recorded one)."),
    workers: Optional[int] = typer.Option(None, "--workers", "-w", help="Worker processes for NAME's sweeps (replaces the recorded count)."),
    as_json: bool = typer.Option(False, "--json", help="--check: one JSON object on stdout."),
) -> None:
    """Every published number, checked: --check compares each registered figure's game digest with
    today's code; NAME reruns one figure from its recorded commands (a sweep resumes from its file)."""
    from hexplan.reproduce import FAILING, ReproduceError, check as run_check, iter_report, load_registry, rerun, stamp_figure

    if check == (name is not None):
        raise ReproduceError("give --check, or the NAME of one figure to rerun")
    registry = load_registry(registry_path)
    if check:
        results = run_check(registry)
        if as_json:
            typer.echo(json.dumps({"figures": [{"name": c.figure.name, "doc": c.figure.doc, "section": c.figure.section,
                                                "state": c.state, "digest": c.digest, "recorded": c.figure.digest,
                                                "problems": c.problems} for c in results]}, indent=1))
        else:
            for line in iter_report(results):
                typer.echo(line)
        if any(c.state in FAILING for c in results):
            raise typer.Exit(1)
        return
    if stamp_only:
        digest = stamp_figure(registry, name)
        stderr.print(f"{name}: digest {digest} recorded in {registry.path}; its doc section's stamp line must show it",
                     markup=False, highlight=False, soft_wrap=True)
        return
    digest = rerun(registry, name, workdir, executor, workers, echo=lambda line: stderr.print(line, markup=False, highlight=False, soft_wrap=True))
    stderr.print(f"{name}: digest {digest} recorded in {registry.path}; update {registry.get(name).doc} § "
                 f"{registry.get(name).section} from the results and its stamp line", markup=False, highlight=False, soft_wrap=True)
