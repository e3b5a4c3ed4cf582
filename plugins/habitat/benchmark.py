"""``hexplan habitat bench``: latency from a tracking frame to the destination sent, and survival, in the
fake habitat behind the lab's own servers; optionally beside ``sim-realtime`` on the same arena.

Latency comes from the episode log: a step record's ``tracking.sent_ms`` is the time from the arrival
of the frame that made the previous decision due to that decision's ``set_destination`` leaving this
process, and the previous record's ``ms`` and ``update_ms`` are the planner's decision and the belief
update in between. What is left is the transport's own share (``transport_ms``: the frame's arrival
to the observation handed over, ``handover_ms``, plus ``act()`` to the destination sent, ``send_ms``)
and the agent loop's own work (the belief summary and the log record).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hexplan.stats import percentile


def latency(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Percentiles of frame -> destination sent, and of what is left over the planner (and the belief update)."""
    total, over_planner, over_both, transport = [], [], [], []
    previous: dict[int, dict[str, Any]] = {}
    for r in records:
        if r.get("type") != "step":
            continue
        before = previous.get(r["episode"])
        sent = (r.get("tracking") or {}).get("sent_ms")
        if before is not None and sent is not None and not before.get("stale"):
            total.append(sent)
            over_planner.append(sent - before["ms"])
            over_both.append(sent - before["ms"] - before.get("update_ms", 0.0))
            handover = (before.get("tracking") or {}).get("handover_ms")
            if handover is not None:
                transport.append(handover + r["tracking"]["send_ms"])
        previous[r["episode"]] = r

    def pct(xs: list[float]) -> dict[str, Any]:
        return {"p50": _r(percentile(xs, 50)), "p99": _r(percentile(xs, 99)), "max": _r(max(xs) if xs else None)}

    return {"decisions": len(total), "frame_to_sent_ms": pct(total), "over_planner_ms": pct(over_planner),
            "over_planner_and_belief_ms": pct(over_both), "transport_ms": pct(transport)}


def _r(x: float | None) -> float | None:
    return None if x is None else round(x, 3)


def _faults(results: list[dict[str, Any]]) -> dict[str, int]:
    total: dict[str, int] = {}
    for r in results:
        for k, v in r["faults"].items():
            total[k] = total.get(k, 0) + int(v)
    return total


def run_bench(arena: Path, planner: str, budget: int, episodes: int, seed: int, time_scale: float, belief: str,
              compare: bool, workdir: Path, sets: list[str]) -> dict[str, Any]:
    from hexplan.agent import Session, summarize
    from hexplan.arena import parse_overrides
    from hexplan_plugins.habitat.bench import Habitat, read_bounded

    overrides = parse_overrides(sets)
    workdir.mkdir(parents=True, exist_ok=True)
    log = workdir / "habitat.jsonl"
    with Habitat(arena, workdir, time_scale=time_scale, seed=seed, fake_flags=tuple(f"--set={s}" for s in sets)) as habitat:
        with Session(arena, planner, budget, filter=belief, transport="habitat", transport_options=habitat.options,
                     overrides=overrides) as session:
            results = session.play(seed, range(episodes), log=log)
        reports = habitat.stop()
    records = [json.loads(line) for line in read_bounded(log).splitlines()]
    report: dict[str, Any] = {
        "arena": str(arena), "planner": planner, "budget": budget, "episodes": episodes, "seed": seed, "time_scale": time_scale,
        "workdir": str(workdir), "habitat": {**summarize(results), "faults": _faults(results), "latency": latency(records)},
        "fake": reports.get("fake habitat", {}).get("counts", {}), "guard": reports.get("prey guard", {}).get("guard", {}),
    }
    if compare:
        with Session(arena, planner, budget, filter=belief, transport="sim-realtime", transport_options={"time_scale": time_scale},
                     overrides=overrides) as session:
            rt = session.play(seed, range(episodes), log=workdir / "sim-realtime.jsonl")
        report["sim-realtime"] = {**summarize(rt), "faults": _faults(rt)}
    for side in ("habitat", "sim-realtime"):
        if side in report:
            report[side].pop("confidence", None)
    return report
