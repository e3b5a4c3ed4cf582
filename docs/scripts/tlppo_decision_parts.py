"""Where a TLPPO decision's time goes: the median microseconds of ``decide()`` and of what it calls.

Plays episodes by the agent loop with timers around ``decide()``, the root's set-up (``_root``), the
belief's ``sample`` and the kernels a decision calls (the search, the choice, and those of tree reuse
where the code has them), and prints each one's median per call. Run it in two checkouts, interleaved,
to compare them: ``hexplan bench planners`` times whole decisions only.

    python docs/scripts/tlppo_decision_parts.py 21_05.yaml -b 100 -n 30 --set lppo.depth=3
"""

from __future__ import annotations

import argparse
import time
from types import SimpleNamespace

import numpy as np

from hexplan.agent import Agent, Session
from hexplan.arena import load_arena, parse_overrides

KERNELS = ("search", "choose", "carry_walking", "copy_subtree", "reroot_walking", "reroot_at", "set_root")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("arena")
    parser.add_argument("-b", "--budget", type=int, default=100)
    parser.add_argument("-n", "--episodes", type=int, default=30)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    overrides = parse_overrides(args.set)
    session = Session(load_arena(args.arena, overrides), "tlppo", args.budget, overrides=overrides)
    planner = session.planner
    calls: dict[str, list[float]] = {}

    def timed(owner, name: str) -> None:
        inner = getattr(owner, name)

        def call(*a, **k):
            t = time.perf_counter()
            out = inner(*a, **k)
            calls.setdefault(name, []).append(time.perf_counter() - t)
            return out

        setattr(owner, name, call)

    # the kernels module's functions, on a copy that the timers can wrap
    planner.kernels = SimpleNamespace(**{n: getattr(planner.kernels, n) for n in dir(planner.kernels) if not n.startswith("__")})
    for name in KERNELS:
        if hasattr(planner.kernels, name):
            timed(planner.kernels, name)
    timed(planner, "decide")
    timed(planner, "_root")
    timed(session.belief, "sample")
    agent = Agent(session.problem, planner, session.belief, session.transport, session.budget)
    try:
        agent.run_episode(0, args.seed)  # loads the kernels: not timed
        calls.clear()
        for i in range(1, args.episodes + 1):
            agent.run_episode(i, args.seed)
    finally:
        session.close()
    print(f"{len(calls.get('decide', []))} decisions; median per call:")
    for name, times in calls.items():
        print(f"  {name:14s} {np.median(times) * 1e6:8.1f} us  ({len(times)} calls)")


if __name__ == "__main__":
    main()
