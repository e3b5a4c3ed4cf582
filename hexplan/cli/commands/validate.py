"""``hexplan validate ARENA...``: check arena files, reporting every problem of every file at once."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from hexplan.cli.groups import app, plain_console, stderr
from hexplan.cli.options import KEY_VALUE
from hexplan.errors import ConfigError, InputError, Issue


@app.command("validate")
def validate_command(
    arenas: list[Path] = typer.Argument(..., help="Arena files (YAML).", show_default=False),
    set_: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override a key for every file: key.path=value (repeatable)."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout: each file's outcome, issues and warnings."),
    strict: bool = typer.Option(False, "--strict", help="Warnings fail too: exit 2 when any file has one."),
    warnings: bool = typer.Option(True, "--warnings/--no-warnings", help="Check valid arenas for what would make a run go wrong (builds their worlds)."),
) -> None:
    """Validate arena files: 'OK' per valid file on stdout, its warnings on stderr; exit 2 listing all problems otherwise."""
    from hexplan.arena.load import load_arena, parse_overrides

    overrides = parse_overrides(set_)
    issues: list[Issue] = []
    warned: list[Issue] = []
    report = []
    for path in arenas:
        try:
            arena = load_arena(path, overrides)
        except ConfigError as exc:
            issues.extend(exc.issues)
            report.append({"file": str(path), "ok": False, "issues": [_issue_dict(i) for i in exc.issues]})
            continue
        found = _warnings(arena, path) if warnings else []
        warned.extend(found)
        cells = 3 * arena.radius * (arena.radius + 1) + 1
        report.append({"file": str(path), "ok": True, "name": arena.name, "cells": cells,
                       "obstacles": len(arena.obstacles), "obstacle_set": arena.obstacle_set, "rules": arena.rules,
                       "warnings": [_issue_dict(i) for i in found]})
        # the OK lines are the command's result: stdout, unless --json puts the report there
        ok = f"OK {path}: {arena.name!r}, radius {arena.radius} ({cells} cells), {len(arena.obstacles)} obstacles " \
             f"(set {arena.obstacle_set}), rules {arena.rules}"
        if as_json:
            stderr.print(ok, soft_wrap=True)
        else:
            plain_console(soft_wrap=True).print(ok)
        for w in found:
            stderr.print(str(w), soft_wrap=True)
    if as_json:
        typer.echo(json.dumps({"ok": not issues and not (strict and warned), "files": report}, indent=2))
    if issues:
        raise ConfigError(issues)
    if strict and warned:
        raise InputError(f"{len(warned)} warning{'s' * (len(warned) != 1)}, and --strict makes warnings fail")


def _warnings(arena, path: Path) -> list[Issue]:
    from hexplan.cli.progress import Heartbeat
    from hexplan.lint import arena_warnings
    from hexplan.world import build_world

    # a large arena's first world takes seconds (then it is cached): say so rather than look hung
    with Heartbeat(f"computing the world of {path} ({arena.radius} rings; once, then cached)",
                   lambda text: stderr.print(text, soft_wrap=True)):
        return arena_warnings(arena, build_world(arena))


def _issue_dict(i: Issue) -> dict[str, object]:
    return {"file": i.file, "line": i.line, "col": i.col, "path": i.path, "message": i.message, "level": i.level}
