"""``hexplan sweep``: episodes over planners × budgets × variants, streamed to a results file, then a summary."""

from __future__ import annotations

import json
import signal
from pathlib import Path
from typing import Any, Optional

import typer

from hexplan.cli.groups import app, plain_console, stderr
from hexplan.cli.options import KEY_VALUE, split_commas
from hexplan.cli.progress import Progress


def summary_table(rows: list[dict[str, Any]], title: str | None = None):
    """The summary rows as a rich table (survival with its 95% Wilson interval, decision times)."""
    from rich.table import Table

    from hexplan.sweep import is_real_time

    clocked = any(is_real_time(r) for r in rows)  # real-time points: which transport, and how many decisions came late
    table = Table(title=title, title_justify="left")
    for name, justify in (("planner", "left"), ("variant", "left"), ("budget", "right"), ("n", "right"),
                          ("survival [95% CI]", "right"), ("capt.", "right"), ("t/o", "right"),
                          ("p50 ms", "right"), ("p99 ms", "right"), ("µs/branch", "right")) + ((("transport", "left"), ("late", "right")) if clocked else ()):
        table.add_column(name, justify=justify, no_wrap=True)
    for r in rows:
        table.add_row(
            r["planner"], r["variant"] or "-", r["budget"], str(r["episodes"]),
            f"{r['survival']:.3f} [{r['ci_low']:.3f}, {r['ci_high']:.3f}]", str(r["capture"]), str(r["timeout"]),
            _ms(r["decision_p50_ms"]), _ms(r["decision_p99_ms"]),
            "-" if r["us_per_branch"] is None else f"{r['us_per_branch']:.2f}",
            *((r["transport"], _late(r)) if clocked else ()),
        )
    return table


def _late(row: dict[str, Any]) -> str:
    from hexplan.sweep import is_real_time

    return f"{row['late']} ({100 * row['late_share']:.1f}%)" if is_real_time(row) else "-"


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """The summary rows as a Markdown table (for docs/reproduce.md and the like); real-time points add
    their transport and late decisions."""
    from hexplan.sweep import is_real_time

    clocked = any(is_real_time(r) for r in rows)
    lines = ["| planner | variant | branches | episodes | survival [95% CI] | captures | timeouts | p50 ms | p99 ms | µs/branch |"
             + (" transport | late decisions |" if clocked else ""),
             "|---|---|---:|---:|---|---:|---:|---:|---:|---:|" + ("---|---:|" if clocked else "")]
    for r in rows:
        us = "-" if r["us_per_branch"] is None else f"{r['us_per_branch']:.2f}"
        lines.append(f"| {r['planner']} | {r['variant'] or '-'} | {r['budget']} | {r['episodes']} | "
                     f"{r['survival']:.3f} [{r['ci_low']:.3f}, {r['ci_high']:.3f}] | {r['capture']} | {r['timeout']} | "
                     f"{_ms(r['decision_p50_ms'])} | {_ms(r['decision_p99_ms'])} | {us} |" + (f" {r['transport']} | {_late(r)} |" if clocked else ""))
    return "\n".join(lines)


def _ms(value: float | None) -> str:
    if value is None:
        return "-"
    return f"{value:.3f}" if value < 10 else f"{value:.1f}"


