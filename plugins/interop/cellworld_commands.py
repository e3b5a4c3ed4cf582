"""The cellworld plugin's commands (entry-point group ``hexplan.commands``): ``hexplan import cellworld``
and ``hexplan export cellworld``. Light on purpose: it loads at every start-up (see
:mod:`hexplan.plugins`); the conversions themselves are :mod:`hexplan_plugins.interop.cellworld`."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

from hexplan import hookimpl


@hookimpl
def register_commands(cli):
    import typer

    from hexplan.cli.options import KEY_VALUE, merge_old, old_spelling

    @cli.importers.command("cellworld")
    def import_cellworld(
        folder: Path = typer.Argument(..., help="A cellworld_data checkout (for example ../shared/reference/cellworld_data)."),
        world: Optional[str] = typer.Option(None, "--world", help="World name, such as 21_05 (the paper's experiments). [required]", show_default=False),
        world_old: Optional[str] = old_spelling("-w", "--world"),
        output: Optional[Path] = typer.Option(None, "--out", "-o", "--output", help="Arena file to write (default: stdout)."),
    ) -> None:
        """Import a cellworld world as an arena file carrying the lab's rules."""
        from hexplan.cli.groups import say
        from hexplan.io import open_for_writing
        from hexplan_plugins.interop.cellworld import CellworldError, imported_world

        world = merge_old(world, world_old, "-w", "--world")
        if world is None:
            raise typer.BadParameter("missing: the name of the world to import, such as 21_05", param_hint="'--world'")
        text, warnings = imported_world(folder, world)
        for message in warnings:
            say("warning", message)
        if output is None:
            typer.echo(text, nl=False)
            return
        try:
            output.parent.mkdir(parents=True, exist_ok=True)
            with open_for_writing(output) as f:
                f.write(text)
        except OSError as exc:
            raise CellworldError(f"{output}: cannot write: {exc.strerror or exc}") from None
        typer.echo(f"wrote {output}", err=True)

    @cli.exporters.command("cellworld")
    def export_cellworld(
        arena: Path = typer.Argument(..., help="Arena file."),
        out: Path = typer.Option(..., "--out", "-o", help="Folder to write (the cellworld_data layout)."),
        name: str = typer.Option(None, "--name", help="World name in the file names (default: from the arena's name)."),
        set_: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override an arena key: key.path=value (repeatable)."),
    ) -> None:
        """Export an arena and its precomputed world in the lab's formats and file names."""
        from hexplan.world import build_world  # numba: only when a world is built, not at start-up

        from hexplan.arena import load_arena, parse_overrides  # on use: registering the command stays light
        from hexplan_plugins.interop.cellworld import CellworldError, check_world_name, default_world_name, export_world

        loaded = load_arena(arena, parse_overrides(set_))
        world = build_world(loaded)
        world_name = check_world_name(name, "--name") if name is not None else default_world_name(loaded.name)
        try:
            written = export_world(world, out, world_name)
        except OSError as exc:
            raise CellworldError(f"{out}: cannot write: {exc.strerror or exc}") from None
        for path in written:
            typer.echo(str(path))
