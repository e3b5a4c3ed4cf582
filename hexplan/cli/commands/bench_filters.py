"""``hexplan bench filters``: belief-filter update and sample times over simulated episodes.

What it measures, and how, is :mod:`hexplan.bench.filters` (callable from Python, returning plain data);
this module parses the command line and prints.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import typer

from hexplan.cli.groups import bench_app, say, stderr
from hexplan.cli.options import KEY_VALUE, split_commas
from hexplan.errors import InputError
from hexplan.bench.defaults import DEFAULT_FILTERS, P_MIN, REFERENCE_SIZES


@bench_app.command("filters")
def bench_filters(
    arena: list[Path] = typer.Option([], "--arena", callback=split_commas, help="Arena file(s) to bench instead of the lab's 21_05 world and arenas/cluttered.yaml."),
    filters: list[str] = typer.Option(list(DEFAULT_FILTERS), "--filter", "-f", callback=split_commas, help="Filter(s) to time (repeatable, or a comma list)."),
    episodes: int = typer.Option(40, "--episodes", "-n", min=1, help="Episodes per world and filter."),
    sample_n: int = typer.Option(1000, "--sample", min=1, help="States drawn by each timed sample() (TLPPO at 1,000 branches draws about this many)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the episodes (the same for every filter)."),
    set_: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="key.path=value override for the arenas (repeatable), e.g. plugins.occupancy.exact=false."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout."),
    reference: bool = typer.Option(True, "--reference/--no-reference", help="Also time the particle filter's update against a plain numpy implementation of it, and compare their distributions."),
    particles: list[str] = typer.Option([str(n) for n in REFERENCE_SIZES], "--particles", callback=split_commas, help="Particle counts of the numpy comparison (1 to 1,000,000; repeatable, or a comma list)."),
    repeats: int = typer.Option(4, "--repeats", min=1, help="Rounds of the numpy comparison (each: three episodes' updates per filter, interleaved)."),
    episode_runs: int = typer.Option(0, "--episode-runs", min=0, help="Also time this many whole episodes (TLPPO, particle filter), before against after, interleaved (0: skip)."),
    episode_budget: int = typer.Option(100, "--episode-budget", min=1, help="Branches per decision of the timed episodes."),
    before_python: Path | None = typer.Option(None, "--before-python", help="Interpreter of another hexplan install (e.g. an older commit's worktree) to time as 'before'; default: this one with plugins.particle.step=kernel."),
) -> None:
    """Time belief-filter updates (p50/p99/max, wall and CPU) and samples over shortest-path episodes;
    the particle filter's update against a numpy reference; optionally whole episodes, before against after."""
    from hexplan.bench._worlds import bench_worlds
    from hexplan.bench.filters import compare_episodes, compare_reference, time_filter
    from hexplan.arena import parse_overrides
    from hexplan.plugins import registry

    for name in filters:
        registry().get("filter", name)  # an unknown name is a user error listing the available ones
    if before_python is not None and not before_python.is_file():
        raise InputError(f"--before-python {before_python}: no such file")
    sizes = []
    for text in particles:
        if not text.isdigit() or not 1 <= int(text) <= 1_000_000:
            raise InputError(f"--particles {text}: not a whole number from 1 to 1,000,000")
        sizes.append(int(text))
    overrides = parse_overrides(set_)
    worlds = bench_worlds(list(arena), overrides, say)
    rows = []
    for label, a in worlds:
        for name in filters:
            stderr.print(f"timing {name} on {label} ...")
            rows.append({"world": label, **time_filter(a, name, episodes, seed, sample_n)})
    compared = []
    if reference:
        for label, a in worlds:
            stderr.print(f"particle filter against numpy on {label} ...")
            compared += [{"world": label, **r} for r in compare_reference(a, tuple(sizes), repeats, seed)]
    timed_episodes = None
    if episode_runs:
        from hexplan.bench._worlds import cluttered_path

        path = arena[0] if arena else cluttered_path()
        stderr.print(f"episodes on {path}, before against after ...")
        timed_episodes = {"arena": str(path), **compare_episodes(path, "tlppo", episode_budget, episode_runs, seed, overrides,
                                                                  str(before_python) if before_python else None,
                                                                  [("plugins.particle.step", "kernel")])}
    targets = {"particle": {"update_p99_ms": 2.0, "update_max_ms": 10.0}, "occupancy": {"update_p50_ms": 2.0},
               "particle_vs_numpy": {"speedup_min": 1.0, "p_min": P_MIN}, "episode": {"speedup_min": 2.0}}
    if as_json:
        typer.echo(json.dumps({"rows": rows, "reference": compared, "episodes": timed_episodes, "targets": targets,
                               "load": list(os.getloadavg())}, indent=2))
        return
    def three(st: dict[str, float | None]) -> str:
        return "/".join("-" if st[k] is None else f"{st[k]:.2f}" for k in ("p50", "p99", "max"))

    typer.echo("belief filters, ms as p50/p99/max: wall, and the thread's CPU time (the machine is shared: wall times are noisy)")
    head = ("world", "filter", "build s", "updates", "update wall", "update cpu", "preempted", f"sample({sample_n}) wall",
            "sample cpu", "refills")
    lines = [head] + [(r["world"], r["filter"] + (" exact" if r["exact"] else " sampled" if r["exact"] is False else ""),
                       f"{r['build_s']:.2f}", str(r["updates"]), three(r["update"]), three(r["update_cpu"]), str(r["preempted"]),
                       three(r["sample"]), three(r["sample_cpu"]), str(r["refills"])) for r in rows]
    widths = [max(len(line[i]) for line in lines) for i in range(len(head))]
    for line in lines:
        typer.echo("  ".join(cell.ljust(w) for cell, w in zip(line, widths)).rstrip())
    typer.echo("targets: particle update p99 <= 2 ms and max <= 10 ms; occupancy update p50 <= 2 ms (331 cells). "
               "'build' includes compiling the filter's kernels (once per process and predator model); 'preempted': "
               "updates whose wall time exceeds their CPU time by over 1 ms (the machine was busy elsewhere).")
    if compared:
        _print_reference(compared)
    if timed_episodes is not None:
        _print_episodes(timed_episodes)
    typer.echo("load average (1, 5, 15 min): " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))


