"""``hexplan fit predator LOG...``: the predator's parameters estimated from recorded tracks."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from hexplan.cli.app import app, stderr
from hexplan.cli.options import KEY_VALUE, split_commas

fit_app = typer.Typer(help="Fit models to recorded episodes (docs/fitting.md).", no_args_is_help=True)
app.add_typer(fit_app, name="fit")


def _floats(values: list[str], flag: str) -> list[float]:
    from hexplan.errors import InputError

    out = []
    for v in split_commas(values):
        try:
            out.append(float(v))
        except ValueError:
            raise InputError(f"{flag}: expected numbers, got {v!r}") from None
    return out


@fit_app.command("predator")
def fit_predator_command(
    logs: list[Path] = typer.Argument(..., help="Track files: hexplan logs (.jsonl), the lab's experiment files (.json) or CSV.",
                                      show_default=False),
    arena: Path = typer.Option(..., "--arena", metavar="FILE", help="The arena the tracks were recorded in (YAML)."),
    sets: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override an arena parameter (repeatable)."),
    prey_view: bool = typer.Option(False, "--prey-view", help="Fit from what the prey saw only (the predator when in its sight), not the full track."),
    kind: str = typer.Option("auto", "--format", help="Track format: auto, log, lab or csv."),
    step_s: Optional[float] = typer.Option(None, "--step-s", help="Seconds per prey step for timed tracks (default: one cell at the prey's speed)."),
    particles: int = typer.Option(256, "--particles", min=8, help="Particles of the likelihood's filter (its noise falls as 1/sqrt)."),
    bootstrap: int = typer.Option(200, "--bootstrap", min=0, help="Bootstrap resamples of the episodes for the intervals."),
    speeds: list[str] = typer.Option([], "--speeds", help="The first stage's speeds (comma list; default 0.2,...,2.0)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the likelihood's streams and of the bootstrap."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Write the fitted model: block (YAML) here."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout instead of the text summary."),
    quiet: bool = typer.Option(False, "--quiet", "-q", "--no-progress", help="No progress lines."),
) -> None:
    """Estimate the reactive predator's speeds, randomness, destination rule and targeting from tracks, with intervals."""
    from hexplan.arena import load_arena, parse_overrides
    from hexplan.assemble import make_problem
    from hexplan.fitting import TrackWorld, fit_predator, read_tracks
    from hexplan.fitting.fit import COARSE_SPEEDS
    from hexplan.io import open_for_writing

    loaded = load_arena(arena, parse_overrides(sets))
    problem = make_problem(loaded, side="world")
    tracks = read_tracks(logs, TrackWorld.of(problem), kind, step_s)  # every file checked before any work
    coarse = _floats(speeds, "--speeds") or list(COARSE_SPEEDS)
    last = [0.0]

    def progress(done: int, total: int) -> None:
        import time

        now = time.monotonic()
        if not quiet and (now - last[0] > 5 or done == total):
            last[0] = now
            stderr.print(f"fit: {done}/{total} grid points", markup=False, highlight=False)

    result = fit_predator(loaded, problem, tracks, full=not prey_view, particles=particles, bootstrap=bootstrap, seed=seed,
                          coarse_speeds=coarse, on_point=progress)
    text = result.to_yaml([str(p) for p in logs])
    if out is not None:
        with open_for_writing(out) as f:
            f.write(text)
    if as_json:
        typer.echo(json.dumps({**result.to_dict(), "arena": loaded.name, "out": str(out) if out else None}))
        return
    e = result.estimates
    lines = [f"arena {loaded.name}: {result.episodes} episodes, {result.transitions} transitions "
             f"({'full tracks' if result.full else 'what the prey saw'}), {result.particles} particles, {result.seconds:.1f} s"]
    for k in ("exploration_speed", "pursuit_speed", "randomness"):
        v = e[k]
        lines.append(f"  {k:<18} {v.value:<6} 95% interval [{v.low}, {v.high}]   (grid {v.grid[0]}..{v.grid[-1]})")
    for k in ("destinations", "targeting"):
        lines.append(f"  {k:<18} {e[k].value}")
    lines.append("  rules' log-likelihood: " + ", ".join(f"{k} {v:.1f}" for k, v in sorted(result.rules.items(), key=lambda kv: -kv[1])))
    if result.unexplained:
        lines.append(f"  {result.unexplained} transitions no particle explained at the estimate (each scored log(0.5/particles))")
    lines += [f"  note: {n}" for n in result.notes]
    if out is not None:
        lines.append(f"model written to {out} (use it with extends or copy its model: block)")
    typer.echo("\n".join(lines))
