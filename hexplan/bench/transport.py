"""What ``hexplan bench transport`` measures: the Zenoh link's overhead per decision, and deadlines kept in real time.

Three measurements, printed (never asserted by the tests):

1. **overhead**: a rig emulator in a second process in ``--lockstep`` mode (it steps as soon as a
   command arrives), and the ``zenoh`` transport's ``act()`` timed around it: command encoded and
   published, received, validated and applied by the rig, tracking encoded, published, received,
   validated and turned into an observation. p50/p99 over ``--decisions`` (target p99 <= 5 ms).
2. **sim-realtime**: TLPPO at ``--branches`` with the anytime deadline, on the world's clock at real
   speed: deadline misses over ``--decisions`` decisions (target 0 at 150 ms).
3. **zenoh**: the same against the rig emulator on its own clock, over Zenoh.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q)) if values else float("nan")


def overhead(arena: Path, decisions: int) -> dict[str, Any]:
    from hexplan import Decision, load_arena
    from hexplan.assemble import make_problem
    from hexplan_plugins.transports._rig_process import RigProcess
    from hexplan_plugins.transports.zenoh import ZenohParams, ZenohTransport

    rig = RigProcess(arena, "--lockstep")
    try:
        problem = make_problem(load_arena(arena))
        transport = ZenohTransport(problem, ZenohParams(connect=rig.endpoint, stale_ms=5000.0))
        world = problem.world
        times: list[float] = []
        episode = 0
        try:
            while len(times) < decisions:
                obs = transport.start_episode(episode, seed=episode)
                episode += 1
                while not obs.done and len(times) < decisions:
                    cell = int(world.next_hop[obs.prey, world.goal])
                    t0 = time.perf_counter()
                    obs = transport.act(Decision(cell=cell))
                    times.append((time.perf_counter() - t0) * 1000.0)
        finally:
            transport.close()
    finally:
        rig.stop()
    return {"decisions": len(times), "episodes": episode, "p50_ms": round(_pct(times, 50), 4),
            "p99_ms": round(_pct(times, 99), 4), "max_ms": round(max(times), 4)}


def deadlines(arena: Path, transport: str, branches: int, decisions: int, options: dict[str, Any]) -> dict[str, Any]:
    from hexplan.agent import Session

    period_ms = None
    results: list[dict[str, Any]] = []
    with Session(arena, "tlppo", branches, transport=transport, transport_options=options) as session:
        period_ms = 1000.0 * session.problem.arena.spacing / session.problem.arena.prey.speed_mps
        index = 0
        while sum(r["decisions"] for r in results) < decisions:
            # each play() warms the planner up before its episode (Session.play on a real-time transport)
            results.extend(session.play(seed=0, indices=[index]))
            index += 1
    misses = sum(int(r["faults"].get("deadline_misses", r["faults"].get("rig_deadline_misses", 0))) for r in results)
    late = sum(int(r["faults"].get("late_decisions", 0)) for r in results)
    times = [t for r in results for t in r["decision_ms"]]
    outcomes: dict[str, int] = {}
    for r in results:
        outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
    return {"transport": transport, "branches": branches, "period_ms": round(period_ms, 2), "decisions": len(times),
            "episodes": len(results), "deadline_misses": misses, "late_decisions": late,
            "decision_p50_ms": round(_pct(times, 50), 3), "decision_p99_ms": round(_pct(times, 99), 3),
            "decision_max_ms": round(max(times), 3) if times else None, "outcomes": outcomes}
