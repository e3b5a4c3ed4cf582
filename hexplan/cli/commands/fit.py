"""``hexplan fit predator LOG...``: the predator's parameters estimated from recorded tracks."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from hexplan.cli.groups import app, bench_app, group, stderr
from hexplan.cli.options import KEY_VALUE, split_commas

fit_app = group(help="Fit models to recorded episodes (docs/fitting.md).")
app.add_typer(fit_app, name="fit")


def _floats(values: list[str], flag: str) -> list[float]:
    from hexplan.errors import InputError

    out = []
    for v in values:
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
    speeds: list[str] = typer.Option([], "--speeds", callback=split_commas, help="The first stage's speeds (comma list; default 0.2,...,2.0)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the likelihood's streams and of the bootstrap."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Write the fitted model: block (YAML) here."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout instead of the text summary."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress lines."),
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


@bench_app.command("fit")
def bench_fit_command(
    arena: Path = typer.Argument(..., help="Arena file (YAML) whose predator generates the tracks."),
    sets: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override an arena parameter (repeatable): the truth to recover."),
    episodes: list[str] = typer.Option(["20,100"], "--episodes", "-n", callback=split_commas, help="Episodes per data set (comma list: one table row each)."),
    repetitions: int = typer.Option(10, "--repetitions", min=1, help="Data sets (fits) per row, on disjoint seeds."),
    seed: int = typer.Option(0, "--seed", min=0, help="First seed: fit r of a row plays seed + r."),
    planner: str = typer.Option("shortest-path", "--planner", "-p", help="The prey's planner while generating tracks."),
    particles: int = typer.Option(256, "--particles", min=8, help="Particles of the likelihood's filter."),
    bootstrap: int = typer.Option(200, "--bootstrap", min=1, help="Bootstrap resamples per fit."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="JSON lines, one per fit, appended as each ends; a rerun skips fits already there."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout instead of the table."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress lines."),
) -> None:
    """Recovery of the predator's parameters: bias, interval coverage and rule identification over repeated fits."""
    import dataclasses

    from hexplan.arena import parse_overrides
    from hexplan.errors import InputError
    from hexplan.fitting.recovery import Repetition, recovery, summarise
    from hexplan.io import read_regular_file

    sizes = []
    for v in episodes:
        try:
            sizes.append(int(v))
        except ValueError:
            raise InputError(f"--episodes: expected whole numbers, got {v!r}") from None
    overrides = parse_overrides(sets)
    done: dict[tuple[int, int], Repetition] = {}
    if out is not None and out.exists():
        for n, line in enumerate(read_regular_file(out, 64 << 20, "results file").decode().splitlines(), 1):
            try:
                d = json.loads(line)
                rep = Repetition(int(d["episodes"]), int(d["seed"]), d["truth"], {k: tuple(v) for k, v in d["estimates"].items()},
                                 float(d["seconds"]))
            except (ValueError, KeyError, TypeError):
                raise InputError(f"{out}:{n}: not a fit record of hexplan bench fit") from None
            done[(rep.episodes, rep.seed)] = rep
    rows = []
    for size in sizes:
        reps = [done[(size, seed + r)] for r in range(repetitions) if (size, seed + r) in done]
        todo = [r for r in range(repetitions) if (size, seed + r) not in done]
        for r in todo:
            def keep(rep: Repetition) -> None:
                reps.append(rep)
                if out is not None:
                    with open(out, "a", encoding="utf-8") as f:
                        f.write(json.dumps(dataclasses.asdict(rep)) + "\n")
                        f.flush()
                if not quiet:
                    stderr.print(f"bench fit: {size} episodes, seed {rep.seed}: {rep.seconds:.0f} s", markup=False, highlight=False)
            recovery(arena, overrides, episodes=size, repetitions=1, seed=seed + r, planner=planner, particles=particles,
                     bootstrap=bootstrap, on_fit=keep)
        rows.append(summarise(reps))
    if as_json:
        typer.echo(json.dumps({"arena": str(arena), "overrides": [list(o) for o in overrides], "rows": rows}))
        return
    lines = ["| episodes | fits | parameter | truth | mean | bias | sd | 95% coverage / identified |", "|---:|---:|---|---|---:|---:|---:|---:|"]
    for row in rows:
        for k in ("exploration_speed", "pursuit_speed", "randomness"):
            v = row[k]
            lines.append(f"| {row['episodes']} | {row['fits']} | {k} | {v['truth']} | {v['mean']:.3f} | {v['bias']:+.3f} | {v['sd']:.3f} | {v['coverage']:.2f} |")
        for k in ("destinations", "targeting"):
            v = row[k]
            lines.append(f"| {row['episodes']} | {row['fits']} | {k} | {v['truth']} | | | | {v['identified']:.2f} |")
    typer.echo("\n".join(lines))


