"""``hexplan view LOG --out replay.html``: an interactive replay of an episode log, as one HTML file."""

from __future__ import annotations

from pathlib import Path

import typer

from hexplan.cli.groups import app, say, stderr
from hexplan.cli.options import split_commas


@app.command("view")
def view_command(
    log: Path = typer.Argument(..., help="Episode log written by `hexplan run --log`.", show_default=False),
    out: Path = typer.Option(..., "--out", "-o", help="The HTML file to write (self-contained: it fetches nothing)."),
    episodes: list[str] = typer.Option([], "--episode", "-e", callback=split_commas,
                                       help="Only these episodes (repeat, or a comma list; default: every episode of the log)."),
) -> None:
    """Write an interactive replay of a log: arena, tracks, belief heat map and the planner's options at every step."""
    from hexplan.errors import ConfigError, Issue
    from hexplan.view import write_replay

    bad = [e for e in episodes if not e.strip().isdigit()]
    if bad:
        raise ConfigError([Issue("--episode", 0, 0, "", f"expected episode indices (whole numbers), got {', '.join(map(repr, bad))}")])
    page = write_replay(log, out, [int(e) for e in episodes] or None)
    for note in page.notes:
        say("note", note)
    steps = sum(len(e["steps"]) for e in page.episodes.values())
    count = len(page.episodes)
    stderr.print(f"wrote {out} ({count} episode{'s' if count != 1 else ''}, {steps} steps, {out.stat().st_size / 1024:.0f} KB)",
                 soft_wrap=True)
