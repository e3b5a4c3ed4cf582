"""``hexplan schema``: the JSON Schema of arena files on stdout, for editors (yaml-language-server)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from hexplan.arena.schema import json_schema
from hexplan.cli.groups import app, stderr


def current_schema(with_plugins: bool = True) -> dict:
    """The schema, with the installed plugins' component names and parameter models if ``with_plugins``."""
    from hexplan.plugins import registry

    if not with_plugins:
        return json_schema()

    reg = registry()
    components = {kind: reg.names(kind) for kind in reg.components}
    params: dict[str, type | None] = {}
    for kind in reg.components:
        for name in reg.names(kind):
            params.setdefault(name, reg.get(kind, name).params_type)
    return json_schema(components, params)


@app.command("schema")
def schema_command(
    out: Path = typer.Option(None, "--out", "-o", help="Write the schema to this file instead of stdout."),
    with_plugins: bool = typer.Option(True, "--plugins/--no-plugins",
                                      help="Include the installed plugins' names and parameters (--no-plugins: the DSL alone)."),
) -> None:
    """Print the JSON Schema of arena files (put '# yaml-language-server: $schema=FILE' atop an arena)."""
    text = json.dumps(current_schema(with_plugins), indent=2)
    if out is None:
        typer.echo(text)
        return
    out.write_text(text + "\n")
    stderr.print(f"wrote {out}", highlight=False, markup=False)
