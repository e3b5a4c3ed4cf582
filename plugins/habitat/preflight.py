"""``hexplan habitat check``: what to know before a robot moves, found without moving it.

Each service must answer ``!ping`` within the timeout; tracking must deliver steps of both agents for
``seconds``, from which the frame rate and the share of frames lost are estimated. When the prey port is
``hexplan habitat guard`` (its ``!manifest`` lists ``status``), the guard is asked whether the prey
controller behind it answers, so the whole path from the agent to the robot is checked; and whether
another agent holds the guard. Nothing is sent to a controller but ``!ping``.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from hexplan_plugins.habitat._wire import Connection, WireError, load_json
from hexplan_plugins.habitat.transport import parse_step


def preflight(host: str, ports: dict[str, int], seconds: float, timeout: float) -> dict[str, Any]:
    report: dict[str, Any] = {"host": host, "services": {}}
    for name, port in ports.items():
        t0 = time.perf_counter()
        try:
            conn = Connection.connect(host, port, timeout, name=f"check-{name}")
            try:
                answer = conn.request("!ping", timeout=timeout)
                report["services"][name] = {"port": port, "answers": answer.body == "success",
                                            "ms": round((time.perf_counter() - t0) * 1000.0, 3)}
                if name == "prey":
                    report["services"][name].update(_behind_guard(conn, timeout))
            finally:
                conn.close()
        except WireError as exc:
            report["services"][name] = {"port": port, "answers": False, "error": str(exc)}
    frames: dict[str, list[int]] = {"prey": [], "predator": []}
    last: dict[str, Any] = {}
    lock = threading.Lock()

    def on_step(message) -> None:
        step = parse_step(message.body)
        if step is not None and step["agent"] in frames:
            with lock:
                frames[step["agent"]].append(step["frame"])
                last[step["agent"]] = {"x": step["x"], "y": step["y"], "rotation": step["rotation"], "time_stamp": step["time_stamp"]}

    tracking: dict[str, Any] = {}
    if report["services"].get("tracking", {}).get("answers"):
        try:
            conn = Connection.connect(host, ports["tracking"], timeout, on_message=on_step, name="check-tracking")
            conn.request("!subscribe", timeout=timeout)
            time.sleep(seconds)
            conn.close()
        except WireError as exc:
            tracking["error"] = str(exc)
        with lock:
            for agent, seen in frames.items():
                span = max(seen) - min(seen) + 1 if seen else 0
                tracking[agent] = {"steps": len(seen), "frames_per_s": round(len(seen) / seconds, 1),
                                   "lost": round(1 - len(set(seen)) / span, 4) if span else None, "last": last.get(agent)}
    report["tracking"] = tracking
    prey = report["services"].get("prey", {})
    report["ok"] = all(s.get("answers") for s in report["services"].values()) and \
        all(tracking.get(a, {}).get("steps", 0) > 0 for a in ("prey", "predator")) and \
        prey.get("prey_controller", True) is True and prey.get("agent") is None
    return report


def _behind_guard(conn: Connection, timeout: float) -> dict[str, Any]:
    """If ``conn`` is the guard: whether the prey controller behind it answers, and whether an agent holds it."""
    try:
        routes = {r.get("pattern") for r in load_json(conn.request("!manifest", timeout=timeout).body) if isinstance(r, dict)}
    except (WireError, ValueError, TypeError, AttributeError):
        return {"guard": False}  # no manifest: the prey controller itself
    if "status" not in routes:
        return {"guard": False}
    try:
        state = load_json(conn.request("status", timeout=2 * timeout + 0.5).body)  # the guard asks the controller in turn
    except (WireError, ValueError):
        state = None
    if not isinstance(state, dict):
        return {"guard": True, "prey_controller": False, "error": "the guard gave no status"}
    out: dict[str, Any] = {"guard": True, "prey_controller": state.get("prey_controller") is True, "agent": None}
    if state.get("agent") == "another":
        out["agent"] = "another agent holds the guard"
    if not out["prey_controller"]:
        out["error"] = "the prey controller behind the guard does not answer"
    return out
