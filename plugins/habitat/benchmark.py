"""``hexplan bench habitat``: the time from a tracking frame to the command it leads to, measured outside
the agent's process, and survival, in the fake habitat behind the lab's own servers; optionally beside
``sim-realtime`` on the same arena.

The agent runs as its own process (``hexplan run -t habitat``). Relays in the bench's process
(:mod:`._tap`) stand between the tracking service and the agent, the agent and the guard, and the
guard and the prey controller, and note when each prey frame is handed to the agent, when each
destination leaves it, and when the guard has passed it on, all on the bench's clock. The agent's log
names, for each decision, the frame it was decided on, its command's id and the planner's ``decide()``
time (``ms``), so that:

- ``frame_to_command_ms``: the frame handed to the agent -> its command out of the agent (outside);
- ``over_decide_ms``: the same less ``decide()``: what the agent adds (the observation, the belief's
  update, the send), the figure with the 5 ms target at p99;
- ``guard_hop_ms``: the command out of the agent -> out of the guard to the prey controller;
- ``in_process``: the agent's own figures from its log (``sent_ms``, and less ``decide()``), to compare.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from hexplan.errors import HexplanError
from hexplan.stats import percentile


def _pct(xs: list[float]) -> dict[str, Any]:
    return {"n": len(xs), "p50": _r(percentile(xs, 50)), "p99": _r(percentile(xs, 99)), "max": _r(max(xs) if xs else None)}


def _r(x: float | None) -> float | None:
    return None if x is None else round(x, 3)


def latency(records: list[dict[str, Any]], frames: dict[int, int], commands: dict[str, int],
            sent: list[tuple[int, str]], hops: list[tuple[int, str]]) -> dict[str, Any]:
    """Percentiles from the relays' times (nanoseconds) and the agent's log (see the module docstring)."""
    outside, over, own, own_over = [], [], [], []
    for r in records:
        tracking = r.get("tracking") or {}
        if r.get("type") != "step" or r.get("stale") or "command" not in tracking:
            continue
        if tracking.get("sent_ms") is not None:
            own.append(tracking["sent_ms"])
            own_over.append(tracking["sent_ms"] - r["ms"])
        frame, command = frames.get(tracking.get("frame")), commands.get(tracking["command"])
        if frame is None or command is None or command < frame:
            continue
        ms = (command - frame) / 1e6
        outside.append(ms)
        over.append(ms - r["ms"])
    hop, k = [], 0
    for t, body in sent:  # the guard passes destinations on in the order they came
        while k < len(hops) and hops[k][1] != body:
            k += 1
        if k == len(hops):
            break
        hop.append((hops[k][0] - t) / 1e6)
        k += 1
    return {"decisions": len(outside), "frame_to_command_ms": _pct(outside), "over_decide_ms": _pct(over),
            "guard_hop_ms": _pct(hop), "in_process": {"frame_to_sent_ms": _pct(own), "over_decide_ms": _pct(own_over)}}


def _faults(results: list[dict[str, Any]]) -> dict[str, int]:
    total: dict[str, int] = {}
    for r in results:
        for k, v in (r.get("faults") or {}).items():
            total[k] = total.get(k, 0) + int(v)
    return total


def run_bench(arena: Path, planner: str, budget: int, episodes: int, seed: int, time_scale: float, belief: str,
              compare: bool, workdir: Path, sets: list[str]) -> dict[str, Any]:
    from hexplan.agent import Session, summarize
    from hexplan.arena import parse_overrides
    from hexplan_plugins.habitat._tap import Tap
    from hexplan_plugins.habitat.bench import Habitat, free_ports, read_bounded

    overrides = parse_overrides(sets)
    workdir.mkdir(parents=True, exist_ok=True)
    log = workdir / "habitat.jsonl"
    frames: dict[int, int] = {}
    commands: dict[str, int] = {}
    sent: list[tuple[int, str]] = []
    hops: list[tuple[int, str]] = []

    def on_frame(part: dict, ns: int) -> None:
        if part.get("header") == "prey_step" and part.get("parts", 1) == 1:
            try:
                frame = json.loads(part["body"])["frame"]
            except (ValueError, KeyError, TypeError):
                return
            frames.setdefault(frame, ns)

    def on_command(part: dict, ns: int) -> None:
        if part.get("header") == "set_destination":
            commands[str(part.get("id"))] = ns
            sent.append((ns, str(part.get("body"))))

    def on_hop(part: dict, ns: int) -> None:
        if part.get("header") == "set_destination":
            hops.append((ns, str(part.get("body"))))

    names = ("tracking", "experiment", "guard", "prey", "predator")
    ports = dict(zip(names, free_ports(5)))
    taps = [Tap(ports["tracking"], down=on_frame), Tap(ports["guard"], up=on_command), Tap(ports["prey"], up=on_hop)]
    try:
        with Habitat(arena, workdir, time_scale=time_scale, seed=seed, fake_flags=tuple(f"--set={s}" for s in sets),
                     ports=ports, guard_prey_port=taps[2].port) as habitat:
            opts = {"tracking_port": taps[0].port, "experiment_port": ports["experiment"], "prey_port": taps[1].port,
                    "time_scale": time_scale}
            args = [sys.executable, "-P", "-m", "hexplan", "run", str(arena), "-p", planner, "-b", str(budget), "-f", belief,
                    "-n", str(episodes), "--seed", str(seed), "-t", "habitat", *(f"-O{k}={v}" for k, v in opts.items()),
                    *(f"--set={s}" for s in sets), "--log", str(log), "--quiet", "--json"]
            limit = 120.0 + episodes * (40.0 / time_scale + 30.0)
            try:
                agent = subprocess.run(args, capture_output=True, text=True, timeout=limit, env={**os.environ})
            except subprocess.TimeoutExpired:
                raise HexplanError(f"the agent did not finish {episodes} episodes within {limit:.0f} s") from None
            reports = habitat.stop()
    finally:
        for tap in taps:
            tap.close()
    lines = [line for line in agent.stdout.splitlines() if line.startswith("{")]
    if not lines:
        raise HexplanError(f"the agent (hexplan run) failed with status {agent.returncode}: " + agent.stderr.strip()[-1500:])
    run = json.loads(lines[-1])
    records = [json.loads(line) for line in read_bounded(log).splitlines()]
    results = [r for r in records if r.get("type") == "end"]
    report: dict[str, Any] = {
        "arena": str(arena), "planner": planner, "budget": budget, "episodes": episodes, "seed": seed, "time_scale": time_scale,
        "workdir": str(workdir), "agent_exit": agent.returncode,
        "habitat": {**{k: run[k] for k in ("episodes", "survived", "survival", "interval", "captures", "timeouts", "interrupted",
                                           "decisions", "ms_p50", "ms_p99", "ms_max") if k in run},
                    "faults": _faults(results), "latency": latency(records, frames, commands, sent, hops)},
        "fake": reports.get("fake habitat", {}).get("counts", {}), "guard": reports.get("prey guard", {}).get("guard", {}),
    }
    if compare:
        with Session(arena, planner, budget, filter=belief, transport="sim-realtime", transport_options={"time_scale": time_scale},
                     overrides=overrides) as session:
            rt = session.play(seed, range(episodes), log=workdir / "sim-realtime.jsonl")
        report["sim-realtime"] = {**summarize(rt), "faults": _faults(rt)}
        report["sim-realtime"].pop("confidence", None)
    return report


def describe(report: dict[str, Any]) -> str:
    """The bench's report for people: survival, then the latencies (ms, p50 / p99 / max)."""
    h = report["habitat"]
    lat = h["latency"]

    def row(name: str, p: dict[str, Any]) -> str:
        cells = " / ".join("n/a" if p[k] is None else f"{p[k]:.2f}" for k in ("p50", "p99", "max"))
        return f"  {name:<46} {cells}   ({p['n']})"

    lo, hi = h.get("interval", [float("nan")] * 2)
    lines = [f"habitat bench: {report['arena']}, {report['planner']} at {report['budget']} branches, {report['episodes']} episodes, "
             f"seed {report['seed']}, time scale {report['time_scale']:g}",
             f"survival {h.get('survival', float('nan')):.3f} ({h.get('survived')}/{h.get('episodes')}), 95% [{lo:.3f}, {hi:.3f}]; "
             f"captures {h.get('captures')}, timeouts {h.get('timeouts')}, interrupted {h.get('interrupted')}",
             "latency, ms: p50 / p99 / max (count), measured outside the agent's process",
             row("frame handed to the agent -> command out", lat["frame_to_command_ms"]),
             row("... less decide() (target: p99 <= 5)", lat["over_decide_ms"]),
             row("guard's hop (agent -> prey controller)", lat["guard_hop_ms"]),
             "the agent's own figures (its log):",
             row("frame's arrival -> command sent", lat["in_process"]["frame_to_sent_ms"]),
             row("... less decide()", lat["in_process"]["over_decide_ms"])]
    faults = {k: v for k, v in h["faults"].items() if v}
    if faults:
        lines.append("faults: " + ", ".join(f"{k} {v}" for k, v in sorted(faults.items())))
    if "sim-realtime" in report:
        s = report["sim-realtime"]
        lines.append(f"sim-realtime: survival {s['survival']:.3f} ({s['survived']}/{s['episodes']}), captures {s['captures']}")
    lines.append(f"files: {report['workdir']}")
    return "\n".join(lines)
