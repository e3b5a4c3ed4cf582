"""The typer application, its command groups, and the error boundary that keeps tracebacks away."""

from __future__ import annotations

import sys
from dataclasses import dataclass

import typer
from rich.console import Console

from hexplan.errors import HexplanError

app = typer.Typer(name="hexplan", help="Real-time strategic planning in hexagonal predator-prey arenas.", no_args_is_help=True, add_completion=False)
import_app = typer.Typer(help="Import arenas from other tools' formats.", no_args_is_help=True)
export_app = typer.Typer(help="Export arenas to other tools' formats.", no_args_is_help=True)
bench_app = typer.Typer(help="Benchmarks: print timings (never asserted by the tests).", no_args_is_help=True)
app.add_typer(import_app, name="import")
app.add_typer(bench_app, name="bench")
app.add_typer(export_app, name="export")

stderr = Console(stderr=True)


@dataclass(frozen=True)
class CommandGroups:
    """What ``register_commands(cli)`` receives: the root app and the import/export groups."""

    root: typer.Typer
    importers: typer.Typer
    exporters: typer.Typer


def _load_commands() -> None:
    from hexplan.cli import commands  # noqa: F401  (core commands register themselves on import)
    from hexplan.plugins import add_commands, registry

    add_commands(registry(), CommandGroups(app, import_app, export_app))


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the CLI; user errors print one message per line and exit with their status."""
    try:
        _load_commands()
        app(args=argv, standalone_mode=False)
    except HexplanError as exc:
        for line in str(exc).splitlines():
            stderr.print(f"[red]error:[/red] {line}", markup=True, highlight=False, soft_wrap=True)
        return exc.exit_code
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        stderr.print("aborted")
        return 130
    except KeyboardInterrupt:
        stderr.print("interrupted")
        return 130
    except Exception as exc:  # click's usage errors
        import click

        if isinstance(exc, click.exceptions.ClickException):
            exc.show()
            return exc.exit_code
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())
