"""``hexplan score TRAJ... -p PLANNER``: how well planners explain recorded trajectories, move by move."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Optional

import typer

from hexplan.cli.groups import app, bench_app, stderr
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
    """Every planner × budget of ``-p`` and ``-b`` (comma lists, budgets as ``sweep``'s); a ``-p`` item
    ``planner@budget`` brings its own budget instead (``-p shortest-path@1``: a planner without one)."""
    from hexplan.errors import InputError
    from hexplan.sweep import parse_budgets

    if not planners or any(not p or p.startswith("@") for p in planners):
        raise InputError("--planner: an empty planner name")
    crossed = [(p, b) for p in dict.fromkeys(p for p in planners if "@" not in p) for b in dict.fromkeys(parse_budgets(",".join(budgets)))]
    return list(dict.fromkeys(crossed + parse_candidates([p for p in planners if "@" in p])))


TRAJECTORIES_HELP = "Trajectory files: hexplan logs (.jsonl), the lab's experiment files (.json) or CSV (docs/fitting.md)."
ARENA_HELP = "The arena the trajectories were recorded in (YAML; default: the one a hexplan log's header names)."


@app.command("score")
def score_command(
    trajectories: list[Path] = typer.Argument(..., help=TRAJECTORIES_HELP, show_default=False),
    planners: list[str] = typer.Option(..., "--planner", "-p", callback=split_commas, help="Planner(s) to score under (comma list or repeated); planner@budget for one budget of its own."),
    budgets: list[str] = typer.Option(["100"], "--budget", "-b", callback=split_commas, help="Budget(s) per decision (comma list, as sweep's: 100, 20ms, 1000/20ms)."),
    arena: Optional[Path] = typer.Option(None, "--arena", metavar="FILE", help=ARENA_HELP),
    sets: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override an arena or plugin parameter (repeatable)."),
    repeats: int = typer.Option(20, "--repeats", min=1, max=10_000, help="Decisions per step, each on its own stream (K)."),
    alpha: float = typer.Option(0.1, "--alpha", help="Add-alpha pseudo-count per legal move (> 0): no move has probability 0."),
    belief: str = typer.Option("particle", "--filter", "-f", help="Belief filter name (as run's)."),
    kind: str = typer.Option("auto", "--format", help="Trajectory format: auto, log, lab or csv."),
    step_s: Optional[float] = typer.Option(None, "--step-s", help="Seconds per prey step for timed tracks (default: one cell at the prey's speed)."),
    bootstrap: int = typer.Option(1000, "--bootstrap", min=1, max=100_000, help="Bootstrap resamples of the episodes for the intervals."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the belief's and the decisions' streams and of the bootstrap."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout (with every step's distribution) instead of the table."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Also write that JSON object here (once everything is scored)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress lines."),
) -> None:
    """Log-likelihood of a trajectory's moves under planners: each step's move distribution from K decisions on the prey's own belief."""
    import time

    from hexplan.scoring import compare, markdown_table, score_tracks
    from hexplan.scoring.score import check_alpha

    check_alpha(alpha, "--alpha")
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


def parse_candidates(items: list[str]) -> list[tuple[str, Any]]:
    """``planner@budget`` items (budget as sweep's: 100, 20ms, 1000/20ms)."""
    from hexplan.errors import InputError
    from hexplan.sweep import parse_budgets

    out = []
    for item in items:
        planner, sep, budget = item.partition("@")
        if not sep or not planner or not budget:
            raise InputError(f"expected planner@budget (e.g. tlppo@100), got {item!r}")
        out.append((planner, parse_budgets(budget)[0]))
    return list(dict.fromkeys(out))


@bench_app.command("recovery")
def bench_recovery_command(
    logs: list[Path] = typer.Argument(..., help="hexplan logs, one per generator (its planner and budget read from the header).", show_default=False),
    candidates: list[str] = typer.Option([], "--candidates", "-c", callback=split_commas, help="planner@budget to score under (comma list; default: the logs' generators)."),
    arena: Optional[Path] = typer.Option(None, "--arena", metavar="FILE", help=ARENA_HELP),
    sets: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override an arena or plugin parameter (repeatable)."),
    episodes: list[str] = typer.Option([], "--episodes", "-n", callback=split_commas, help="Episodes per data set (comma list: rows per size over disjoint consecutive blocks; default all; the first max(sizes) of each log are scored)."),
    repeats: int = typer.Option(20, "--repeats", min=1, max=10_000, help="Decisions per step, each on its own stream (K)."),
    alpha: float = typer.Option(0.1, "--alpha", help="Add-alpha pseudo-count per legal move (> 0)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the scoring's streams."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout instead of the table."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress lines."),
) -> None:
    """Model recovery: each log scored under every candidate; how often its own generator explains it best (per episode, pooled)."""
    from hexplan.errors import InputError
    from hexplan.scoring.recovery import generator_of, markdown, recovery_table, score_generators
    from hexplan.scoring.score import check_alpha

    check_alpha(alpha, "--alpha")
    generators = [generator_of(str(p)) for p in logs]
    if len(set(generators)) != len(generators):
        raise InputError(f"two logs of the same generator: {', '.join(generators)}")
    pairs = parse_candidates(candidates) if candidates else parse_candidates(generators)
    sizes = []
    for v in episodes:
        if not v.isdigit() or int(v) < 1:
            raise InputError(f"--episodes: expected positive whole numbers, got {v!r}")
        sizes.append(int(v))
    data = [load_tracks([p], arena, sets, "log", None) for p in logs]  # every file checked before any work
    if sizes:
        short = [f"{p} ({len(t)})" for p, (_, t) in zip(logs, data) if len(t) < max(sizes)]
        if short:
            raise InputError(f"--episodes {max(sizes)}: fewer episodes in {', '.join(short)}")
        data = [(loaded, tracks[: max(sizes)]) for loaded, tracks in data]

    def said(generator: str, result: Any) -> None:
        if not quiet:
            stderr.print(f"bench recovery: {generator} under {result.label}: {result.steps} steps, {result.cpu_s:.1f} CPU-s",
                         markup=False, highlight=False)

    rows = score_generators([(g, loaded, tracks) for g, (loaded, tracks) in zip(generators, data)], pairs, repeats=repeats,
                            alpha=alpha, seed=seed, on_score=said)
    table = recovery_table(rows, sorted(set(sizes)) or None)
    if as_json:
        typer.echo(json.dumps({"logs": [str(p) for p in logs], "repeats": repeats, "alpha": alpha, "seed": seed, "rows": table}))
        return
    typer.echo(markdown(table))


@app.command("behaviour")
def behaviour_command(
    trajectories: list[Path] = typer.Argument(..., help=TRAJECTORIES_HELP + " Each file is one set, a column of the table.", show_default=False),
    arena: Optional[Path] = typer.Option(None, "--arena", metavar="FILE", help=ARENA_HELP),
    sets: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override an arena or plugin parameter (repeatable)."),
    kind: str = typer.Option("auto", "--format", help="Trajectory format: auto, log, lab or csv."),
    step_s: Optional[float] = typer.Option(None, "--step-s", help="Seconds per prey step for timed tracks (default: one cell at the prey's speed)."),
    planner: Optional[str] = typer.Option(None, "--planner", "-p", help="Also the moves that depart from this planner's most likely move."),
    budget: str = typer.Option("100", "--budget", "-b", help="The planner's budget (as sweep's)."),
    repeats: int = typer.Option(20, "--repeats", min=1, max=10_000, help="Decisions per step of the planner (K)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the planner's streams."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="The departure map (PNG), a panel per set; needs --planner."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout instead of the table."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress lines."),
) -> None:
    """Behaviour of sets of trajectories side by side: survival, steps, detour, time in view, sighting distance, waits, LPPO visits, departures."""
    from hexplan.assemble import make_problem
    from hexplan.errors import InputError
    from hexplan.fitting import TrackWorld, read_tracks
    from hexplan.scoring.behaviour import behaviour_of_sets, departures, plot_departures
    from hexplan.sweep import parse_budgets

    if plot is not None and planner is None:
        raise InputError("--plot draws departures from a planner's moves: give --planner")
    the_budget = parse_budgets(budget)[0]
    loaded, _ = load_tracks(trajectories[:1], arena, sets, kind, step_s)
    world = make_problem(loaded).world
    track_world = TrackWorld.of(make_problem(loaded, side="world"))
    groups = [(str(p), read_tracks([p], track_world, kind, step_s)) for p in trajectories]  # all read before any work

    def said(name: str, result: Any) -> None:
        if not quiet:
            stderr.print(f"behaviour: {name} under {result.label}: {result.cpu_s:.1f} CPU-s", markup=False, highlight=False)

    summaries, panels = behaviour_of_sets(loaded, world, groups, planner, the_budget, repeats=repeats, seed=seed, on_score=said)
    listed = [departures(result) for _, result in panels]
    if plot is not None:
        plot_departures(world, panels, plot, f"{loaded.name}: departures from {planner}'s most likely move")
    if as_json:
        typer.echo(json.dumps({"arena": loaded.name, "sets": [s.to_dict() for s in summaries],
                               "departures": listed if planner is not None else None}))
        return
    typer.echo(behaviour_table(summaries) + (f"\nmap written to {plot}" if plot is not None else ""))


def behaviour_table(summaries: list) -> str:
    """The measures as a Markdown table, a column per set."""
    def num(x: Any, fmt: str = "{:.2f}") -> str:
        return "n/a" if x is None else fmt.format(x)

    rows: list[tuple[str, list[str]]] = []
    for s in summaries:
        d = s.to_dict()
        lo, hi = d["survival_interval"]
        cells = ", ".join(f"{c} ({n})" for c, n in s.wait_cells) or "none"
        values = [
            f"{s.survived}/{s.known} = {num(s.survival)} [{num(lo)}, {num(hi)}]" if s.known else "unknown",
            num(s.steps_mean, "{:.1f}"), num(s.detour_mean), num(s.seen_mean),
            f"{num(s.sighting_hops_median, '{:.0f}')} / {num(s.sighting_hops_mean, '{:.1f}')} ({s.sightings})",
            f"{num(s.waits_per_step)} (longest {s.longest_wait})", cells, num(s.lppo_steps_per_step), num(s.lppos_mean, "{:.1f}"),
        ]
        if s.departures is not None:
            dep = s.departures
            values.append(f"{dep['departures']}/{dep['steps']} = {num(dep['share'])} ({dep['planner']})")
        rows.append((s.name, values))
    labels = ["survival (95% Wilson)", "steps (mean)", "detour: hops / shortest", "share of steps in view",
              "hops to the predator at sightings: median / mean (n)", "waits per step", "most waited-in cells (waits)",
              "share of steps on an LPPO", "distinct LPPOs visited (mean)"]
    if any(s.departures is not None for s in summaries):
        labels.append("moves departing from the planner's most likely")
    lines = ["| measure | " + " | ".join(name for name, _ in rows) + " |", "|---|" + "---|" * len(rows)]
    for i, label in enumerate(labels):
        lines.append(f"| {label} | " + " | ".join(v[i] if i < len(v) else "" for _, v in rows) + " |")
    return "\n".join(lines)
