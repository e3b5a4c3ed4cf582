"""Measure the lab POMCP's final UCB1 choice at 1,000 branches: how far apart are the root values, and which move does it pick?

Plays episodes of the lab's POMCP (profile lab-2022 for the planner and the belief) on 21_05 under
the lab's rules, and at every decision of the lab search reads the root's edges (visits n, value q):
the spread of the values, and whether UCB1's pick is the least tried, the most visited or the best valued.

Use: python docs/scripts/lab_ucb1_choice.py 21_05.yaml 20   (the imported world, episodes of run seed 2026)
"""
import json
import sys

import numpy as np

from hexplan.agent import run_episodes
from hexplan.arena import parse_overrides
from hexplan_plugins.planners import _lab

rows = []
original = _lab.LabSearch.decide


def recording(self, observation, belief, budget, rng):
    d = original(self, observation, belief, budget, rng)
    e0, m = self.tree.root()
    if m >= 2 and "option" in d.info:
        a = self.tree.a
        n = a["edge_n"][e0:e0 + m].copy()
        q = a["edge_q"][e0:e0 + m].copy()
        targets = a["edge_target"][e0:e0 + m]
        picked = int(np.flatnonzero(targets == d.info["option"])[0])
        visited = n > 0
        qs = np.sort(q[visited])[::-1]
        rows.append({"m": int(m), "unvisited": int((~visited).sum()), "spread": float(qs[0] - qs[-1]) if len(qs) > 1 else 0.0,
                     "gap12": float(qs[0] - qs[1]) if len(qs) > 1 else 0.0,
                     "least_tried": bool(n[picked] == n.min()), "most_visited": bool(n[picked] == n.max()),
                     "best_value": bool(visited[picked] and q[picked] == q[visited].max()),
                     "value_rank": int((q[visited] > q[picked]).sum()) if visited[picked] else -1})
    return d


_lab.LabSearch.decide = recording
arena = sys.argv[1] if len(sys.argv) > 1 else "21_05.yaml"
episodes = int(sys.argv[2]) if len(sys.argv) > 2 else 20
lab = [("lppo.depth", "3"), ("plugins.pomcp.profile", "lab-2022"), ("plugins.particle.profile", "lab-2022")]

results = run_episodes(arena, "pomcp", 1000, seed=2026, episodes=episodes, overrides=parse_overrides(f"{k}={v}" for k, v in lab))
spread = np.array([r["spread"] for r in rows]); gap = np.array([r["gap12"] for r in rows])
ms = np.array([r["m"] for r in rows])
summary = {
    "episodes": episodes, "survived": sum(r["outcome"] == "goal" for r in results), "decisions": len(rows),
    "moves_median": float(np.median(ms)),
    "spread_median": float(np.median(spread)), "spread_p90": float(np.percentile(spread, 90)),
    "gap_best_second_median": float(np.median(gap)),
    "picked_least_tried": float(np.mean([r["least_tried"] for r in rows])),
    "picked_most_visited": float(np.mean([r["most_visited"] for r in rows])),
    "picked_best_value": float(np.mean([r["best_value"] for r in rows])),
    "chance_1_over_moves": float(np.mean(1.0 / ms)),
    "picked_value_rank_hist": np.bincount([r["value_rank"] for r in rows if r["value_rank"] >= 0]).tolist(),
}
print(json.dumps(summary, indent=1))
