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
    from hexplan.arena.load import parse_overrides
    from hexplan.cli.progress import Heartbeat
    from hexplan.lint import check_arena_file

    overrides = parse_overrides(set_)
    issues: list[Issue] = []
    warned: list[Issue] = []
    report = []
    for path in arenas:
        # a large arena's first world takes seconds (then it is cached): say so rather than look hung
        slow = lambda: Heartbeat(f"computing the world of {path} (once, then cached)",  # noqa: E731
                                 lambda text: stderr.print(text, soft_wrap=True))
        checked = check_arena_file(path, overrides, warnings, slow)
        if not checked["ok"]:
            issues.extend(checked["issues"])
            report.append({**checked, "issues": [_issue_dict(i) for i in checked["issues"]]})
            continue
        warned.extend(checked["warnings"])
        report.append({**checked, "warnings": [_issue_dict(i) for i in checked["warnings"]]})
        # the OK lines are the command's result: stdout, unless --json puts the report there
        ok = f"OK {path}: {checked['name']!r}, radius {checked['radius']} ({checked['cells']} cells), " \
             f"{checked['obstacles']} obstacles (set {checked['obstacle_set']}), rules {checked['rules']}"
        if as_json:
            stderr.print(ok, soft_wrap=True)
        else:
            plain_console(soft_wrap=True).print(ok)
        for w in checked["warnings"]:
            stderr.print(str(w), soft_wrap=True)
    if as_json:
        typer.echo(json.dumps({"ok": not issues and not (strict and warned), "files": report}, indent=2))
    if issues:
        raise ConfigError(issues)
    if strict and warned:
        raise InputError(f"{len(warned)} warning{'s' * (len(warned) != 1)}, and --strict makes warnings fail")


def _issue_dict(i: Issue) -> dict[str, object]:
    return {"file": i.file, "line": i.line, "col": i.col, "path": i.path, "message": i.message, "level": i.level}
