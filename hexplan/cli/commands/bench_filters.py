"""``hexplan bench filters``: belief-filter update and sample times over simulated episodes.

For each world (the lab's 21_05, imported from a cellworld_data checkout, and the project's cluttered
arena) and each filter, the filter is built through its plugin factory (its kernels are compiled
there, timed as ``build``), then episodes of the lockstep simulator are played with the prey on the
shortest path to the goal; every ``update`` and a ``sample(n)`` per decision are timed. Nothing is
discarded as warm-up: a filter that compiles inside an episode shows it in ``max``.

Times are wall-clock and, beside them, the thread's CPU time: on a shared machine the wall time of a
sub-millisecond call includes whatever preempted it, the CPU time much less so. Never asserted.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import typer

from hexplan.cli.app import bench_app, stderr
from hexplan.cli.commands._bench_worlds import bench_worlds
from hexplan.cli.options import KEY_VALUE, split_commas

DEFAULT_FILTERS = ("particle", "occupancy")


def _stats(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"p50": None, "p99": None, "max": None}
    a = np.asarray(values)
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}


def time_filter(arena, name: str, episodes: int, seed: int, sample_n: int) -> dict[str, Any]:
    """Build filter ``name`` for ``arena`` and time it over ``episodes`` shortest-path episodes.

    Returns build seconds, update and sample times in ms (``update``/``update_cpu``/``sample``/
    ``sample_cpu``, each ``p50``/``p99``/``max``), how many updates, how many of them waited over 1 ms
    for the CPU (``preempted``), sightings, and the filters' refills (particle) or restarts (occupancy).
    """
    from hexplan.assemble import make_component, make_problem
    from hexplan.simulation import LockstepWorld

    problem = make_problem(arena)
    t0 = time.perf_counter()
    belief = make_component("filter", name, arena, problem)
    build_s = time.perf_counter() - t0
    world = LockstepWorld(problem)
    hop, goal = problem.world.next_hop, int(problem.world.goal)
    rng = np.random.default_rng(seed)
    wall: list[float] = []
    cpu: list[float] = []
    sample: list[float] = []
    sample_cpu: list[float] = []
    seen = refills = 0
    for _ in range(episodes):
        obs = world.reset(rng)
        belief.reset(obs, rng)
        while not obs.done:
            c, t = time.thread_time(), time.perf_counter()
            belief.sample(sample_n, rng)
            sample.append((time.perf_counter() - t) * 1000.0)
            sample_cpu.append((time.thread_time() - c) * 1000.0)
            obs = world.step(int(hop[obs.prey, goal]))
            if obs.done:
                break
            c, t = time.thread_time(), time.perf_counter()
            belief.update(obs, rng)
            wall.append((time.perf_counter() - t) * 1000.0)
            cpu.append((time.thread_time() - c) * 1000.0)
            seen += obs.predator >= 0
        s = belief.summary()
        refills += int(s.get("refills", s.get("restarts", 0)))
    return {"filter": name, "cells": problem.world.size, "build_s": build_s, "episodes": episodes, "updates": len(wall),
            "seen": int(seen), "refills": refills, "update": _stats(wall), "update_cpu": _stats(cpu),
            # updates whose wall time exceeds their CPU time by over 1 ms: the thread waited (preempted)
            "preempted": int(sum(wt - ct > 1.0 for wt, ct in zip(wall, cpu))),
            "sample": _stats(sample), "sample_cpu": _stats(sample_cpu),
            "sample_n": sample_n, "exact": getattr(belief, "exact", None)}


@bench_app.command("filters")
def bench_filters(
    arena: list[Path] = typer.Option([], "--arena", callback=split_commas, help="Arena file(s) to bench instead of the lab's 21_05 world and arenas/cluttered.yaml."),
    filters: list[str] = typer.Option(list(DEFAULT_FILTERS), "--filter", "-f", callback=split_commas, help="Filter(s) to time (repeatable, or a comma list)."),
    episodes: int = typer.Option(40, "--episodes", "-n", min=1, help="Episodes per world and filter."),
    sample_n: int = typer.Option(1000, "--sample", min=1, help="States drawn by each timed sample() (TLPPO at 1,000 branches draws about this many)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the episodes (the same for every filter)."),
    set_: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="key.path=value override for the arenas (repeatable), e.g. plugins.occupancy.exact=false."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout."),
) -> None:
    """Time belief-filter updates (p50/p99/max, wall and CPU) and samples over shortest-path episodes."""
    from hexplan.arena import parse_overrides
    from hexplan.plugins import registry

    for name in filters:
        registry().get("filter", name)  # an unknown name is a user error listing the available ones
    rows = []
    for label, a in bench_worlds(list(arena), parse_overrides(set_)):
        for name in filters:
            stderr.print(f"timing {name} on {label} ...")
            rows.append({"world": label, **time_filter(a, name, episodes, seed, sample_n)})
    targets = {"particle": {"update_p99_ms": 2.0, "update_max_ms": 10.0}, "occupancy": {"update_p50_ms": 2.0}}
    if as_json:
        typer.echo(json.dumps({"rows": rows, "targets": targets}, indent=2))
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
