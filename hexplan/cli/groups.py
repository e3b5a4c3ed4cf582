"""The typer apps (the root and its groups) and the consoles every command prints through.

Commands import this module, never :mod:`hexplan.cli.app` (the error boundary, which imports the
commands): so the command modules and the app do not import each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import typer
from rich.console import Console
from rich.text import Text

app = typer.Typer(name="hexplan", help="Real-time strategic planning in hexagonal predator-prey arenas.", no_args_is_help=True, add_completion=False)
import_app = typer.Typer(help="Import arenas from other tools' formats.", no_args_is_help=True)
export_app = typer.Typer(help="Export arenas to other tools' formats.", no_args_is_help=True)
bench_app = typer.Typer(help="Benchmarks: print timings (never asserted by the tests).", no_args_is_help=True)
app.add_typer(import_app, name="import")
app.add_typer(bench_app, name="bench")
app.add_typer(export_app, name="export")

# User text (file names, keys, values) reaches this console: nothing in it may be read as rich markup
# ("[/b]"), an emoji code (":100:") or highlighted. Styled labels go through :func:`say`.
stderr = Console(stderr=True, markup=False, emoji=False, highlight=False)


def plain_console(**options) -> Console:
    """A console for tables of user text on stdout: no markup, emoji or highlighting (see ``stderr``)."""
    return Console(markup=False, emoji=False, highlight=False, **options)


def say(label: str, text: str, style: str = "yellow") -> None:
    """One message on stderr: ``label:`` in ``style``, then ``text`` exactly as given."""
    stderr.print(Text.assemble((f"{label}:", style), " ", text), soft_wrap=True)


@dataclass(frozen=True)
class CommandGroups:
    """What ``register_commands(cli)`` receives: the root app and the import/export groups."""

    root: typer.Typer
    importers: typer.Typer
    exporters: typer.Typer