@bench_app.command("mismatch")
def bench_mismatch_command(
    arena: Path = typer.Argument(..., help="Arena file (YAML): its predator is the world's; each variant gets the model wrong one way."),
    planners: list[str] = typer.Option(["tlppo,pomcp,shortest-path"], "--planner", "-p", callback=split_commas, help="Planners (comma list)."),
    budgets: list[str] = typer.Option(["100"], "--budget", "-b", callback=split_commas, help="Budgets (comma list, as sweep's)."),
    episodes: int = typer.Option(100, "--episodes", "-n", min=1, help="Episodes per planner × budget × model error (common seeds)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Sweep seed."),
    sets: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override an arena parameter for the world and the model (repeatable)."),
    workers: Optional[int] = typer.Option(None, "--workers", "-w", help="Worker processes (default: one per core; 0: in this process)."),
    out: Path = typer.Option(..., "--out", "-o", help="Results file (JSON lines, a sweep's); rerunning resumes."),
    markdown_out: Optional[Path] = typer.Option(None, "--markdown", help="Also write the table as Markdown here."),
    plot: Optional[Path] = typer.Option(None, "--plot", help="A figure (PNG) of each error's survival difference."),
    as_json: bool = typer.Option(False, "--json", help="The table as one JSON object on stdout."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress lines."),
) -> None:
    """Survival when the planners' model of the predator is wrong (speed, randomness, destinations, targeting, spawn), paired with the true model."""
    from hexplan.fitting.mismatch import markdown, mismatch_spec, mismatch_table
    from hexplan.io import open_for_writing
    from hexplan.sweep import SweepError, make_executor, parse_budgets, parse_sets, read_results, run_sweep

    if not arena.is_file():
        raise SweepError(f"arena file not found: {arena}")
    base = parse_sets(sets)
    spec = mismatch_spec(arena, planners, parse_budgets(",".join(budgets)), episodes, seed, base)
    executor = make_executor("local", {"workers": workers}, None)
    done = [0]

    def advance(records: list) -> None:
        done[0] += len(records)
        if not quiet:
            stderr.print(f"bench mismatch: {done[0]} episodes", markup=False, highlight=False)

    try:
        run_sweep(spec, executor, out, on_chunk=advance)
    except KeyboardInterrupt:
        stderr.print(f"interrupted: the episodes so far are in {out}; rerun the same command to resume", markup=False, highlight=False)
        raise typer.Exit(130) from None
    finally:
        executor.close()
    _, _, records = read_results(out)
    rows = mismatch_table(records)
    text = markdown(rows)
    if markdown_out is not None:
        with open_for_writing(markdown_out) as f:
            f.write(text + "\n")
    if plot is not None:
        _plot_mismatch(rows, plot, arena.stem)
    typer.echo(json.dumps({"arena": str(arena), "rows": rows}) if as_json else text)


@bench_app.command("adaptation")
def bench_adaptation_command(
    arena: Path = typer.Argument(..., help="Arena file (YAML): its predator (with --set) is the world's.", show_default=False),
    wrong_speed: Optional[float] = typer.Option(None, "--wrong-speed", help="The fixed model's speed (model.predator.speed), which the world's predator does not have; without it the model is right and the table is what adaptation costs."),
    planner: str = typer.Option("tlppo", "--planner", "-p", metavar="NAME", help="Planner name."),
    budget: int = typer.Option(100, "--budget", "-b", min=1, max=10_000_000, help="Branches per decision."),
    episodes: int = typer.Option(200, "--episodes", "-n", min=1, max=1_000_000, help="Episodes per condition (the same seeds in each)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Run seed: episode i of every condition is seeded from (seed, i)."),
    sets: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="Override an arena or plugin parameter (repeatable), e.g. predator.speed=0.6."),
    conditions: list[str] = typer.Option([], "--conditions", callback=split_commas,
                                         help="Conditions to play (comma list of wrong, adaptive, true; default all three, or adaptive,true without --wrong-speed)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Records file (JSON lines, one per episode, flushed as they go); a condition it holds whole is not played again."),
    markdown_out: Optional[Path] = typer.Option(None, "--markdown", help="Also write the tables as Markdown here."),
    as_json: bool = typer.Option(False, "--json", help="The tables as one JSON object on stdout."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress lines."),
) -> None:
    """Survival under a wrong fixed model of the predator's speed, under the adaptive belief and under the true model, paired by seed."""
    import math

    from hexplan.arena import parse_overrides
    from hexplan.errors import InputError
    from hexplan.fitting.adaptation import CONDITIONS, markdown, play_condition, read_records, table
    from hexplan.io import open_for_writing

    unknown = [c for c in conditions if c not in CONDITIONS]
    if unknown:
        raise InputError(f"--conditions: unknown {', '.join(map(repr, unknown))}; the conditions are {', '.join(CONDITIONS)}")
    if wrong_speed is not None and (not math.isfinite(wrong_speed) or wrong_speed <= 0):
        raise InputError(f"--wrong-speed must be a positive number of cells per prey step, got {wrong_speed}")
    if wrong_speed is None and "wrong" in conditions:
        raise InputError("--conditions: 'wrong' needs --wrong-speed")
    conditions = conditions or (list(CONDITIONS) if wrong_speed is not None else ["adaptive", "true"])
    if not arena.is_file():
        raise InputError(f"arena file not found: {arena}")
    overrides = parse_overrides(sets)
    # what every record of the file must have been measured with: a file of another measurement is refused
    measured = {"arena": str(arena), "planner": planner, "budget": budget, "seed": seed, "wrong_speed": wrong_speed, "sets": list(sets)}
    records = read_records(out) if out is not None and out.exists() else []
    other = next((n for n, r in enumerate(records, 1) if r.get("measured") != measured), None)
    if other is not None:
        raise InputError(f"{out}: record {other} was measured with {records[other - 1].get('measured')}, not {measured}: "
                         "use another --out file")
    for condition in conditions:
        held = {int(r["episode"]) for r in records if r["condition"] == condition}
        if held >= set(range(episodes)):
            continue
        if not quiet:
            stderr.print(f"bench adaptation: {condition}, {episodes} episodes", markup=False, highlight=False)
        sink = open(out, "a", encoding="utf-8") if out is not None else None

        def keep(row: dict) -> None:
            row = {**row, "measured": measured}
            records.append(row)
            if sink is not None:
                sink.write(json.dumps(row) + "\n")
                sink.flush()

        try:
            play_condition(arena, condition, planner, budget, episodes, seed, wrong_speed, overrides, on_episode=keep)
        finally:
            if sink is not None:
                sink.close()
    wanted = [r for r in records if r["condition"] in conditions and int(r["episode"]) < episodes]
    result = table(wanted, model_right=wrong_speed is None)
    text = markdown(result)
    if markdown_out is not None:
        with open_for_writing(markdown_out) as f:
            f.write(text + "\n")
    typer.echo(json.dumps({"arena": str(arena), "planner": planner, "budget": budget, "wrong_speed": wrong_speed,
                           "sets": sets, **result}) if as_json else text)


def _plot_mismatch(rows: list, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    errors = list(dict.fromkeys(r["error"] for r in rows))
    groups = list(dict.fromkeys((r["planner"], r["budget"]) for r in rows))
    fig, ax = plt.subplots(figsize=(1.2 + 1.1 * len(errors), 4.2), constrained_layout=True)
    width = 0.8 / max(1, len(groups))
    for g, (planner, budget) in enumerate(groups):
        mine = {r["error"]: r for r in rows if (r["planner"], r["budget"]) == (planner, budget)}
        xs = [i + g * width for i, e in enumerate(errors) if e in mine]
        ys = [mine[e]["difference"] for e in errors if e in mine]
        bars = ax.bar(xs, ys, width, label=f"{planner} ({budget})")
        for bar, e in zip(bars, [e for e in errors if e in mine]):
            if mine[e]["p_holm"] < 0.05:
                ax.annotate("*", (bar.get_x() + bar.get_width() / 2, bar.get_height()), ha="center",
                            va="bottom" if bar.get_height() >= 0 else "top")
    ax.axhline(0, color="black", lw=0.8)
    ax.set_xticks([i + width * (len(groups) - 1) / 2 for i in range(len(errors))], errors, rotation=20, ha="right")
    ax.set_ylabel("survival difference against the true model")
    ax.set_title(f"{title}: what a wrong model costs (* Holm-adjusted McNemar p < 0.05)")
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=120)
    plt.close(fig)
