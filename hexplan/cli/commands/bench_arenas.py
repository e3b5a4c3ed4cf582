"""``hexplan bench arenas``: a generated suite of arenas, and how TLPPO, POMCP and the shortest path fare on each.

The suite comes from :func:`hexplan.arena.generate.suite` (radius 5-20, densities 0.05-0.40, fill,
walls, rings, mazes and blobs, both rule presets, predator speeds 0.4-1.5, every declarable LPPO
variant). Each arena is written as a YAML file, validated and checked by ``hexplan validate``'s
warnings, then every planner plays the same seeded episodes on it through a sweep executor. Results
stream to a JSON-lines file as chunks finish, so an interrupted run resumes where it stopped.

Reported per arena: survival with its Wilson interval, timeouts and *stalls* (episodes in which the
prey waited ``--stall-steps`` steps or more with no predator in view and no progress to the goal), and
the one-sided p-value of "TLPPO survives less than the shortest path" (Fisher's exact test). Over
the suite: TLPPO's mean gain over the shortest path with its 95% interval (normal approximation over
arenas), and how many arenas it is significantly worse on, at 5%.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Optional

import numpy as np
import typer
import yaml

from hexplan.cli.app import bench_app, plain_console, stderr
from hexplan.errors import ConfigError, HexplanError

PLANNERS = ("tlppo", "pomcp", "shortest-path")
BASELINE = "shortest-path"


def _run_chunk(tasks: list) -> list[dict[str, Any]]:
    """A chunk's results, each tagged with its arena's name (the executors' worker function)."""
    from hexplan.sweep import run_chunk

    results = run_chunk(tasks)
    for task, r in zip(tasks, results):
        r["arena"] = Path(task.arena_path).stem
        r["index"] = task.index
        del r["decision_ms"]  # the bench needs outcomes; the times stay in the summary fields
    return results


def prepare_suite(count: int, seed: int, folder: Path) -> list[dict[str, Any]]:
    """Write the suite's arena files into ``folder``; one row per arena (name, path, family, measured facts).

    A drawn arena the loader refuses (a density the connected fill cannot reach, a wall over the goal)
    is redrawn at a lower density, then without its structure; the attempt is recorded.
    """
    from hexplan.arena import load_arena
    from hexplan.arena.generate import suite, threshold_for
    from hexplan.world import build_world

    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    for k, item in enumerate(suite(count, seed)):
        doc = json.loads(json.dumps(item.doc))
        path = folder / f"{item.name}.yaml"
        arena = None
        for attempt in range(8):
            if attempt == 4:
                doc["obstacles"] = doc["obstacles"][-1:]  # the fill alone
            if attempt:
                fill = doc["obstacles"][-1]["random"]
                fill["density"] = round(max(0.02, fill["density"] - 0.04), 3)
            _write(path, doc)
            try:
                arena = load_arena(path)
                break
            except ConfigError:
                continue
        if arena is None:
            raise HexplanError(f"{path}: the generator could not make a valid arena of {item.name}")
        world = build_world(arena)
        if doc["lppo"].get("select") == "threshold":
            # half the threshold arenas at the 90% quantile of their products, half at 0 (every cell)
            doc["lppo"]["threshold"] = threshold_for(world.derivative_product, world.free, 0.9) if k % 2 == 0 else 0.0
        to_goal = int(world.distance[world.start, world.goal])
        doc["episode"] = {"max_steps": max(150, 3 * to_goal)}
        _write(path, doc)
        arena = load_arena(path)
        world = build_world(arena)
        rows.append({
            "arena": item.name, "path": str(path), "family": item.family, "radius": arena.radius,
            "density": round(len(arena.obstacles) / world.size, 3), "rules": arena.rules,
            "speed": arena.predator.speed, "centrality": arena.lppo.centrality, "select": arena.lppo.select,
            "options": arena.lppo.options, "lppos": len(world.lppo), "forward_options": len(world.forward_options),
            "to_goal": to_goal, "max_steps": arena.episode.max_steps,
        })
    return rows


def _write(path: Path, doc: dict[str, Any]) -> None:
    path.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=120), encoding="utf-8")


