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


def preflight(host: str, ports: dict[str, int], seconds: float, timeout: float, probe: bool = False) -> dict[str, Any]:
    """The pre-flight report (``ok`` and what each service answered). ``probe``: also ask the prey and
    predator controllers for their ``!manifest`` (what ``set_destination`` takes) and send the prey
    controller a ``stop`` (a robot at rest stays at rest), for the rig's first session."""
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
                if probe and name in ("prey", "predator"):
                    report["services"][name]["manifest"] = _manifest(conn, timeout)
                if probe and name == "prey":
                    try:
                        report["services"][name]["stop"] = conn.request("stop", "", timeout=timeout).body
                    except WireError as exc:
                        report["services"][name]["stop"] = f"no answer ({exc})"
            finally:
                conn.close()
        except WireError as exc:
            report["services"][name] = {"port": port, "answers": False, "error": str(exc)}
    frames: dict[str, list[int]] = {"prey": [], "predator": []}
    last: dict[str, Any] = {}
    lock = threading.Lock()

    clocks: dict[str, list[tuple[float, float]]] = {"prey": [], "predator": []}  # (arrival, time stamp)

    def on_step(message) -> None:
        step = parse_step(message.body)
        if step is not None and step["agent"] in frames:
            with lock:
                frames[step["agent"]].append(step["frame"])
                clocks[step["agent"]].append((time.perf_counter(), step["time_stamp"]))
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
                                   "lost": round(1 - len(set(seen)) / span, 4) if span else None, "last": last.get(agent),
                                   **_clock(clocks[agent])}
    report["tracking"] = tracking
    prey = report["services"].get("prey", {})
    report["ok"] = all(s.get("answers") for s in report["services"].values()) and \
        all(tracking.get(a, {}).get("steps", 0) > 0 for a in ("prey", "predator")) and \
        prey.get("prey_controller", True) is True and prey.get("agent") is None
    return report


def _clock(pairs: list[tuple[float, float]]) -> dict[str, Any]:
    """How the tracker's time stamps run against arrival: their rate (1 when stamps are seconds) and the
    spread of arrival less stamp (what the agent's delay measure sees)."""
    if len(pairs) < 2 or pairs[-1][0] - pairs[0][0] <= 0:
        return {}
    rate = (pairs[-1][1] - pairs[0][1]) / (pairs[-1][0] - pairs[0][0])
    late = sorted(a - t for a, t in pairs)
    return {"stamp_rate": round(rate, 4), "delay_spread_ms": round((late[int(0.99 * (len(late) - 1))] - late[0]) * 1000.0, 3)}


def _manifest(conn: Connection, timeout: float) -> Any:
    try:
        return load_json(conn.request("!manifest", timeout=timeout).body)
    except (WireError, ValueError) as exc:
        return f"no manifest ({exc})"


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
