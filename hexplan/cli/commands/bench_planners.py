"""``hexplan bench planners``: decision times and throughput of TLPPO and POMCP, and POMCP against pomdp_py.

What it measures, and how, is :mod:`hexplan.bench.planners` (callable from Python, returning plain data);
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
from hexplan.bench.defaults import DEFAULT_BUDGETS


def _fmt(x: Any, spec: str) -> str:
    return "-" if x is None else format(x, spec)


@bench_app.command("planners")
def bench_planners(
    arena: list[Path] = typer.Option([], "--arena", callback=split_commas, help="Arena file(s) to bench instead of the lab's 21_05 world and arenas/cluttered.yaml."),
    budgets: list[str] = typer.Option([DEFAULT_BUDGETS], "--budget", "--budgets", "-b", callback=split_commas, help="Branch budgets (repeat, or a comma list)."),
    planners: list[str] = typer.Option(["tlppo,pomcp"], "--planner", "--planners", "-p", callback=split_commas, help="Planner names (repeat, or a comma list)."),
    decisions: int = typer.Option(200, "--decisions", min=1, help="Decisions timed per planner and budget (a quarter above 1,000 branches)."),
    max_episodes: int = typer.Option(50, "--max-episodes", min=1, help="At most this many episodes per planner and budget."),
    pomdp_py_sims: int = typer.Option(1000, "--pomdp-py-sims", min=1, help="Simulations per decision in the pomdp_py comparison."),
    pomdp_py_repeats: int = typer.Option(3, "--pomdp-py-repeats", min=1, help="Decisions timed in the pomdp_py comparison."),
    no_pomdp_py: bool = typer.Option(False, "--no-pomdp-py", help="Skip the pomdp_py comparison."),
    set_: list[str] = typer.Option([], "--set", metavar=KEY_VALUE, help="key.path=value override for the arenas (repeatable)."),
    workers: list[str] = typer.Option([], "--workers", "-w", callback=split_commas, help="POMCP worker counts (plugins.pomcp.workers: whole numbers or auto; repeat, or a comma list), one row each, their episodes interleaved; default: the arena's."),
    episode_decisions: int = typer.Option(0, "--episode-decisions", min=0, help="End each timed episode after this many decisions (0: play it out; a cut episode counts as not survived); the warm-up episode then stops after 2."),
    seed: int = typer.Option(0, "--seed", min=0),
    logged: bool = typer.Option(False, "--logged", help="Build every step's log record, as --log does, and drop it: the planners then report their options (Decision.options; docs/view.md)."),
    as_json: bool = typer.Option(False, "--json", help="One JSON object on stdout."),
) -> None:
    """Branches/s, decision p50/p99 at several budgets and episodes/s of TLPPO and POMCP; POMCP vs pomdp_py."""
    from hexplan.bench._worlds import bench_worlds
    from hexplan.bench.planners import compare_pomdp_py, time_planner, with_workers
    from hexplan.arena import parse_overrides
    from hexplan.errors import ConfigError, Issue

    budgets, planners = ",".join(budgets), ",".join(planners)  # the lists as one comma list, as before
    try:
        budget_list = [int(b) for b in budgets.split(",") if b.strip()]
    except ValueError:
        raise ConfigError([Issue("--budgets", 0, 0, "", f"expected comma-separated integers, got {budgets!r}")]) from None
    if not budget_list or min(budget_list) < 1:
        raise ConfigError([Issue("--budgets", 0, 0, "", "budgets must be positive integers")])
    worker_list = _worker_counts(",".join(workers))
    overrides = parse_overrides(set_)
    worlds = bench_worlds(list(arena), overrides, say)
    report: dict[str, Any] = {"worlds": {}, "load_average": list(os.getloadavg())}
    for name, arena_obj in worlds:
        rows = []
        for planner in [p.strip() for p in planners.split(",") if p.strip()]:
            for b in budget_list:
                counts = worker_list if planner == "pomcp" and worker_list else [None]
                want = decisions if b <= 1000 else max(1, decisions // 4)
                stderr.print(f"{name}: {planner} at {b} branches{'' if counts == [None] else ', workers ' + ' and '.join(map(str, counts))} ...")
                rows.extend(time_planner([with_workers(arena_obj, w) for w in counts], planner, b, want, max_episodes, seed,
                                          episode_decisions, logged))
        entry: dict[str, Any] = {"rules": arena_obj.rules, "rows": rows}
        if not no_pomdp_py and "pomcp" in planners:
            stderr.print(f"{name}: pomdp_py POMCP at {pomdp_py_sims} simulations ...")
            entry["pomdp_py"] = compare_pomdp_py(arena_obj, pomdp_py_sims, pomdp_py_repeats, seed, say)
        report["worlds"][name] = entry
        if not as_json:
            _print_world(name, entry)
    if as_json:
        typer.echo(json.dumps(report, indent=2))


def _worker_counts(text: str) -> list[Any]:
    """``--workers``: whole numbers >= 1 or ``auto``, comma-separated (empty: none given)."""
    from hexplan.errors import ConfigError, Issue

    out: list[Any] = []
    for part in (p.strip() for p in text.split(",")) if text.strip() else ():
        if part == "auto":
            out.append(part)
        elif part.isdigit() and int(part) >= 1:
            out.append(int(part))
        else:
            raise ConfigError([Issue("--workers", 0, 0, "", f"expected whole numbers >= 1 or auto, comma-separated; got {text!r}")])
    return out


def _print_world(name: str, entry: dict[str, Any]) -> None:
    typer.echo(f"\n== {name} (rules {entry['rules']}) ==  load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    typer.echo(f"{'planner':<8} {'budget':>7} {'workers':>7} {'decisions':>9} {'branches/s':>11} {'p50 ms':>8} {'p99 ms':>8} "
               f"{'cpu s/dec':>9} {'reused':>8} {'episodes/s':>10} {'s/episode':>9} {'survived':>9}")
    for r in entry["rows"]:
        typer.echo(f"{r['planner']:<8} {r['budget']:>7} {_fmt(r.get('workers'), ''):>7} {r['decisions']:>9} {_fmt(r['branches_per_s'], ',.0f'):>11} "
                   f"{_fmt(r['ms_p50'], '.3f'):>8} {_fmt(r['ms_p99'], '.3f'):>8} {_fmt(r.get('cpu_s_per_decision'), '.3f'):>9} "
                   f"{_fmt(r.get('reused_mean'), ',.0f'):>8} "
                   f"{_fmt(r['episodes_per_s'], '.2f'):>10} {_fmt(r['episode_s'], '.3f'):>9} {r['survived']:>4}/{r['episodes']:<4}")
    c = entry.get("pomdp_py")
    if c:
        typer.echo(f"POMCP, {c['simulations']} simulations, horizon {c['horizon']}: hexplan {c['hexplan_ms']:.1f} ms "
                   f"({c['hexplan_sims_per_s']:,.0f} sims/s), pomdp_py {c['pomdp_py_ms']:.1f} ms "
                   f"({c['pomdp_py_sims_per_s']:,.0f} sims/s): hexplan is {c['ratio']:.1f}x faster")
