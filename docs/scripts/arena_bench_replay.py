"""Are stored arena-bench records current? Replay a sample of them on this code and compare each episode.

Use: python docs/scripts/arena_bench_replay.py docs/results/arena-bench.jsonl.gz ARENAS_DIR
(ARENAS_DIR: where the suite's arena files are written, e.g. the bench's --arenas-dir). Replays
episodes 0, 10, ..., 90 of the shortest path and 0, 50 of TLPPO and 0, 49 of POMCP on every arena and
prints, per planner, how many come out the same (seed, outcome, steps, final cells) and which differ.
"""
import sys
from pathlib import Path

from hexplan.bench import arenas as bench
from hexplan.components import Budget, EpisodeTask
from hexplan.sweep import run_chunk

header, records = bench.read_results(Path(sys.argv[1]))
rows = bench.prepare_suite(header["count"], header["suite_seed"], Path(sys.argv[2]))
stored = {(r["arena"], r["planner"], r["index"]): r for r in records}
overrides = tuple(tuple(p.split("=", 1)) for p in header["sets"])
sample = {"shortest-path": range(0, 100, 10), "tlppo": range(0, 100, 50), "pomcp": range(0, 50, 49)}
keys = ("seed", "outcome", "steps", "prey", "predator")
for planner, indices in sample.items():
    same = differ = 0
    for row in rows:
        tasks = [EpisodeTask(row["path"], planner, Budget(branches=header["budget"]), header["seed"], i, overrides) for i in indices]
        for task, now in zip(tasks, run_chunk(tasks)):
            old = stored[(row["arena"], planner, task.index)]
            if all(old[k] == now[k] for k in keys):
                same += 1
            else:
                differ += 1
                print("differs", row["arena"], planner, task.index, {k: (old[k], now[k]) for k in keys if old[k] != now[k]}, flush=True)
    print(f"{planner}: {same} the same, {differ} different", flush=True)
