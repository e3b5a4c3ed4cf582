"""Breakdowns of an arena-bench report: mean gain by options rule, family and density bin, the suite's tests.

Use: hexplan bench arenas ... --json > report.json; python docs/scripts/arena_bench_breakdown.py report.json
"""
import json
import sys

import numpy as np

r = json.load(open(sys.argv[1]))
A = r["arenas"]
for planner in ("tlppo", "pomcp"):
    g = lambda sel: float(np.mean([e[planner]["gain"] for e in A if sel(e) and e[planner]["gain"] is not None]))
    print(planner, "by options:", {o: round(g(lambda e, o=o: e["options"] == o), 3) for o in ("unblocked", "visible")})
    print(planner, "by family:", {f: round(g(lambda e, f=f: e["family"] == f), 3) for f in sorted({e["family"] for e in A})})
    bins = [(0.0, 0.1), (0.1, 0.15), (0.1, 0.2), (0.2, 0.3), (0.3, 1.0)]
    print(planner, "by density:", {f"{lo}-{hi}": (round(g(lambda e, lo=lo, hi=hi: lo <= e["density"] < hi), 3), sum(lo <= e["density"] < hi for e in A)) for lo, hi in bins})
    s = r["suite"][planner]
    print(planner, "suite:", {k: v for k, v in s.items()})
    print(planner, "timeouts", sum(e[planner]["timeouts"] for e in A), "stalls", sum(e[planner]["stalls"] for e in A), "episodes", sum(e[planner]["n"] for e in A))
print("SP timeouts", sum(e["shortest-path"]["timeouts"] for e in A))
for name in ("bench-039-blobs", "bench-021-walls", "bench-051-walls"):
    e = next(x for x in A if x["arena"] == name)
    t = e["tlppo"]
    print(name, "SP", e["shortest-path"]["survival"], "T", t["survival"], "only SP/T", t["only_base"], t["only_mine"], "p", round(t["p_worse"], 4), "holm", round(t["p_worse_holm"], 3), "fisher", round(t["p_worse_unpaired"], 3))
