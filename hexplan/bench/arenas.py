"""A generated suite of arenas, and how TLPPO, POMCP and the shortest path fare on each (``hexplan bench arenas``).

The suite comes from :func:`hexplan.arena.generate.suite` (radius 5-20, densities 0.05-0.40, fill,
walls, rings, mazes and blobs, both rule presets, predator speeds 0.4-1.5, every declarable LPPO
variant). :func:`prepare_suite` writes each arena as a YAML file the loader accepts; every planner
then plays the same seeded episodes on it (:func:`chunks_to_play`, :func:`play`), streamed to a
JSON-lines file as chunks finish, so an interrupted run resumes where it stopped.

:func:`analyse` reports per arena survival with its Wilson interval, timeouts and *stalls* (episodes
in which the prey waited ``stall_steps`` steps or more with no predator in view and no progress to
the goal). Each planner meets the shortest path on the *same* episodes (episode ``i`` of every
planner starts from the same seed), so the comparison is paired: McNemar's exact test of "the
planner survives less than the shortest path" on the episodes only one of the two survived
(:func:`hexplan.stats.mcnemar_exact`), and over the suite Holm's correction of those tests, one
family per planner (:func:`hexplan.stats.holm`), reported beside the raw p-values. Over the suite also
each planner's mean gain over the shortest path with its 95% interval (normal approximation over
arenas).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from hexplan.errors import ConfigError, HexplanError

PLANNERS = ("tlppo", "pomcp", "shortest-path")
BASELINE = "shortest-path"
RECORD = "bench-arenas"  # the header line's record kind
ALPHA = 0.05  # the level of "significantly worse", raw and after Holm's correction
CHUNK = 25  # episodes per chunk of one arena and planner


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


def read_results(path: Path) -> tuple[dict[str, Any] | None, list[dict[str, Any]]]:
    """The header and the complete episode records of a results file (a torn last line is ignored).

    A ``.gz`` file (the stored records in ``docs/results``) is read as it is.
    """
    if not path.exists():
        return None, []
    if not path.is_file():
        raise HexplanError(f"{path}: not a regular file")
    from hexplan.sweep.results import iter_lines

    header, records = None, []
    for raw in iter_lines(path):
        line = raw.decode("utf-8", errors="replace")
        try:
            r = json.loads(line)
        except (json.JSONDecodeError, RecursionError, ValueError):
            continue  # a line cut by an interruption: its chunk is played again
        if not isinstance(r, dict):
            continue
        if r.get("record") == RECORD:
            header = header or r
        elif r.get("record") == "episode":
            records.append(r)
    return header, records


def settings_of(count: int, suite_seed: int, episodes: int, pomcp_episodes: int | None, seed: int, budget: int,
                sets: Sequence[str]) -> dict[str, Any]:
    """The settings a results file is about (its header's): a rerun with others is refused."""
    per_planner = {p: (pomcp_episodes or episodes) if p == "pomcp" else episodes for p in PLANNERS}
    return {"count": count, "suite_seed": suite_seed, "episodes": per_planner, "seed": seed, "budget": budget, "sets": list(sets)}


def check_settings(path: Path, header: dict[str, Any] | None, settings: dict[str, Any]) -> None:
    """Refuse to resume a results file of other settings."""
    if header is not None and {k: header.get(k) for k in settings} != settings:
        raise HexplanError(f"{path} holds a bench of other settings ({ {k: header.get(k) for k in settings} }); "
                           "use another --out or the same settings")


def chunks_to_play(rows: Sequence[dict[str, Any]], settings: dict[str, Any], done: Iterable[dict[str, Any]]) -> list[list]:
    """The episodes not yet in ``done``, as chunks of one arena and planner.

    Every planner's episode ``i`` on an arena has the same run seed and index, hence the same episode
    seed: the planners are compared on the same episodes.
    """
    from hexplan.components import Budget, EpisodeTask

    overrides = tuple(tuple(pair.split("=", 1)) for pair in settings["sets"])
    have = {(r["arena"], r["planner"], r["index"]) for r in done}
    chunks = []
    for row in rows:
        for planner in PLANNERS:
            todo = [EpisodeTask(row["path"], planner, Budget(branches=settings["budget"]), settings["seed"], i, overrides)
                    for i in range(settings["episodes"][planner]) if (row["arena"], planner, i) not in have]
            chunks.extend(todo[k:k + CHUNK] for k in range(0, len(todo), CHUNK))
    return chunks


def run_chunk(tasks: list) -> list[dict[str, Any]]:
    """A chunk's results, each tagged with its arena's name and index (the executors' worker function)."""
    from hexplan.sweep import run_chunk as run_episodes

    results = run_episodes(tasks)
    for task, r in zip(tasks, results):
        r["arena"] = Path(task.arena_path).stem
        r["index"] = task.index
        del r["decision_ms"]  # the bench needs outcomes; the times stay in the summary fields
    return results


def play(path: Path, chunks: Sequence[list], header: dict[str, Any] | None, settings: dict[str, Any], executor: Any,
         done: list[dict[str, Any]], on_chunk: Callable[[list[dict[str, Any]]], None] | None = None) -> None:
    """Play ``chunks`` through ``executor``, appending each finished chunk to ``path`` (and to ``done``).

    The header line is written first when the file has none. A Ctrl-C loses only the chunks in flight.
    """
    from hexplan.sweep import ResultsWriter

    writer = ResultsWriter(path)
    try:
        if header is None:
            writer.write([{"record": RECORD, **settings, "planners": list(PLANNERS)}])
        for results in executor.map(run_chunk, chunks):
            writer.write({"record": "episode", **r} for r in results)
            done.extend(results)
            if on_chunk:
                on_chunk(results)
    finally:
        writer.close()


def one_sided_worse(s_a: int, n_a: int, s_b: int, n_b: int) -> float:
    """p-value of "a survives less than b" for *independent* samples: Fisher's exact test, one-sided.

    1.0 when either is empty. Kept beside the paired test for reference (``p_worse_unpaired``): the
    suite's planners play the same episodes, which :func:`analyse` tests by McNemar's test instead.
    """
    if n_a == 0 or n_b == 0:
        return 1.0
    total, successes = n_a + n_b, s_a + s_b
    denominator = math.comb(total, n_a)
    tail = sum(math.comb(successes, x) * math.comb(total - successes, n_a - x)
               for x in range(max(0, successes - n_b), s_a + 1))
    return min(1.0, tail / denominator)


def pair_up(mine: Sequence[dict[str, Any]], base: Sequence[dict[str, Any]]) -> tuple[int, int, int]:
    """``(pairs, only mine survived, only base survived)`` over the episodes both played from the same seed.

    An episode index whose seeds differ (records of another run seed) is no pair: it is left out.
    """
    theirs = {r["index"]: r for r in base}
    pairs = only_mine = only_base = 0
    for r in mine:
        other = theirs.get(r["index"])
        if other is None or other.get("seed") != r.get("seed"):
            continue
        pairs += 1
        a, b = r["outcome"] == "goal", other["outcome"] == "goal"
        only_mine += a and not b
        only_base += b and not a
    return pairs, only_mine, only_base


def analyse(rows: list[dict[str, Any]], records: list[dict[str, Any]], stall_steps: int) -> dict[str, Any]:
    """Per-arena survival, intervals, timeouts, stalls and paired tests; the suite's gains and Holm's correction.

    Each planner other than the shortest path gets, per arena: ``gain`` (its survival minus the
    shortest path's), ``pairs`` and the discordant counts ``only_mine`` / ``only_base``, ``p_worse``
    (McNemar's exact one-sided p of "survives less than the shortest path", on the paired episodes),
    ``p_worse_holm`` (Holm-adjusted over the suite's arenas, this planner's family) and, for reference,
    ``p_worse_unpaired`` (Fisher's exact test as if the samples were independent).
    """
    from hexplan.stats import holm, mcnemar_exact, wilson_interval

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
            pairs, only_mine, only_base = pair_up(by.get((row["arena"], planner), []), by.get((row["arena"], BASELINE), []))
            mine.update(pairs=pairs, only_mine=only_mine, only_base=only_base,
                        p_worse=mcnemar_exact(only_mine, only_base, "less"),
                        p_worse_unpaired=one_sided_worse(mine["survived"], mine["n"], base["survived"], base["n"]),
                        gain=(mine["survival"] - base["survival"]) if mine["n"] and base["n"] else None)
        table.append(entry)
    suite: dict[str, Any] = {}
    for planner in PLANNERS[:-1]:
        tested = [e for e in table if e[planner]["pairs"]]
        for e, adjusted in zip(tested, holm([e[planner]["p_worse"] for e in tested])):
            e[planner]["p_worse_holm"] = adjusted
        for e in table:
            e[planner].setdefault("p_worse_holm", 1.0)
        gains = np.array([e[planner]["gain"] for e in table if e[planner]["gain"] is not None])
        if len(gains):
            mean = float(gains.mean())
            half = 1.96 * float(gains.std(ddof=1)) / math.sqrt(len(gains)) if len(gains) > 1 else math.inf
            suite[planner] = {
                "arenas": len(gains), "mean_gain": mean, "interval": [mean - half, mean + half], "tests": len(tested),
                "significantly_worse": [e["arena"] for e in tested if e[planner]["p_worse"] < ALPHA],
                "significantly_worse_holm": [e["arena"] for e in tested if e[planner]["p_worse_holm"] < ALPHA],
                "lowest_p": min(({"arena": e["arena"], "p": e[planner]["p_worse"], "p_holm": e[planner]["p_worse_holm"],
                                  "only_mine": e[planner]["only_mine"], "only_base": e[planner]["only_base"]} for e in tested),
                                key=lambda x: x["p"], default=None),
            }
    return {"arenas": table, "suite": suite, "stall_steps": stall_steps, "alpha": ALPHA,
            "test": "McNemar's exact test, one-sided (planner survives less than the shortest path), on the paired episodes; "
                    "Holm's correction over the suite's arenas, one family per planner"}


def command_line(count: int, suite_seed: int, episodes: int, pomcp_episodes: int | None, sets: Sequence[str], seed: int,
                 budget: int, out: Path) -> str:
    """The command that makes (or, with the records there, prints again) this report."""
    return (f"hexplan bench arenas --count {count} --suite-seed {suite_seed} --episodes {episodes} "
            + (f"--pomcp-episodes {pomcp_episodes} " if pomcp_episodes else "")
            + "".join(f"--set {pair} " for pair in sets)
            + f"--seed {seed} --budget {budget} --out {out}")


def survival_text(p: dict[str, Any]) -> str:
    """A planner's survival on an arena with its interval, ``0.66 [0.56, 0.75]`` (``-`` without episodes)."""
    if not p["n"]:
        return "-"
    lo, hi = p["interval"]
    return f"{p['survival']:.2f} [{lo:.2f}, {hi:.2f}]"


def markdown(report: dict[str, Any], command: str) -> str:
    """The results table and suite summary as Markdown (for ``docs/``)."""
    lines = [
        "| arena | family | R | density | rules | speed | LPPO (centrality, select, options) | shortest path | TLPPO | POMCP | "
        "TLPPO − SP | only SP / only TLPPO | p (TLPPO < SP) | Holm | timeouts T/P/S | stalls T/P/S |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in report["arenas"]:
        t, p, s = e["tlppo"], e["pomcp"], e[BASELINE]
        gain = f"{t['gain']:+.2f}" if t.get("gain") is not None else "-"
        lines.append(
            f"| {e['arena']} | {e['family']} | {e['radius']} | {e['density']:.2f} | {e['rules']} | {e['speed']:.1f} | "
            f"{e['centrality']}, {e['select']}, {e['options']} | {survival_text(s)} | {survival_text(t)} | {survival_text(p)} | {gain} | "
            f"{t['only_base']} / {t['only_mine']} | {t['p_worse']:.3f} | {t['p_worse_holm']:.3f} | "
            f"{t['timeouts']}/{p['timeouts']}/{s['timeouts']} | {t['stalls']}/{p['stalls']}/{s['stalls']} |")
    out = ["<!-- made by: " + command + " -->", "", *lines, ""]
    alpha = report.get("alpha", ALPHA)
    for planner, label in (("tlppo", "TLPPO"), ("pomcp", "POMCP")):
        s = report["suite"].get(planner)
        if s:
            lo, hi = s["interval"]
            raw = ", ".join(s["significantly_worse"]) or "none"
            adjusted = ", ".join(s["significantly_worse_holm"]) or "none"
            out.append(f"- {label}: mean gain over the shortest path {s['mean_gain']:+.3f} (95% interval [{lo:+.3f}, {hi:+.3f}], "
                       f"{s['arenas']} arenas). Significantly worse than the shortest path at {alpha:g}, raw p: "
                       f"{len(s['significantly_worse'])} ({raw}); after Holm's correction over {s['tests']} arenas: "
                       f"{len(s['significantly_worse_holm'])} ({adjusted}).")
    out.append("- p: McNemar's exact test, one-sided (TLPPO survives less than the shortest path), on the episodes both played "
               "from the same seeds: binomial on the episodes only one of the two survived (only SP / only TLPPO). "
               "Holm: that p adjusted by Holm's step-down correction over the suite's arenas.")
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