def print_summary(summary: dict[str, Any], as_json: bool) -> None:
    """The summary on stdout: a table and the crossing/real-time lines, or one JSON object."""
    if as_json:
        typer.echo(json.dumps(summary, indent=1))
        return

    console = plain_console()
    if not console.is_terminal:
        console = plain_console(width=160)  # piped to a file: never squeeze the table into 80 columns
    console.print(summary_table(summary["rows"]))
    for c in summary["curves"]:
        reach, fit = c["reach"], c["fits_deadline"]
        name = c["planner"] + (f" ({c['variant']})" if c["variant"] else "")
        if reach["first"] is None:
            got = f"never reaches {reach['level']:.2f} (best {reach['best_survival']:.3f} at {reach['best_branches']} branches)"
        else:
            sig = f"; whole 95% CI above it from {reach['significant']}" if reach["significant"] else ""
            got = f"reaches {reach['level']:.2f} at {reach['first']} branches (interpolated {reach['interpolated']:.0f}{sig})"
        line = f"{name}: {got}"
        if fit is not None:
            line += f"; fits {summary['deadline_ms']:g} ms in lockstep (p99): {fit['survival']:.3f} at {fit['branches']} branches"
        console.print(line, highlight=False)
    for r in summary.get("real_time", ()):
        name = r["planner"] + (f" ({r['variant']})" if r["variant"] else "")
        console.print(f"{name}: in real time ({r['transport']}, {r['budget']}): {r['survival']:.3f} "
                      f"[{r['ci_low']:.3f}, {r['ci_high']:.3f}], {_late(r)} decisions late", highlight=False)


