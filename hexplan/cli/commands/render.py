"""``hexplan render LOG --out FILE``: draw an episode of a ``hexplan run --log`` file (.png or .gif).

The drawing is :mod:`hexplan.render` (callable from Python); this module parses and prints.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from hexplan.cli.groups import app, stderr


@app.command("render")
def render_command(
    log: Path = typer.Argument(..., help="Episode log written by `hexplan run --log`.", show_default=False),
    out: Path = typer.Option(..., "--out", "-o", help="Output file: .png (the last frame) or .gif (a replay)."),
    episode: Optional[int] = typer.Option(None, "--episode", "-e", help="Episode index to draw (default: the first in the log)."),
    fps: float = typer.Option(6.0, "--fps", min=0.1, help="Frames per second of a .gif."),
    dpi: int = typer.Option(100, "--dpi", min=20, max=600, help="Resolution."),
) -> None:
    """Draw an episode from a log: arena, LPPO cells, both trajectories and the predator belief as a heat map."""
    from hexplan.render import render

    frames = render(log, out, episode, fps, dpi)
    stderr.print(f"wrote {out} ({frames} frame{'s' if frames != 1 else ''})")
