"""``hexplan schema``: the JSON Schema of arena files on stdout, for editors (yaml-language-server)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from hexplan.cli.groups import app, stderr


@app.command("schema")
def schema_command(
    out: Path = typer.Option(None, "--out", "-o", help="Write the schema to this file instead of stdout."),
    with_plugins: bool = typer.Option(True, "--plugins/--no-plugins",
                                      help="Include the installed plugins' names and parameters (--no-plugins: the DSL alone)."),
) -> None:
    """Print the JSON Schema of arena files (put '# yaml-language-server: $schema=FILE' atop an arena)."""
    from hexplan.arena.schema import installed_schema

    text = json.dumps(installed_schema(with_plugins), indent=2)
    if out is None:
        typer.echo(text)
        return
    out.write_text(text + "\n")
    stderr.print(f"wrote {out}", highlight=False, markup=False)
