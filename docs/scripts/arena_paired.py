"""TLPPO against the shortest path on a ``hexplan bench arenas`` results file, episode by episode.

The suite's planners play the same seeded episodes, so each arena's comparison is paired: McNemar's
exact test (a one-sided binomial test on the discordant episodes: "TLPPO survives less"), Holm's
correction over the arenas, and the mean gain over the suite with a 95% interval (normal, over arenas).
Several files (``--out`` of runs with different ``--set``) may be compared in one table; a second
file's TLPPO may also be paired with the first's (``--against``), episode for episode.

    python docs/scripts/arena_paired.py bench-a.jsonl bench-b.jsonl [--against]
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
from scipy.stats import binomtest


def outcomes(path: str) -> dict[str, dict[tuple[str, int], bool]]:
    """Per planner: (arena, episode index) -> survived."""
    out: dict[str, dict[tuple[str, int], bool]] = {}
    with open(path, encoding="utf-8") as f:
        for line in f:
            try:
                r = json.loads(line)
            except ValueError:
                continue
            if isinstance(r, dict) and r.get("record") == "episode":
                out.setdefault(r["planner"], {})[(r["arena"], int(r["index"]))] = r["outcome"] == "goal"
    return out


def holm(p: list[float]) -> list[float]:
    """Holm's step-down adjusted p-values."""
    order = np.argsort(p)
    adjusted = np.empty(len(p))
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(p) - rank) * p[i]))
        adjusted[i] = running
    return adjusted.tolist()


def compare(mine: dict, base: dict) -> dict:
    arenas = sorted({a for a, _ in mine} & {a for a, _ in base})
    gains, ps = [], []
    for arena in arenas:
        keys = [k for k in mine if k[0] == arena and k in base]
        worse = sum(1 for k in keys if base[k] and not mine[k])
        better = sum(1 for k in keys if mine[k] and not base[k])
        ps.append(binomtest(worse, worse + better, 0.5, alternative="greater").pvalue if worse + better else 1.0)
        gains.append((sum(mine[k] for k in keys) - sum(base[k] for k in keys)) / len(keys))
    g = np.array(gains)
    half = 1.96 * g.std(ddof=1) / math.sqrt(len(g))
    adj = holm(ps)
    lowest = int(np.argmin(ps))
    return {"arenas": len(arenas), "gain": float(g.mean()), "interval": (float(g.mean() - half), float(g.mean() + half)),
            "worse": [a for a, q in zip(arenas, adj) if q < 0.05], "lowest": (arenas[lowest], ps[lowest], adj[lowest]),
            "episodes": len(mine)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--against", action="store_true", help="also pair each file's TLPPO with the first file's")
    a = ap.parse_args()
    runs = [outcomes(p) for p in a.files]
    print("| file | TLPPO episodes | mean gain over the shortest path | 95% interval | arenas worse (McNemar, Holm, 5%) | lowest p (raw, Holm) |")
    print("|---|---|---|---|---|---|")
    for path, run in zip(a.files, runs):
        c = compare(run["tlppo"], run["shortest-path"])
        name, p, q = c["lowest"]
        print(f"| {path} | {c['episodes']} | {c['gain']:+.3f} | [{c['interval'][0]:+.3f}, {c['interval'][1]:+.3f}] | "
              f"{', '.join(c['worse']) or 'none'} | {name}: {p:.3g}, {q:.3g} |")
    if a.against:
        for path, run in zip(a.files[1:], runs[1:]):
            c = compare(run["tlppo"], runs[0]["tlppo"])
            name, p, q = c["lowest"]
            print(f"{path} against {a.files[0]}: mean {c['gain']:+.3f} [{c['interval'][0]:+.3f}, {c['interval'][1]:+.3f}], "
                  f"worse (Holm): {', '.join(c['worse']) or 'none'}; lowest {name} p {p:.3g} (Holm {q:.3g})")


if __name__ == "__main__":
    main()
