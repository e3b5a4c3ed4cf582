"""``hexplan lppo ARENA``: the arena's locations where planning pays off, as a table, JSON or a figure.

What it reports is :mod:`hexplan.lppo_report` (callable from Python); this module parses and prints.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from hexplan.cli.groups import app, plain_console, stderr
from hexplan.cli.options import KEY_VALUE
from hexplan.errors import HexplanError, InputError


@app.command("lppo")
def lppo_command(
    arena: Path = typer.Argument(..., help="Arena file (YAML)."),
    set_: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override an arena key: key.path=value (repeatable)."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout."),
    plot: Path = typer.Option(None, "--plot", help="Also write a figure (PNG, PDF or SVG): arena and LPPOs, centrality, derivative product."),
    every_cell: bool = typer.Option(False, "--all", help="List every free cell (centrality, product, LPPO or not), to choose a threshold."),
) -> None:
    """The LPPO cells of an arena: id, coordinates, centrality, derivative product, options and what was added."""
    from hexplan.arena import load_arena, parse_overrides
    from hexplan.lint import arena_warnings
    from hexplan.lppo_report import lppo_rows, plot_lppo, product_scale
    from hexplan.world import build_world

    loaded = load_arena(arena, parse_overrides(set_))
    world = build_world(loaded)
    rows = lppo_rows(world, world.free_cells if every_cell else None)
    warnings = arena_warnings(loaded, world)
    for w in warnings:
        stderr.print(str(w), soft_wrap=True)
    added_at = sorted({int(c) for c, _ in world.forward_options.tolist()})
    if plot is not None:
        if plot.suffix.lower() not in (".png", ".pdf", ".svg"):
            raise InputError(f"{plot}: --plot writes .png, .pdf or .svg files")
        try:
            plot_lppo(loaded, world, plot)
        except OSError as exc:
            raise HexplanError(f"{plot}: cannot write: {exc.strerror or exc}") from None
        stderr.print(f"wrote {plot}", highlight=False)
    rule = loaded.lppo
    if as_json:
        typer.echo(json.dumps({
            "arena": loaded.name, "cells": world.size, "free": int(world.free.sum()),
            "rule": {"centrality": rule.centrality, "depth": rule.depth, "product": rule.product, "select": rule.select,
                     "k": rule.k, "threshold": rule.threshold, "percent": rule.percent, "endpoints": rule.endpoints,
                     "options": rule.options, "zero_products": rule.zero_products, "forward": rule.forward},
            "lppos": len(world.lppo), "product_scale": product_scale(world),
            "forward_options": world.forward_options.tolist(),
            "warnings": [{"path": w.path, "message": w.message, "line": w.line, "col": w.col} for w in warnings],
            "cells" if every_cell else "lppo": rows,
        }, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    how = {"top-k": f"top {rule.k} (ties kept)", "percent": f"top {rule.percent}% of free cells", "threshold": f"product >= {rule.threshold}"}[rule.select]
    centrality = "eigenvector" if rule.centrality == "eigenvector" else f"truncated depth {rule.depth}"
    forward = f"; a way forward added at {len(added_at)} cells" if added_at else ""
    table = Table("cell", "x", "y", "centrality", "product", "LPPO", "options", "added",
                  title=f"{loaded.name}: {len(world.lppo)} LPPOs ({centrality}, {rule.product} product, {how}"
                        f"{', start and goal added' if rule.endpoints else ''}; options rule {rule.options}{forward})")
    for r in rows:
        table.add_row(str(r["cell"]), str(r["x"]), str(r["y"]), f"{r['centrality']:.6g}", f"{r['product']:.6g}",
                      "yes" if r["lppo"] else "", str(r["options"]), ", ".join(map(str, r["forward_added"])))
    plain_console(width=max(100, Console().width)).print(table)
