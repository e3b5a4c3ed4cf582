"""``hexplan score TRAJ... -p PLANNER``: how well planners explain recorded trajectories, move by move."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Optional

import typer

from hexplan.cli.app import app, stderr
from hexplan.cli.options import KEY_VALUE, split_commas


def load_tracks(trajectories: list[Path], arena: Optional[Path], sets: list[str], kind: str, step_s: Optional[float]) -> tuple[Any, list]:
    """The arena (``--arena``, or the one the first hexplan log names) and every track of ``trajectories``,
    all checked before any work."""
    from hexplan.arena import load_arena, parse_overrides
    from hexplan.assemble import make_problem
    from hexplan.fitting import TrackWorld, read_tracks
    from hexplan.scoring.score import logged_arena

    overrides = parse_overrides(sets)
    if arena is None:
        source, logged = logged_arena(str(trajectories[0]))
        loaded = load_arena(source, logged + overrides)
    else:
        loaded = load_arena(arena, overrides)
    tracks = read_tracks(trajectories, TrackWorld.of(make_problem(loaded, side="world")), kind, step_s)
    return loaded, tracks


def scorers(planners: list[str], budgets: list[str]) -> list[tuple[str, Any]]:
    """Every planner × budget of ``-p`` and ``-b`` (comma lists, budgets as ``sweep``'s)."""
    from hexplan.errors import InputError
    from hexplan.sweep import parse_budgets

    names = [p for p in planners if p]
    if len(names) != len(planners) or not names:
        raise InputError("--planner: an empty planner name")
    return [(p, b) for p in dict.fromkeys(names) for b in dict.fromkeys(parse_budgets(",".join(budgets)))]


TRAJECTORIES_HELP = "Trajectory files: hexplan logs (.jsonl), the lab's experiment files (.json) or CSV (docs/fitting.md)."
ARENA_HELP = "The arena the trajectories were recorded in (YAML; default: the one a hexplan log's header names)."


@app.command("score")
def score_command(
    trajectories: list[Path] = typer.Argument(..., help=TRAJECTORIES_HELP, show_default=False),
    planners: list[str] = typer.Option(..., "--planner", "-p", callback=split_commas, help="Planner(s) to score under (comma list or repeated)."),
    budgets: list[str] = typer.Option(["100"], "--budget", "-b", callback=split_commas, help="Budget(s) per decision (comma list, as sweep's: 100, 20ms, 1000/20ms)."),
    arena: Optional[Path] = typer.Option(None, "--arena", metavar="FILE", help=ARENA_HELP),
    sets: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override an arena or plugin parameter (repeatable)."),
    repeats: int = typer.Option(20, "--repeats", min=1, max=10_000, help="Decisions per step, each on its own stream (K)."),
    alpha: float = typer.Option(0.1, "--alpha", help="Add-alpha pseudo-count per legal move (> 0): no move has probability 0."),
    belief: str = typer.Option("particle", "--filter", "-f", help="Belief filter name (as run's)."),
    kind: str = typer.Option("auto", "--format", help="Trajectory format: auto, log, lab or csv."),
    step_s: Optional[float] = typer.Option(None, "--step-s", help="Seconds per prey step for timed tracks (default: one cell at the prey's speed)."),
    bootstrap: int = typer.Option(1000, "--bootstrap", min=1, max=1_000_000, help="Bootstrap resamples of the episodes for the intervals."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the belief's and the decisions' streams and of the bootstrap."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout (with every step's distribution) instead of the table."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Also write that JSON object here (once everything is scored)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress lines."),
) -> None:
    """Log-likelihood of a trajectory's moves under planners: each step's move distribution from K decisions on the prey's own belief."""
    import time

    from hexplan.errors import InputError
    from hexplan.scoring import compare, markdown_table, score_tracks

    if not alpha > 0:
        raise InputError(f"--alpha must be > 0, got {alpha}")
    pairs = scorers(planners, budgets)
    loaded, tracks = load_tracks(trajectories, arena, sets, kind, step_s)
    total = sum(len(t) - 1 for t in tracks)
    results = []
    for planner, budget in pairs:
        last = [time.monotonic()]

        def progress(track: int, step: int, planner: str = planner) -> None:
            now = time.monotonic()
            if not quiet and now - last[0] > 5:
                last[0] = now
                stderr.print(f"score {planner}: track {track + 1}/{len(tracks)}, step {step}", markup=False, highlight=False)

        results.append(score_tracks(loaded, tracks, planner, budget, repeats=repeats, alpha=alpha, seed=seed, filter=belief,
                                    bootstrap=bootstrap, on_step=progress))
        if not quiet:
            stderr.print(f"score {results[-1].label}: {results[-1].steps} steps in {results[-1].cpu_s:.1f} CPU-s", markup=False, highlight=False)
    rows = compare(results)
    report = {"arena": loaded.name, "rules": loaded.rules, "trajectories": [str(p) for p in trajectories], "tracks": len(tracks),
              "steps": total, "repeats": repeats, "alpha": alpha, "seed": seed, "filter": belief, "rows": rows,
              "results": [r.to_dict() for r in results]}
    text = json.dumps(report)
    if out is not None:
        from hexplan.io import open_for_writing

        with open_for_writing(out) as f:
            f.write(text + "\n")
    if as_json:
        typer.echo(text)
        return
    skipped = results[0].skipped if results else 0
    lines = [f"arena {loaded.name}: {len(tracks)} trajectories, {rows[0]['steps'] if rows else 0} scored steps"
             f"{f' ({skipped} not legal moves, not scored)' if skipped else ''}; K = {repeats} decisions per step, "
             f"alpha = {alpha:g}, seed {seed}; log-likelihood per step, {results[0].confidence:.0%} bootstrap interval over "
             f"trajectories ({bootstrap} resamples)", markdown_table(rows)]
    if out is not None:
        lines.append(f"every step's distribution written to {out}")
    typer.echo("\n".join(lines))
