"""``hexplan bench overhead``: what a decision costs around its search, and what a belief sample costs.

A planner's decision is its search (the numba kernels it calls) plus a fixed part in Python: the
belief sample, the root's set-up, the kernel call itself and the choice among the root's options.
At small budgets the fixed part is most of the decision. Each planner plays episodes at ``--budget``
branches through the ordinary agent loop (particle belief, lockstep simulator); every call into the
planner's kernel module is timed, and the overhead of a decision is its time minus those calls
(decisions that ran no search, forced moves, are left out). Then ``sample(n)`` of the particle and
occupancy filters is timed on the belief after a few steps of an episode. Medians of wall-clock
times on whatever else the machine does, with the load average: never asserted.
"""

from __future__ import annotations

import json
import os
import statistics
import time
from pathlib import Path
from typing import Any, Optional

import typer

from hexplan.cli.app import bench_app, stderr
from hexplan.cli.options import split_commas


def _timed_kernels(module: Any, spent: list[float]) -> Any:
    """A copy of a planner's kernel module whose numba functions add their call time to ``spent[0]``
    (wrapped once, so that looking one up costs what it did)."""
    from types import SimpleNamespace

    from numba.core.dispatcher import Dispatcher

    def timing(kernel: Any) -> Any:
        def timed(*args: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return kernel(*args)
            finally:
                spent[0] += time.perf_counter() - t0

        return timed

    return SimpleNamespace(**{name: timing(value) if isinstance(value, Dispatcher) else value
                              for name, value in vars(module).items()})


def decision_overhead(arena, planner: str, budget: int, decisions: int, seed: int = 0) -> dict[str, Any]:
    """Median decision time, time in the planner's kernels and their difference (µs) over ``decisions``."""
    from hexplan.agent import Session
    from hexplan.components import Budget

    with Session(arena, planner, Budget(branches=budget)) as session:
        session.warm_up()
        plan = session.planner
        spent = [0.0]
        totals: list[float] = []
        kernels: list[float] = []
        plan.kernels = _timed_kernels(plan.kernels, spent)
        decide = plan.decide

        def timed_decide(*args: Any) -> Any:
            spent[0] = 0.0
            t0 = time.perf_counter()
            decision = decide(*args)
            total = time.perf_counter() - t0
            if spent[0] > 0.0:  # a forced move runs no search: not a decision's overhead
                totals.append(total)
                kernels.append(spent[0])
            return decision

        plan.decide = timed_decide
        episode = 0
        while len(totals) < decisions and episode < 10 * decisions:
            session.play(seed, [episode])
            episode += 1
    over = [t - k for t, k in zip(totals, kernels)]
    us = lambda xs: round(statistics.median(xs) * 1e6, 1) if xs else None  # noqa: E731
    return {"planner": planner, "budget": budget, "decisions": len(totals), "decide_us": us(totals),
            "kernels_us": us(kernels), "overhead_us": us(over)}


def sample_time(arena, filter: str, n: int, repeats: int, seed: int = 0) -> dict[str, Any]:
    """Median time of ``filter``'s ``sample(n)`` (µs) on the belief of an episode after a few steps."""
    import numpy as np

    from hexplan.agent import Session
    from hexplan.components import Budget, Decision

    with Session(arena, "shortest-path", Budget(branches=1), filter=filter) as session:
        session.warm_up()
        rng = np.random.default_rng(seed)
        belief = session.belief
        obs = session.transport.start_episode(0, seed)
        belief.reset(obs, rng)
        for _ in range(3):  # a belief that has moved: a spread occupancy, resampled particles
            if obs.done:
                break
            obs = session.transport.act(Decision(cell=int(obs.prey)))
            if not obs.done:
                belief.update(obs, rng)
        belief.sample(n, rng)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            belief.sample(n, rng)
            times.append(time.perf_counter() - t0)
    return {"filter": filter, "n": n, "repeats": repeats, "sample_us": round(statistics.median(times) * 1e6, 1)}


@bench_app.command("overhead")
def bench_overhead(
    budget: int = typer.Option(10, "--budget", "-b", min=1, help="Branches per decision (small: the fixed part shows)."),
    decisions: int = typer.Option(300, "--decisions", min=1, help="Searched decisions timed per planner."),
    planners: list[str] = typer.Option(["tlppo,pomcp"], "--planner", "--planners", "-p", callback=split_commas,
                                       help="Planner names (repeat, or a comma list)."),
    samples: int = typer.Option(1000, "--samples", min=1, help="States per belief sample."),
    repeats: int = typer.Option(500, "--repeats", min=1, help="Timed samples per filter (the median is reported)."),
    arena: Optional[Path] = typer.Option(None, "--arena", help="Arena (default: the shipped cluttered arena)."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout."),
) -> None:
    """Per-decision overhead (decision time minus the planner's kernels) and belief sample times."""
    from hexplan.shipped import shipped_arena

    arena = arena or shipped_arena("cluttered")
    report: dict[str, Any] = {"arena": str(arena), "decisions": [], "samples": []}
    for planner in [p for p in planners if p]:
        stderr.print(f"timing {planner} decisions at {budget} branches...", markup=False, highlight=False)
        report["decisions"].append(decision_overhead(arena, planner, budget, decisions))
    for filter in ("particle", "occupancy"):
        stderr.print(f"timing {filter} sample({samples})...", markup=False, highlight=False)
        report["samples"].append(sample_time(arena, filter, samples, repeats))
    report["load_average"] = [round(x, 2) for x in os.getloadavg()]
    if as_json:
        typer.echo(json.dumps(report))
        return
    lines = [f"{'planner':<10} {'budget':>6} {'decisions':>9} {'decide us':>10} {'kernels us':>11} {'overhead us':>12}"]
    for r in report["decisions"]:
        lines.append(f"{r['planner']:<10} {r['budget']:>6} {r['decisions']:>9} {r['decide_us']!s:>10} {r['kernels_us']!s:>11} "
                     f"{r['overhead_us']!s:>12}")
    for r in report["samples"]:
        lines.append(f"{r['filter']} sample({r['n']}): {r['sample_us']} us (median of {r['repeats']})")
    lines.append(f"load average {' '.join(map(str, report['load_average']))} ({os.cpu_count()} cores)")
    typer.echo("\n".join(lines))
