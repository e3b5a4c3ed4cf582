"""The typer apps (the root and its groups) and the consoles every command prints through.

Commands import this module, never :mod:`hexplan.cli.app` (the error boundary, which imports the
commands): so the command modules and the app do not import each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import typer
from rich.console import Console
from rich.text import Text

class CommandGroup(typer.core.TyperGroup):
    """A group whose ``--help`` lists each command with its whole first sentence, wrapped, not cut at
    the terminal's width with "..." as click's plain help does."""

    def format_commands(self, ctx, formatter) -> None:
        rows = []
        for name in self.list_commands(ctx):
            command = self.get_command(ctx, name)
            if command is not None and not command.hidden:
                rows.append((name, command.get_short_help_str(limit=10_000)))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


def group(**options) -> typer.Typer:
    """A typer app for a group of commands: plain help (click's, not rich's, which alone costs a
    command's start-up 0.15 CPU-s), each command's first sentence in full. Plugins' groups use it too."""
    return typer.Typer(cls=CommandGroup, rich_markup_mode=None, no_args_is_help=True, **options)


app = group(name="hexplan", help="Real-time strategic planning in hexagonal predator-prey arenas.", add_completion=False)
import_app = group(help="Import arenas from other tools' formats.")
export_app = group(help="Export arenas to other tools' formats.")
bench_app = group(help="Benchmarks: print timings (never asserted by the tests).")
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
