"""``hexplan view LOG --out replay.html``: an interactive replay of an episode log, as one HTML file."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from hexplan.cli.app import app, say, stderr


@app.command("view")
def view_command(
    log: Path = typer.Argument(..., help="Episode log written by `hexplan run --log`.", show_default=False),
    out: Path = typer.Option(..., "--out", "-o", help="The HTML file to write (self-contained: it fetches nothing)."),
    episodes: list[int] = typer.Option([], "--episode", "-e", help="Only this episode (repeatable; default: every episode of the log)."),
) -> None:
    """Write an interactive replay of a log: arena, tracks, belief heat map and the planner's options at every step."""
    from hexplan.view import write_replay

    page = write_replay(log, out, episodes or None)
    for note in page.notes:
        say("note", note)
    steps = sum(len(e["steps"]) for e in page.episodes.values())
    count = len(page.episodes)
    stderr.print(f"wrote {out} ({count} episode{'s' if count != 1 else ''}, {steps} steps, {out.stat().st_size / 1024:.0f} KB)",
                 soft_wrap=True)