@app.command("sweep")
def sweep_command(
    arena: Path = typer.Argument(..., help="Arena YAML file (must be readable at the same path by every worker)."),
    planners: list[str] = typer.Option(..., "--planner", "-p", callback=split_commas, help="Planners to sweep: repeat, or a comma list."),
    budgets: list[str] = typer.Option(["5,10,...,1000"], "--budget", "--budgets", "-b", callback=split_commas,
                                      help="Budgets, repeated or a comma list: 100, 20k, 150ms, 1000/150ms, "
                                      "A..B (the 1-2-5 series) or '...' between two counts (5,10,...,200000)."),
    episodes: int = typer.Option(100, "--episodes", "-n", help="Episodes per planner × budget × variant."),
    seed: int = typer.Option(0, "--seed", min=0, help="Sweep seed; every episode's seed derives from it and the episode's key."),
    variants: list[str] = typer.Option([], "--variant", metavar="NAME[:KEY=VALUE,...]", help="NAME or NAME:key=value,key=value (arena overrides); repeat for several."),
    sets: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="key.path=value for the arena or a plugin, applied to every variant."),
    filter_name: str = typer.Option("particle", "--filter", "-f", help="Belief filter plugin (a variant may choose its own with filter=NAME)."),
    transport: str = typer.Option("sim", "--transport", "-t", help="Transport: sim (lockstep), sim-realtime (wall clock, for survival in real time), "
                                  "zenoh... (a variant may choose its own with transport=NAME; options as --set plugins.NAME.KEY=VALUE)."),
    common_seeds: bool = typer.Option(False, "--common-seeds", help="Every variant of a planner and budget plays the same episode seeds "
                                      "(paired comparisons, as an ablation wants); default: seeds of its own per variant."),
    confirm: bool = typer.Option(False, "--confirm", help="Play the confirmation episodes of --seed: a seed stream disjoint from the "
                                 "(tuning) episodes every sweep without --confirm plays, for reporting a setting chosen on those "
                                 "on episodes it was not chosen on. Recorded in the results file (a file of their own)."),
    executor_name: str = typer.Option("local", "--executor", "-x", help="Executor plugin: local (process pool) or dask."),
    workers: Optional[int] = typer.Option(None, "--workers", "-w", help="Worker processes (default: one per core; local 0: in this process)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="dask: address of a running scheduler (e.g. tcp://host:8786)."),
    out: Path = typer.Option(..., "--out", "-o", help="Results file (JSON lines); rerunning with the same file resumes."),
    chunk_size: Optional[int] = typer.Option(None, "--chunk-size", help="Episodes per chunk (default: fewer for larger budgets)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as one JSON object on stdout."),
    quiet: bool = typer.Option(False, "--quiet", "-q", "--no-progress", help="No progress bar on stderr."),
) -> None:
    """Run episodes over planners × budgets × variants; stream them to --out; print survival per point.

    Results are appended and fsynced as chunks finish: Ctrl-C or a crash loses only the chunks in
    flight, and rerunning the same command skips every (planner, budget, variant, episode) already in
    the file. See docs/sweeps.md.
    """
    from hexplan.arena.load import parse_overrides
    from hexplan.plugins import registry
    from hexplan.sweep import SweepError, make_executor, parse_sets, read_results, report, run_sweep, summarize, sweep_spec

    if not arena.is_file():
        raise SweepError(f"arena file not found: {arena}")
    if chunk_size is not None and chunk_size < 1:
        raise SweepError(f"--chunk-size must be at least 1, not {chunk_size}")
    for name in planners:
        registry().get("planner", name)
    base = parse_sets(sets)
    parse_overrides(f"{k}={v}" for k, v in base)
    spec = sweep_spec(arena, planners, budgets, episodes, seed, variants, sets, filter_name, transport, common_seeds, confirm)
    for name in {filter_name} | {v.filter for v in spec.variants if v.filter}:
        registry().get("filter", name)
    for name in {transport} | {v.transport for v in spec.variants if v.transport}:
        registry().get("transport", name)
    raw_params = _executor_params(arena, base, executor_name)
    executor = make_executor(executor_name, {"workers": workers, "scheduler": scheduler}, raw_params)
    progress = None if quiet else _Progress()
    # batch systems (SLURM at the end of a job's time) stop jobs with SIGTERM: stop as on Ctrl-C
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        run = run_sweep(spec, executor, out, chunk_size=chunk_size,
                        on_start=progress.start if progress else None, on_chunk=progress.advance if progress else None,
                        run_info={"executor": executor_name, "workers": getattr(executor, "workers", None)})
    except KeyboardInterrupt:
        if progress:
            progress.stop()
        saved = len(read_results(out)[2]) if out.exists() else 0
        stderr.print(f"interrupted: {saved} episodes are in {out}; rerun the same command to resume", highlight=False, soft_wrap=True)
        raise typer.Exit(130) from None
    finally:
        signal.signal(signal.SIGTERM, previous)
        if progress:
            progress.stop()
        executor.close()
    stderr.print(f"{run.done} episodes run in {run.elapsed_s:.1f} s, {run.skipped} already in {out}", highlight=False, soft_wrap=True)
    if confirm:
        stderr.print(f"confirmation episodes: the confirmation seed stream of --seed {seed}, disjoint from every sweep's tuning episodes",
                     highlight=False, soft_wrap=True)
    _, _, records = read_results(out)
    wanted = {(p, lbl, v.name) for p in spec.planners for lbl in [_label(b) for b in spec.budgets] for v in spec.variants}
    rows = summarize([r for r in records if (r["planner"], str(r["budget"]), r.get("variant", "")) in wanted], planners=spec.planners)
    print_summary(report(rows), as_json)


def _terminate(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _label(budget: Any) -> str:
    from hexplan.sweep import budget_label

    return budget_label(budget)


def _executor_params(arena: Path, base: tuple[tuple[str, str], ...], name: str) -> dict[str, Any] | None:
    """The arena's ``plugins.<executor>`` section with the ``--set`` overrides applied."""
    from hexplan.arena.load import load_arena, parse_overrides

    loaded = load_arena(arena, parse_overrides(f"{k}={v}" for k, v in base))
    return loaded.plugins.get(name)


class _Progress:
    """Episodes done of those to run, the last point finished: a bar on a terminal, a line every few
    seconds elsewhere (:mod:`hexplan.cli.progress`)."""

    def __init__(self) -> None:
        self._progress: Progress | None = None

    def start(self, planned: int, to_run: int) -> None:
        skipped = planned - to_run
        self._progress = Progress(stderr, "sweep" + (f" (resuming, {skipped} done)" if skipped else ""), to_run)
        self._progress.start()

    def advance(self, records: list[dict[str, Any]]) -> None:
        from hexplan.sweep import iter_progress_description

        self._progress.update(advance=len(records), status=iter_progress_description(records))

    def stop(self) -> None:
        if self._progress is not None:
            self._progress.stop()
            self._progress = None


