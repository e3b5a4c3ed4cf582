"""``hexplan plugins``: the loaded plugins, their versions and the components each provides."""

from __future__ import annotations

import json

import typer

from hexplan.cli.groups import app, plain_console
from hexplan.plugins import registry


@app.command("plugins")
def plugins_command(as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout.")) -> None:
    """List plugins, their distributions and versions, and the components they provide."""
    reg = registry()
    if as_json:
        rows = [
            {"name": p.name, "distribution": p.distribution, "version": p.version, "module": p.module,
             "error": p.error, "components": [{"kind": k, "name": n} for k, n in p.components],
             "commands": list(p.commands)}
            for p in reg.plugins
        ]
        typer.echo(json.dumps({"plugins": rows, "components": {k: reg.names(k) for k in reg.components}}, indent=2))
        return
    from rich.table import Table
    from rich.text import Text

    table = Table("plugin", "distribution", "version", "provides")
    for p in reg.plugins:
        # plugin metadata and errors are third-party text: shown literally, never as rich markup
        provided = [f"{k} {n}" for k, n in p.components] + [f"command {c}" for c in p.commands]
        provides = Text(", ".join(provided)) if not p.error else Text(f"failed: {p.error}", style="red")
        table.add_row(Text(p.name), Text(p.distribution), Text(p.version), provides)
    plain_console().print(table)
    # failures are also reported on stderr by every command (hexplan.cli.app)