def _read_results(path: Path) -> tuple[dict[str, Any] | None, list[dict[str, Any]]]:
    """The header and the complete episode records of a results file (a torn last line is ignored)."""
    if not path.exists():
        return None, []
    if not path.is_file():
        raise HexplanError(f"{path}: not a regular file")
    from hexplan.io import read_regular_file
    from hexplan.sweep import MAX_RESULTS_BYTES

    header, records = None, []
    data = read_regular_file(path, MAX_RESULTS_BYTES, "results file")
    for line in data.decode("utf-8", errors="replace").splitlines():
        try:
            r = json.loads(line)
        except (json.JSONDecodeError, RecursionError, ValueError):
            continue  # a line cut by an interruption: its chunk is played again
        if not isinstance(r, dict):
            continue
        if r.get("record") == "bench-arenas":
            header = header or r
        elif r.get("record") == "episode":
            records.append(r)
    return header, records


def one_sided_worse(s_a: int, n_a: int, s_b: int, n_b: int) -> float:
    """p-value of "a survives less than b": Fisher's exact test, one-sided (1.0 when either is empty).

    Exact, so it holds at the small counts of hard arenas (3 of 100 against 0 of 100), where a
    normal approximation calls chance a difference.
    """
    if n_a == 0 or n_b == 0:
        return 1.0
    total, successes = n_a + n_b, s_a + s_b
    denominator = math.comb(total, n_a)
    tail = sum(math.comb(successes, x) * math.comb(total - successes, n_a - x)
               for x in range(max(0, successes - n_b), s_a + 1))
    return min(1.0, tail / denominator)


def analyse(rows: list[dict[str, Any]], records: list[dict[str, Any]], stall_steps: int) -> dict[str, Any]:
    """Per-arena survival, intervals, timeouts, stalls and tests; the suite's mean gains."""
    from hexplan.stats import wilson_interval

    by: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in records:
        by.setdefault((r["arena"], r["planner"]), []).append(r)
    table = []
    for row in rows:
        entry = dict(row)
        for planner in PLANNERS:
            eps = by.get((row["arena"], planner), [])
            n = len(eps)
            s = sum(1 for e in eps if e["outcome"] == "goal")
            entry[planner] = {
                "n": n, "survived": s, "survival": s / n if n else None, "interval": list(wilson_interval(s, n)),
                "timeouts": sum(1 for e in eps if e["outcome"] == "timeout"),
                "stalls": sum(1 for e in eps if e.get("longest_wait", 0) >= stall_steps),
            }
        base = entry[BASELINE]
        for planner in PLANNERS[:-1]:
            mine = entry[planner]
            mine["p_worse"] = one_sided_worse(mine["survived"], mine["n"], base["survived"], base["n"])
            mine["gain"] = (mine["survival"] - base["survival"]) if mine["n"] and base["n"] else None
        table.append(entry)
    suite: dict[str, Any] = {}
    for planner in PLANNERS[:-1]:
        gains = np.array([e[planner]["gain"] for e in table if e[planner]["gain"] is not None])
        if len(gains):
            mean = float(gains.mean())
            half = 1.96 * float(gains.std(ddof=1)) / math.sqrt(len(gains)) if len(gains) > 1 else math.inf
            worse = [e["arena"] for e in table if e[planner]["n"] and e[planner]["p_worse"] < 0.05]
            suite[planner] = {"arenas": len(gains), "mean_gain": mean, "interval": [mean - half, mean + half],
                              "significantly_worse": worse}
    return {"arenas": table, "suite": suite, "stall_steps": stall_steps}


def _fmt(p: dict[str, Any]) -> str:
    if not p["n"]:
        return "-"
    lo, hi = p["interval"]
    return f"{p['survival']:.2f} [{lo:.2f}, {hi:.2f}]"