def _print_reference(compared: list[dict[str, Any]]) -> None:
    typer.echo("")
    typer.echo("particle filter update against a plain numpy implementation of it (thread CPU ms per update, median; "
               "rounds interleaved)")
    typer.echo(f"{'world':<22} {'particles':>9} {'updates':>7} {'hexplan ms':>10} {'numpy ms':>9} {'x numpy':>7} {'step':>6} "
               f"{'runs':>4} {'TV':>7} {'chance':>7} {'p':>6}  same distribution (p >= {P_MIN})")
    for r in compared:
        if r.get("size") is None:
            typer.echo(f"{r['world']:<22} skipped: {r['skipped']}")
            continue
        typer.echo(f"{r['world']:<22} {r['size']:>9,} {r['updates']:>7} {r['hexplan_ms']:>10.3f} {r['numpy_ms']:>9.3f} "
                   f"{r['speedup']:>7.2f} {'table' if r['table'] else 'kernel':>6} {r['runs']:>4} {r['tv']:>7.4f} "
                   f"{r['tv_chance']:>7.4f} {r['p']:>6.3f}  {'pass' if r['same'] else 'FAIL'}")
    typer.echo("x numpy: the reference's time over hexplan's (target >= 1 at every size). TV: total variation distance "
               "between the two filters' cell histograms (each run: one episode's updates, averaged; runs averaged); "
               "chance: its median with the runs' labels shuffled (within each episode); p: the permutation test's p-value.")


def _print_episodes(e: dict[str, Any]) -> None:
    typer.echo("")
    typer.echo(f"episodes: {e['planner']} at {e['budget']} branches, particle filter, on {e['arena']}; {e['episodes']} "
               "episodes each, alternating (median process CPU s per episode)")
    for k in ("before", "after"):
        typer.echo(f"  {k:<6} ({e[k]}): {e['cpu_s'][k]:.4f} s cpu, {e['wall_s'][k]:.4f} s wall, "
                   f"{e['cpu_ms_per_step'][k]:.3f} ms cpu per step, survived {e['survived'][k]}/{e['episodes']}")
    per_step = e["cpu_ms_per_step"]["before"] / max(e["cpu_ms_per_step"]["after"], 1e-12)
    typer.echo(f"  before/after: {e['speedup']:.2f}x per episode (median), {per_step:.2f}x per step "
               "(target: >= 2, episode time halves)")
