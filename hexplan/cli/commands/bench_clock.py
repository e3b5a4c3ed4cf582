"""``hexplan bench clock``: the predator's transitions per prey step in lockstep and in each clocked world.

What it measures is :mod:`hexplan_plugins.transports.clock_bench`'s; this command parses and prints.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Optional

import typer

from hexplan.cli.groups import bench_app, plain_console, stderr
from hexplan.cli.options import KEY_VALUE, split_commas
from hexplan.errors import InputError


def _floats(texts: list[str], flag: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in texts if v.strip())
    except ValueError:
        raise InputError(f"{flag}: expected numbers (repeat, or a comma list), got {','.join(texts)!r}") from None
    if any(not v > 0 for v in values):
        raise InputError(f"{flag}: speeds must be > 0, got {','.join(texts)!r}")
    return values


@bench_app.command("clock")
def bench_clock(
    arena: Path = typer.Argument(..., metavar="ARENA", help="Arena file."),
    episodes: int = typer.Option(30, "--episodes", "-n", min=1, max=100_000, help="Episodes per world and condition."),
    seed: int = typer.Option(0, "--seed", min=0, help="First episode seed (each world plays its own seeds)."),
    prey: str = typer.Option("shortest-path", "--prey", help="The prey's walk: shortest-path, random or hold."),
    rules: list[str] = typer.Option(["paper,cellworld-2022"], "--rules", callback=split_commas, help="Rule sets: repeat, or a comma list."),
    speeds: list[str] = typer.Option(["0.4,1.0,1.5"], "--speeds", callback=split_commas, help="Predator speeds: repeat, or a comma list."),
    split: list[str] = typer.Option(["0.4,1.5"], "--split", callback=split_commas, help="Exploration and pursuit speeds of one more condition: two values ('' for none)."),
    worlds: list[str] = typer.Option(["clocked,habitat"], "--worlds", callback=split_commas, help="Clocked worlds to compare with lockstep (clocked, habitat): repeat, or a comma list."),
    sets: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override an arena key (repeatable), e.g. lppo.depth=3."),
    markdown: bool = typer.Option(False, "--markdown", help="Print the table as Markdown."),
    as_json: bool = typer.Option(False, "--json", help="Print the rows as JSON lines."),
) -> None:
    """Lockstep against each clocked world: the predator's change rate and hops per prey step, with tests."""
    from hexplan.arena import parse_overrides
    from hexplan_plugins.transports import clock_bench

    if prey not in clock_bench.POLICIES:
        raise InputError(f"--prey: expected one of {', '.join(clock_bench.POLICIES)}, got {prey!r}")
    chosen = tuple(worlds)
    bad = [w for w in chosen if w not in clock_bench.WORLDS or w == "lockstep"]
    if bad:
        raise InputError(f"--worlds: unknown {', '.join(map(repr, bad))} (expected clocked, habitat)")
    rule_sets = tuple(rules)
    split_speeds = _floats(split, "--split")
    if split_speeds and len(split_speeds) != 2:
        raise InputError(f"--split: expected two speeds (exploration,pursuit), got {','.join(split)!r}")
    extra = tuple(parse_overrides(sets))  # bad pairs are reported before anything runs
    conditions = clock_bench.conditions(_floats(speeds, "--speeds"), split_speeds or None, rule_sets)
    rows = []
    for condition in conditions:
        stderr.print(f"{condition.name}: {episodes} episodes in lockstep and {', '.join(chosen)}", soft_wrap=True)
        rows.extend(clock_bench.measure(arena, condition, episodes, seed, prey, chosen, extra))
    if as_json:
        for row in rows:
            typer.echo(json.dumps(asdict(row)))
        return
    plain_console(soft_wrap=True).print(clock_bench.format_rows(rows, markdown=markdown))