def markdown(report: dict[str, Any], command: str) -> str:
    """The results table and suite summary as Markdown (for ``docs/``)."""
    lines = [
        "| arena | family | R | density | rules | speed | LPPO (centrality, select, options) | shortest path | TLPPO | POMCP | "
        "TLPPO − SP | p (TLPPO < SP) | timeouts T/P/S | stalls T/P/S |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in report["arenas"]:
        t, p, s = e["tlppo"], e["pomcp"], e[BASELINE]
        gain = f"{t['gain']:+.2f}" if t.get("gain") is not None else "-"
        lines.append(
            f"| {e['arena']} | {e['family']} | {e['radius']} | {e['density']:.2f} | {e['rules']} | {e['speed']:.1f} | "
            f"{e['centrality']}, {e['select']}, {e['options']} | {_fmt(s)} | {_fmt(t)} | {_fmt(p)} | {gain} | "
            f"{t['p_worse']:.3f} | {t['timeouts']}/{p['timeouts']}/{s['timeouts']} | {t['stalls']}/{p['stalls']}/{s['stalls']} |")
    out = ["<!-- made by: " + command + " -->", "", *lines, ""]
    for planner, label in (("tlppo", "TLPPO"), ("pomcp", "POMCP")):
        s = report["suite"].get(planner)
        if s:
            lo, hi = s["interval"]
            worse = ", ".join(s["significantly_worse"]) or "none"
            out.append(f"- {label}: mean gain over the shortest path {s['mean_gain']:+.3f} (95% interval [{lo:+.3f}, {hi:+.3f}], "
                       f"{s['arenas']} arenas); significantly worse (one-sided, 5%) on: {worse}.")
    out.append(f"- A stall is an episode in which the prey waited {report['stall_steps']} steps or more with no predator in view "
               "and no progress towards the goal.")
    return "\n".join(out) + "\n"


def plot(report: dict[str, Any], path: Path) -> None:
    """TLPPO's and POMCP's gain over the shortest path against obstacle density, with binned means."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6), sharey=True, constrained_layout=True)
    families = sorted({e["family"] for e in report["arenas"]})
    colours = dict(zip(families, plt.rcParams["axes.prop_cycle"].by_key()["color"]))
    for ax, planner, label in ((axes[0], "tlppo", "TLPPO"), (axes[1], "pomcp", "POMCP")):
        xs, ys = [], []
        for fam in families:
            pts = [(e["density"], e[planner]["gain"]) for e in report["arenas"] if e["family"] == fam and e[planner].get("gain") is not None]
            if pts:
                x, y = zip(*pts)
                ax.scatter(x, y, s=22, alpha=0.75, color=colours[fam], label=fam)
                xs.extend(x)
                ys.extend(y)
        xs_a, ys_a = np.array(xs), np.array(ys)
        edges = np.linspace(0.0, 0.45, 10)
        centres, means, halves = [], [], []
        for lo, hi in zip(edges, edges[1:]):
            sel = (xs_a >= lo) & (xs_a < hi)
            if sel.sum() >= 3:
                centres.append((lo + hi) / 2)
                means.append(ys_a[sel].mean())
                halves.append(1.96 * ys_a[sel].std(ddof=1) / math.sqrt(sel.sum()))
        ax.errorbar(centres, means, yerr=halves, color="black", lw=1.6, capsize=3, marker="o", label="binned mean (95%)")
        ax.axhline(0.0, color="grey", lw=0.8, ls="--")
        ax.set_xlabel("obstacle density (share of all cells)")
        ax.set_title(f"{label} at 100 branches − shortest path")
        ax.legend(fontsize=8, loc="lower left")
    axes[0].set_ylabel("survival gain over the shortest path")
    fig.savefig(path, dpi=130)
    plt.close(fig)


@bench_app.command("arenas")
def bench_arenas(
    out: Path = typer.Option(Path("bench-arenas.jsonl"), "--out", "-o", help="Results file (JSON lines; a rerun resumes it)."),
    arenas_dir: Optional[Path] = typer.Option(None, "--arenas-dir", help="Where the suite's arena files go (default: beside --out)."),
    count: int = typer.Option(60, "--count", min=1, help="Arenas in the suite."),
    suite_seed: int = typer.Option(0, "--suite-seed", min=0, help="Seed of the suite's arenas."),
    episodes: int = typer.Option(100, "--episodes", "-n", min=1, help="Episodes per planner and arena."),
    pomcp_episodes: Optional[int] = typer.Option(None, "--pomcp-episodes", min=1, help="Episodes of POMCP per arena (default: --episodes); it is the slowest."),
    sets: list[str] = typer.Option([], "--set", metavar="KEY=VALUE", help="Override a key of every arena (repeatable), e.g. plugins.particle.particles=250."),
    seed: int = typer.Option(0, "--seed", min=0, help="Run seed of the episodes."),
    budget: int = typer.Option(100, "--budget", "-b", min=1, help="Branches per decision of TLPPO and POMCP."),
    workers: Optional[int] = typer.Option(None, "--workers", "-w", help="Worker processes (default: one per core; 0: this process)."),
    stall_steps: int = typer.Option(30, "--stall-steps", min=1, help="A wait this long, unseen and without progress, is a stall."),
    markdown_out: Optional[Path] = typer.Option(None, "--markdown", help="Also write the table as Markdown."),
    plot_out: Optional[Path] = typer.Option(None, "--plot", help="Also write the gain-against-density figure (PNG, PDF or SVG)."),
    as_json: bool = typer.Option(False, "--json", help="The report as one JSON object on stdout."),
    quiet: bool = typer.Option(False, "--quiet", "-q", "--no-progress", help="No progress bar on stderr."),
) -> None:
    """Survival of TLPPO, POMCP and the shortest path on a generated suite of arenas (resumable)."""
    from hexplan.components import Budget, EpisodeTask
    from hexplan.sweep import ResultsWriter, make_executor

    folder = arenas_dir or out.with_name(out.stem + "-arenas")
    from hexplan.arena import parse_overrides

    parse_overrides(sets)  # bad pairs are reported before anything runs
    overrides = tuple(tuple(pair.split("=", 1)) for pair in sets)
    per_planner = {p: (pomcp_episodes or episodes) if p == "pomcp" else episodes for p in PLANNERS}
    settings = {"count": count, "suite_seed": suite_seed, "episodes": per_planner, "seed": seed, "budget": budget,
                "sets": list(sets)}
    header, done = _read_results(out)
    if header is not None and {k: header.get(k) for k in settings} != settings:
        raise HexplanError(f"{out} holds a bench of other settings ({ {k: header.get(k) for k in settings} }); "
                           "use another --out or the same settings")
    stderr.print(f"writing {count} arenas to {folder}", soft_wrap=True)
    rows = prepare_suite(count, suite_seed, folder)
    have = {(r["arena"], r["planner"], r["index"]) for r in done}
    chunks = []
    for row in rows:
        for planner in PLANNERS:
            todo = [EpisodeTask(row["path"], planner, Budget(branches=budget), seed, i, overrides)
                    for i in range(per_planner[planner]) if (row["arena"], planner, i) not in have]
            chunks.extend(todo[k:k + 25] for k in range(0, len(todo), 25))
    total = sum(len(c) for c in chunks)
    stderr.print(f"{len(done)} episodes already in {out}; {total} to play", soft_wrap=True)
    if chunks:
        executor = make_executor("local", {} if workers is None else {"workers": workers})
        writer = ResultsWriter(out)
        try:
            if header is None:
                writer.write([{"record": "bench-arenas", **settings, "planners": list(PLANNERS)}])
            from rich.progress import Progress

            with Progress(console=stderr, transient=True, disable=quiet) as progress:
                task = progress.add_task("episodes", total=total)
                for results in executor.map(_run_chunk, chunks):
                    writer.write({"record": "episode", **r} for r in results)
                    done.extend(results)
                    progress.advance(task, len(results))
        except KeyboardInterrupt:
            stderr.print(f"interrupted: {out} keeps every finished chunk; rerun the same command to resume", soft_wrap=True)
            raise typer.Exit(130) from None
        finally:
            writer.close()
            executor.close()
    report = analyse(rows, done, stall_steps)
    command = (f"hexplan bench arenas --count {count} --suite-seed {suite_seed} --episodes {episodes} "
               + (f"--pomcp-episodes {pomcp_episodes} " if pomcp_episodes else "")
               + "".join(f"--set {pair} " for pair in sets)
               + f"--seed {seed} --budget {budget} --out {out}")
    if markdown_out is not None:
        markdown_out.write_text(markdown(report, command), encoding="utf-8")
        stderr.print(f"wrote {markdown_out}", soft_wrap=True)
    if plot_out is not None:
        plot(report, plot_out)
        stderr.print(f"wrote {plot_out}", soft_wrap=True)
    if as_json:
        typer.echo(json.dumps(report, default=float))
        return
    _print(report)


def _print(report: dict[str, Any]) -> None:
    from rich.table import Table

    table = Table("arena", "density", "rules", "speed", "lppo", "SP", "TLPPO", "POMCP", "p(T<SP)", "stalls T/P")
    for e in report["arenas"]:
        t, p = e["tlppo"], e["pomcp"]
        table.add_row(e["arena"], f"{e['density']:.2f}", e["rules"], f"{e['speed']:.1f}",
                      f"{e['centrality'][:3]} {e['select']} {e['options'][:3]}", _fmt(e[BASELINE]), _fmt(t), _fmt(p),
                      f"{t['p_worse']:.3f}", f"{t['stalls']}/{p['stalls']}")
    plain_console(width=160).print(table)
    for planner, s in report["suite"].items():
        lo, hi = s["interval"]
        typer.echo(f"{planner}: mean gain over shortest path {s['mean_gain']:+.3f} [{lo:+.3f}, {hi:+.3f}] over {s['arenas']} arenas; "
                   f"significantly worse on {len(s['significantly_worse'])}: {', '.join(s['significantly_worse']) or 'none'}")
