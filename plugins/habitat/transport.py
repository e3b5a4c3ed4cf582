"""The ``habitat`` transport: hexplan's agent in the lab's habitat, over the lab's tcp-messages services.

The agent's process talks to the lab's services directly (docs/habitat.md): the experiment service
starts and finishes the experiment and its episodes and reports captures; the tracking service
broadcasts every camera frame's steps; the prey's destinations go to the prey controller, or to
``hexplan habitat guard`` in front of it, which stops the robot when this process dies or falls silent.

Real time without a tick. A *decision is due* at the first tracking frame on which the prey's nearest
free cell differs from the one the last decision was made in, or, if it has not moved, one step time
(``period``: cell spacing over the prey's speed, 144 ms) after the last one was due. The *deadline* is
one step time after the frame that made the decision due. A decision in time is sent at once; a late
one (counted) is still sent if it is a legal move from where the prey is by then, else dropped
(counted), as ``sim-realtime`` does; an illegal one (not the prey's cell or a free neighbour) is never
sent. If decisions stay late for ``stop_after`` seconds, or tracking is lost for ``tracking_timeout``,
the prey is told to stop and the episode ends ``interrupted``. A step with no prey frame for
``stale_ms`` is *stale*: the agent holds and nothing is sent.

Observations: the prey is the nearest free cell of its tracked location; the predator is its nearest
free cell only if its step is at most ``predator_frames`` frames older than the prey's (it is absent
while its frames are lost) and hexplan's line of sight joins the two cells; time is the tracker's
stamp less the episode's first. Outcomes: ``capture`` when the experiment service broadcasts a
``capture`` during the episode, ``goal`` when the prey's cell is the goal, ``timeout`` after
``max_steps`` step times, ``interrupted`` otherwise. Every step's frame number, time stamp and heading
go to the episode log (``tracking`` in each step record).

Health (docs/habitat.md, "Health"): frames are judged on sense (:mod:`._frames`: a restarted tracker
is followed, implausible frames rejected and counted, the delay of each frame measured); every
destination is a request whose answer is counted. An episode during which the prey controller does
not acknowledge a destination for ``controller_timeout`` seconds, the guard cannot be reached, or the
tracking is lost or delayed beyond its bound, ends ``interrupted`` with its reason, never as a capture
or a goal; the next one starts only once every service answers again (:meth:`HabitatTransport.wait_healthy`).
A ``stop`` counts as sent only when the controller answered ``success``.

Every request has a timeout; nothing waits forever.
"""

from __future__ import annotations

import json
import math
import re
import sys
import threading
import time
from dataclasses import dataclass, replace
from typing import Any, Callable

from hexplan import hookimpl
from hexplan.components import NO_CELL, Decision, Observation, Problem
from hexplan.errors import ConfigError, HexplanError, Issue
from hexplan_plugins.habitat._cells import Cells
from hexplan_plugins.habitat._frames import PREDATOR_KEYS, PREY_KEYS, FrameBounds, FrameJudge
from hexplan_plugins.habitat._wire import Connection, Message, WireError, finite, load_json, new_id
from hexplan_plugins.transports._link import is_loopback


@dataclass(frozen=True)
class HabitatParams:
    """The agent's side of the habitat (``plugins.habitat.<key>`` or ``hexplan run -o key=value``).

    ``host``: where the services run (loopback unless ``allow_remote``); ``tracking_port``,
    ``experiment_port``: the lab's services (4510, 4540); ``prey_port``: the prey guard, or the prey
    controller itself (no guard: nobody stops the robot if this process dies). ``throughput``: frames per
    second asked of the tracking service. ``time_scale``: tracker seconds per wall second (1 with a real
    habitat; > 1 only against a fake one run faster). ``request_timeout``, ``start_timeout``: wall
    seconds for a request's answer and for the prey to appear at the start. ``stale_ms``,
    ``stop_after``, ``tracking_timeout``, ``resend_s``: tracker time, see the module docstring
    (``resend_s`` must stay below the lab's 5 s expiry). ``heartbeat_s``: wall seconds between pings to
    the guard. ``prefix``, ``suffix``, ``subject``, ``occlusions``, ``duration``: the experiment's record
    (``occlusions`` defaults to the lab's world name, ``21_05``, for an arena imported from the lab's
    files, else to the arena's name; ``duration`` in minutes).
    """

    host: str = "127.0.0.1"
    tracking_port: int = 4510
    experiment_port: int = 4540
    prey_port: int = 4591
    allow_remote: bool = False
    throughput: float = 90.0
    time_scale: float = 1.0
    request_timeout: float = 2.0
    start_timeout: float = 10.0
    stale_ms: float = 100.0
    stop_after: float = 1.0
    tracking_timeout: float = 3.0
    resend_s: float = 2.0
    heartbeat_s: float = 0.2
    predator_frames: int = 1
    max_speed_mps: float = 2.0
    max_fps: float = 200.0
    resync_frames: int = 3
    max_delay_ms: float = 150.0
    controller_timeout: float = 1.0
    health_wait: float = 30.0
    destination: str = "cell"
    prefix: str = "hexplan"
    suffix: str = ""
    subject: str = "hexplan"
    occlusions: str = ""
    duration: int = 60


NUMBERS = ("throughput", "time_scale", "request_timeout", "start_timeout", "stale_ms", "stop_after",
           "tracking_timeout", "resend_s", "heartbeat_s", "max_speed_mps", "max_fps", "max_delay_ms",
           "controller_timeout", "health_wait")

#: An arena imported from the lab's files (``hexplan import cellworld``) is named after the lab's world.
LAB_ARENA = re.compile(r"cellworld-(\d+_\d+)")


def lab_world(arena_name: str) -> str | None:
    """The lab's world name (``21_05``) of an arena imported from its files, or None."""
    match = LAB_ARENA.fullmatch(arena_name)
    return match.group(1) if match else None


def check_params(p: HabitatParams) -> None:
    where = "plugins.habitat"
    issues = []
    for name in ("tracking_port", "experiment_port", "prey_port"):
        v = getattr(p, name)
        if type(v) is not int or not 1 <= v <= 65535:
            issues.append(Issue("--set", 0, 0, f"{where}.{name}", f"must be a port 1-65535, got {v!r}"))
    for name in NUMBERS:
        v = getattr(p, name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            issues.append(Issue("--set", 0, 0, f"{where}.{name}", f"must be a number > 0, got {v!r}"))
    if type(p.predator_frames) is not int or p.predator_frames < 0:
        issues.append(Issue("--set", 0, 0, f"{where}.predator_frames", "must be an integer >= 0"))
    if p.destination not in ("cell", "location"):
        issues.append(Issue("--set", 0, 0, f"{where}.destination", f"must be cell or location, got {p.destination!r}"))
    if type(p.resync_frames) is not int or p.resync_frames < 2:
        issues.append(Issue("--set", 0, 0, f"{where}.resync_frames", "must be an integer >= 2"))
    for name in ("prefix", "suffix", "subject", "occlusions"):
        if not isinstance(getattr(p, name), str):
            issues.append(Issue("--set", 0, 0, f"{where}.{name}", f"must be text, got {getattr(p, name)!r}"))
    if isinstance(p.resend_s, (int, float)) and p.resend_s >= 5.0:
        issues.append(Issue("--set", 0, 0, f"{where}.resend_s", "must be below the lab's 5 s destination expiry"))
    if not isinstance(p.host, str) or not p.host:
        issues.append(Issue("--set", 0, 0, f"{where}.host", "must be a host name or address"))
    elif not p.allow_remote and not is_loopback(p.host):
        issues.append(Issue("--set", 0, 0, f"{where}.host", f"{p.host} is not a loopback address: set allow_remote=true "
                            "(the lab's services have no authentication; see docs/habitat.md)"))
    if issues:
        raise ConfigError(issues)


def parse_step(body: str) -> dict[str, Any] | None:
    """A tracking Step from its JSON body, or None if it is not one."""
    try:
        step = load_json(body)
        x, y = step["location"]["x"], step["location"]["y"]
        frame, stamp = step["frame"], step["time_stamp"]
        rotation = step.get("rotation", 0.0)
        name = step["agent_name"]
    except (ValueError, KeyError, TypeError, AttributeError):
        return None
    if not isinstance(name, str) or type(frame) is not int or frame < 0 or not all(finite(v) for v in (x, y, stamp, rotation)):
        return None
    return {"agent": name, "frame": frame, "time_stamp": float(stamp), "x": float(x), "y": float(y), "rotation": float(rotation)}


class _PreyLink:
    """The connection to the prey guard or controller, reconnected on demand (counted)."""

    def __init__(self, host: str, port: int, timeout: float, counts: dict[str, int], on_message):
        self.host, self.port, self.timeout = host, port, timeout
        self.counts = counts
        self.on_message = on_message
        self.lock = threading.Lock()
        self.conn: Connection | None = None

    def _connection(self) -> Connection:
        if self.conn is None or self.conn.closed.is_set():
            had = self.conn is not None
            self.conn = Connection.connect(self.host, self.port, self.timeout, on_message=self.on_message, name="habitat-prey")
            if had:
                self.counts["prey_reconnects"] += 1
        return self.conn

    def post(self, header: str, body: str = "", ident: str | None = None) -> str | None:
        """Send without waiting; the message's id (its answer comes to ``on_message``), None if it cannot go."""
        with self.lock:
            for attempt in range(2):
                try:
                    return self._connection().post(header, body, ident)
                except WireError:
                    continue
        return None

    def request(self, header: str, body: str = "", attempts: int = 3) -> Message | None:
        with self.lock:
            for attempt in range(attempts):
                try:
                    return self._connection().request(header, body, self.timeout)
                except WireError:
                    continue
        return None

    def close(self) -> None:
        with self.lock:
            if self.conn is not None:
                self.conn.close()


class HabitatTransport:
    """The agent's end of the lab's habitat (see the module docstring)."""

    realtime = True  # the agent warms its planner up before the first episode

    def __init__(self, problem: Problem, params: HabitatParams, say: Callable[[str], None] | None = None):
        self.problem = problem
        self.params = params
        self.say = say or (lambda line: print(line, file=sys.stderr, flush=True))
        self.cells = Cells(problem)
        world = problem.world
        self.visible = world.visible
        self.distance = world.distance
        self.start_cell, self.goal = int(world.start), int(world.goal)
        self.period = problem.arena.spacing / problem.arena.prey.speed_mps
        self.max_time = problem.max_steps * self.period
        self.scale = float(params.time_scale)
        self.cond = threading.Condition()
        self.counts = self._zero()
        self.totals = self._zero()
        self.latencies: list[tuple[float, float]] = []  # (frame -> destination sent, planner's own) ms
        bounds = FrameBounds(max_speed_mps=params.max_speed_mps, max_fps=params.max_fps, resync_frames=params.resync_frames)
        self.judges = {agent: FrameJudge(self.cells, bounds, self.scale, self.counts, keys)
                       for agent, keys in (("prey", PREY_KEYS), ("predator", PREDATOR_KEYS))}
        self.prey_step: dict[str, Any] | None = None
        self.predator_step: dict[str, Any] | None = None
        self.active = False
        self.capture_frame: int | None = None
        self.finished_elsewhere = False
        self.experiment_name: str | None = None
        self.destination: int | None = None
        self.sent_at = 0.0
        self.last: Observation | None = None
        self.sent_decision: Decision | None = None  # the decision send() has put on the wire
        self.health_record: dict[str, Any] = {}
        self._reset_health()
        self.closing = threading.Event()
        self.tracking: Connection | None = None
        self.experiment: Connection | None = None
        self.prey = _PreyLink(params.host, params.prey_port, params.request_timeout, self.counts, self._on_prey_reply)
        self._connect_services()
        self.guarded = self._claim_guard()
        self.beater = threading.Thread(target=self._heartbeats, name="habitat-heartbeat", daemon=True)
        self.beater.start()

    @staticmethod
    def _zero() -> dict[str, int]:
        return {k: 0 for k in ("frames_lost", "predator_frames_lost", "malformed", "rejected", "predator_rejected", "old",
                               "resyncs", "tracker_restarts", "predator_resyncs", "delayed_frames", "stale", "late_decisions", "dropped_decisions",
                               "illegal_decisions", "resends", "commands_sent", "commands_acknowledged", "prey_refused",
                               "commands_unanswered", "prey_reconnects", "tracking_reconnects", "stop_sent", "stop_failed",
                               "finish_failed", "start_failed", "interrupted", "throughput_unanswered")}

    def _reset_health(self) -> None:
        """Called holding ``cond`` (or before any thread runs)."""
        self.pending: dict[str, float] = {}  # destinations sent and not answered yet: id -> wall time sent
        self.unacked_since: float | None = None  # the first destination since the last "success"
        self.link_down = False
        self.delayed_since: float | None = None
        self.delays: list[float] = []
        self.longest_gap = 0.0
        self.prey_frames = 0
        self.stopped: bool | None = None
        self.reason: str | None = None

    # --- links ----------------------------------------------------------------------------------
    def _connect_services(self) -> None:
        p = self.params
        try:
            self._connect_tracking()
            self.experiment = Connection.connect(p.host, p.experiment_port, p.request_timeout, on_message=self._on_experiment,
                                                 name="habitat-experiment")
            self.experiment.request("!subscribe", timeout=p.request_timeout)
        except WireError as exc:
            self.close()
            raise HexplanError(f"the habitat's services do not answer at {p.host} (tracking {p.tracking_port}, "
                               f"experiment {p.experiment_port}): {exc}; see docs/habitat.md for the order to start them") from None

    def _claim_guard(self) -> bool:
        """True if ``prey_port`` is ``hexplan habitat guard``, which this agent now holds; refused if another does."""
        p = self.params
        manifest = self.prey.request("!manifest", attempts=1)
        if manifest is None and self.prey.request("!ping", attempts=1) is not None:
            return False  # a controller that has no manifest: not the guard
        if manifest is None:
            self.close()
            raise HexplanError(f"no prey guard or controller answers at {p.host}:{p.prey_port}: "
                               "start `hexplan habitat guard` (docs/habitat.md) or set prey_port")
        try:
            routes = {r.get("pattern") for r in load_json(manifest.body) if isinstance(r, dict)}
        except (ValueError, TypeError):
            routes = set()
        if "claim" not in routes:
            return False  # the prey controller itself: nobody stops the robot if this process dies
        answer = self.prey.request("claim", attempts=1)
        if answer is None or answer.body != "success":
            self.close()
            why = _answer_text(answer) if answer is not None else "no answer"
            raise HexplanError(f"the prey guard at {p.host}:{p.prey_port} refused this agent: {why}")
        return True

    def _connect_tracking(self) -> None:
        p = self.params
        conn = Connection.connect(p.host, p.tracking_port, p.request_timeout, on_message=self._on_tracking, name="habitat-tracking")
        conn.request("!subscribe", timeout=p.request_timeout)
        self.tracking = conn
        try:
            answer = conn.request("set_throughput", json.dumps(float(p.throughput)), timeout=min(p.request_timeout, 0.5))
            if answer.body != "success":
                self.counts["throughput_unanswered"] += 1
        except WireError:
            # the lab's Python tracking server has no such route and never answers: every frame comes
            self.counts["throughput_unanswered"] += 1

    def _on_prey_reply(self, message: Message) -> None:
        if message.header != "set_destination_response":
            return
        with self.cond:
            if self.pending.pop(message.id, None) is None:
                return  # an answer after its time (counted unanswered) or to another episode's destination
            if message.body == "success":
                self.counts["commands_acknowledged"] += 1
                self.unacked_since = None if not self.pending else min(self.pending.values())
            else:
                self.counts["prey_refused"] += 1  # the guard's "fail": the controller behind it did not answer
            self.cond.notify_all()

    def _on_tracking(self, message: Message) -> None:
        if not message.header.endswith("_step"):
            return
        received = time.perf_counter()
        step = parse_step(message.body)
        with self.cond:
            if step is None or step["agent"] not in ("prey", "predator") or message.header != f"{step['agent']}_step":
                self.counts["malformed"] += 1
                return
            step["wall"] = received
            judge = self.judges[step["agent"]]
            previous = judge.track.last
            if judge.judge(step) in ("old", "rejected"):
                return
            step = judge.track.last  # a resynchronised track's newest frame
            step["cell"] = self.cells.nearest(step["x"], step["y"])
            if step["agent"] == "prey":
                if self.active:
                    self.prey_frames += 1
                    if previous is not None:
                        self.longest_gap = max(self.longest_gap, (step["wall"] - previous["wall"]) * self.scale)
                    self.delays.append(step["delay"])
                    if step["delay"] * 1000.0 > self.params.max_delay_ms:
                        self.counts["delayed_frames"] += 1
                        self.delayed_since = self.delayed_since or received
                    else:
                        self.delayed_since = None
                self.prey_step = step
            else:
                self.predator_step = step
            self.cond.notify_all()

    def _on_experiment(self, message: Message) -> None:
        with self.cond:
            if message.header == "capture" and self.active:
                try:
                    frame = load_json(message.body)
                    if isinstance(frame, dict):
                        frame = frame.get("frame")
                    if type(frame) is not int:
                        raise ValueError
                except ValueError:
                    self.counts["malformed"] += 1
                    return
                if self.capture_frame is None:
                    self.capture_frame = frame
            elif message.header == "episode_finished" and self.active:
                self.finished_elsewhere = True  # the guard or an operator ended it
            self.cond.notify_all()

    def _heartbeats(self) -> None:
        p = self.params
        while not self.closing.wait(p.heartbeat_s):
            self.prey.post("!ping")
            with self.cond:
                resend = self.active and self.destination is not None and \
                    time.perf_counter() - self.sent_at >= p.resend_s / self.scale
                cell = self.destination
            if resend:
                self._send_destination(cell)
                with self.cond:
                    self.counts["resends"] += 1
            if self.tracking is not None and self.tracking.closed.is_set() and not self.closing.is_set():
                try:
                    self._connect_tracking()
                    with self.cond:
                        self.counts["tracking_reconnects"] += 1
                except WireError:
                    pass

    def _send_destination(self, cell: int) -> str | None:
        if self.params.destination == "location":
            x, y = self.cells.xy[cell]
            body = json.dumps({"x": round(float(x), 7), "y": round(float(y), 7)})
        else:
            body = json.dumps(self.cells.coordinates_of(cell))
        ident = new_id()
        with self.cond:  # before it goes: its answer may come back before post() returns
            now = time.perf_counter()
            self.pending[ident] = now
            if self.unacked_since is None:
                self.unacked_since = now
        sent = self.prey.post("set_destination", body, ident) is not None
        with self.cond:
            self.destination, self.sent_at = cell, time.perf_counter()
            self.counts["commands_sent"] += 1
            if not sent:
                self.pending.pop(ident, None)
                self.link_down = True
            self.cond.notify_all()
        return ident if sent else None

    def _experiment_request(self, header: str, body: dict[str, Any] | str) -> Message | None:
        p = self.params
        text = body if isinstance(body, str) else json.dumps(body)
        for attempt in range(2):
            try:
                if self.experiment is None or self.experiment.closed.is_set():
                    self.experiment = Connection.connect(p.host, p.experiment_port, p.request_timeout,
                                                         on_message=self._on_experiment, name="habitat-experiment")
                    self.experiment.request("!subscribe", timeout=p.request_timeout)
                return self.experiment.request(header, text, timeout=p.request_timeout)
            except WireError:
                continue
        return None

    # --- health ---------------------------------------------------------------------------------
    def _unhealthy(self) -> str | None:
        """Why the episode cannot go on (called holding ``cond``), or None."""
        now = time.perf_counter()
        if self.link_down:
            return "prey guard unreachable" if self.guarded else "prey controller unreachable"
        if self.unacked_since is not None and now - self.unacked_since >= self.params.controller_timeout:
            return "prey controller unreachable"
        if self.delayed_since is not None and (now - self.delayed_since) * self.scale >= self.params.stop_after:
            return f"tracking delayed beyond {self.params.max_delay_ms:g} ms"
        return None

    def _unreached(self) -> str | None:
        """Why an episode that ended by itself (capture, goal) was not the robot's to play (holding ``cond``):
        the prey controller refused (the guard's "fail") or left unanswered past ``request_timeout`` a command
        of this episode, before :meth:`_unhealthy` had seen it for ``controller_timeout``; or None."""
        now = time.perf_counter()
        if self.link_down:
            return "prey guard unreachable" if self.guarded else "prey controller unreachable"
        if self.counts["prey_refused"] or any(now - t >= self.params.request_timeout for t in self.pending.values()):
            return "prey controller unreachable"
        return None

    def _next_check(self) -> float:
        """Wall seconds until :meth:`_unhealthy` may change without a message (holding ``cond``)."""
        now, p = time.perf_counter(), self.params
        marks = [math.inf]
        if self.unacked_since is not None:
            marks.append(self.unacked_since + p.controller_timeout - now)
        if self.delayed_since is not None:
            marks.append(self.delayed_since + p.stop_after / self.scale - now)
        return max(0.0, min(marks))

    def problems(self) -> list[str]:
        """What stops the next episode from starting: each service's state, checked now (empty: healthy)."""
        p = self.params
        out = []
        with self.cond:
            prey = self.prey_step
        if prey is None or (time.perf_counter() - prey["wall"]) * self.scale > p.tracking_timeout:
            out.append(f"no prey frame from the tracking service at {p.host}:{p.tracking_port} "
                       f"for {p.tracking_timeout:g} s")
        ping = self._experiment_request("!ping", "")
        if ping is None or ping.body != "success":
            out.append(f"the experiment service at {p.host}:{p.experiment_port} does not answer")
        if self.guarded:
            status = self.prey.request("status", attempts=1)
            try:
                state = load_json(status.body) if status is not None else None
            except ValueError:
                state = None
            if not isinstance(state, dict):
                out.append(f"the prey guard at {p.host}:{p.prey_port} does not answer")
            elif state.get("prey_controller") is not True:
                out.append(f"the prey controller behind the guard at {p.host}:{p.prey_port} does not answer")
        else:
            ping = self.prey.request("!ping", attempts=1)
            if ping is None or ping.body != "success":
                out.append(f"the prey controller at {p.host}:{p.prey_port} does not answer")
        return out

    def wait_healthy(self) -> None:
        """Return once every service answers; say what is wrong while waiting, fail after ``health_wait``."""
        give_up = time.perf_counter() + self.params.health_wait
        said: list[str] = []
        while True:
            problems = self.problems()
            if not problems:
                if said:
                    self.say("habitat: healthy again; the next episode starts")
                return
            if problems != said:
                self.say("habitat: waiting before the next episode: " + "; ".join(problems))
                said = problems
            if time.perf_counter() >= give_up or self.closing.wait(0.2):
                raise HexplanError("the habitat is not healthy after waiting "
                                   f"{self.params.health_wait:g} s: " + "; ".join(problems))

    def health(self) -> dict[str, Any]:
        """The current (or last) episode's health record (docs/habitat.md, "Health")."""
        with self.cond:
            return dict(self.health_record) if not self.active else self._health()

    def _health_locked(self) -> dict[str, Any]:
        with self.cond:
            return self._health()

    def _health(self) -> dict[str, Any]:
        """Called holding ``cond``."""
        c = self.counts
        delays = sorted(self.delays)
        return {
            "frames": self.prey_frames, "frames_lost": c["frames_lost"], "rejected": c["rejected"],
            "resyncs": c["resyncs"] + c["tracker_restarts"], "longest_gap_ms": round(self.longest_gap * 1000.0, 3),
            "delay_ms": {"p50": round(delays[len(delays) // 2] * 1000.0, 3) if delays else None,
                         "max": round(delays[-1] * 1000.0, 3) if delays else None},
            "commands_sent": c["commands_sent"], "commands_acknowledged": c["commands_acknowledged"],
            "commands_refused": c["prey_refused"], "commands_unanswered": c["commands_unanswered"] + len(self.pending),
            "stopped": self.stopped, "reason": self.reason,
        }

    # --- episodes -------------------------------------------------------------------------------
    def _start_experiment(self) -> None:
        p = self.params
        suffix = p.suffix or time.strftime("%H%M%S")
        occlusions = p.occlusions or lab_world(self.problem.arena.name) or self.problem.arena.name
        answer = self._experiment_request("start_experiment", {
            "prefix": p.prefix, "suffix": suffix,
            "world": {"world_configuration": "hexagonal", "world_implementation": "canonical", "occlusions": occlusions},
            "subject_name": p.subject, "duration": int(p.duration), "rewards_cells": [], "rewards_orientations": []})
        try:
            self.experiment_name = str(load_json(answer.body)["experiment_name"]) if answer is not None else None
        except (ValueError, KeyError, TypeError):
            self.experiment_name = None
        if self.experiment_name is None:
            raise HexplanError(f"the experiment service at {p.host}:{p.experiment_port} did not start an experiment")

    def start_episode(self, index: int, seed: int) -> Observation:
        with self.cond:
            for k, v in self.counts.items():
                self.totals[k] += v
                self.counts[k] = 0
            self._reset_health()
            self.last = None
        self.wait_healthy()
        if self.experiment_name is None:
            self._start_experiment()
        request = {"experiment_name": self.experiment_name, "rewards_sequence": []}
        answer = self._experiment_request("start_episode", request)
        if answer is not None and answer.body != "success":
            # an episode left open (an agent that died before the guard finished it): close it and go on
            self._experiment_request("finish_episode", "")
            answer = self._experiment_request("start_episode", request)
        self.episode = index
        asked = time.perf_counter()  # the habitat was reset before this answer came (docs/habitat.md)
        with self.cond:
            self.active = answer is not None and answer.body == "success"
            self.capture_frame, self.finished_elsewhere, self.destination = None, False, None
            if not self.active:
                self.counts["start_failed"] += 1
                self.reason = "the experiment service did not start the episode"
                self.health_record = self._health()
                self.last = Observation(step=0, prey=self.start_cell, done=True, outcome="interrupted", stale=True,
                                        meta={"reason": self.reason})
                return self.last
            fresh = lambda: self.prey_step is not None and self.prey_step["wall"] > asked and self.prey_step["cell"] == self.start_cell  # noqa: E731
            self.cond.wait_for(fresh, timeout=self.params.start_timeout)
            first = self.prey_step if fresh() else None
        if first is None:
            self.counts["start_failed"] += 1
            self.step = 0
            return self._interrupt(Observation(step=0, prey=self.start_cell, stale=True),
                                   f"the prey was not at the start within {self.params.start_timeout:g} s")
        with self.cond:
            self.t0 = first["t"]
            self.on_time = first["t"]
            self.due = first
            self.step = 0
            self.handed_at = time.perf_counter()
            self.last = self._observe(first)
        return self.last

    def _observe(self, prey: dict[str, Any], stale: bool = False) -> Observation:
        pred = self.predator_step
        fresh_predator = pred is not None and pred["frame"] >= prey["frame"] - self.params.predator_frames
        truth = pred["cell"] if fresh_predator else NO_CELL
        seen = truth if truth >= 0 and self.visible[prey["cell"], truth] else NO_CELL
        meta = {"frame": prey["frame"], "time_stamp": round(prey["time_stamp"], 6), "heading": round(prey["rotation"], 3),
                "x": round(prey["x"], 6), "y": round(prey["y"], 6), "delay_ms": round(prey["delay"] * 1000.0, 3)}
        if fresh_predator:
            meta["predator_frame"] = pred["frame"]
        return Observation(step=self.step, prey=prey["cell"], predator=seen if not stale else NO_CELL,
                           stale=stale, time=max(0.0, prey["t"] - self.t0), truth=truth if not stale else NO_CELL,
                           meta=meta)

    def deadline_ms(self) -> float | None:
        with self.cond:
            if self.last is None or self.last.done:
                return None
            if self.last.stale:
                return max(0.0, self.params.stale_ms / self.scale)
            due_wall = self.due["wall"]
        return max(0.0, (due_wall + self.period / self.scale - time.perf_counter()) * 1000.0)

    def send(self, decision: Decision) -> None:
        """Put ``decision`` on the wire now (nothing else between a frame and its command); :meth:`act` with
        the same decision then only waits for the next observation. The command's id, and the time from
        the frame's arrival to its leaving (``sent_ms``), go into the decided observation's ``meta``."""
        last = self.last
        if last is None or last.done:
            raise RuntimeError("send() with no episode running")
        self.sent_decision = decision
        now = time.perf_counter()
        with self.cond:
            due = self.due
            current = self.prey_step["cell"] if self.prey_step is not None else last.prey
        self.late = not last.stale and now > due["wall"] + self.period / self.scale
        cell = int(decision.cell)
        if last.stale and cell == last.prey:
            return
        # in time: a move from the cell it was decided in; late: from where the prey is by now
        origin = current if self.late else last.prey
        legal = 0 <= cell < self.cells.free.shape[0] and bool(self.cells.free[cell]) and \
            (cell == origin or self.distance[origin, cell] == 1)
        if legal:
            ident = self._send_destination(cell)
            done = time.perf_counter()
            sent = (done - due["wall"]) * 1000.0
            if last.meta is not None:
                last.meta.update({"sent_ms": round(sent, 4), "send_ms": round((done - now) * 1000.0, 4), "command": ident})
            self.latencies.append((sent, float(decision.elapsed_ms)))
        else:
            with self.cond:
                self.counts["dropped_decisions" if self.late else "illegal_decisions"] += 1

    def act(self, decision: Decision) -> Observation:
        last = self.last
        if last is None or last.done:
            raise RuntimeError("act() with no episode running")
        if self.sent_decision is not decision:
            self.send(decision)
        self.sent_decision = None
        with self.cond:
            latest_time = self.prey_step["t"] if self.prey_step is not None else self.due["t"]
        if self.late:
            self.counts["late_decisions"] += 1
            if latest_time - self.on_time > self.params.stop_after:
                return self._interrupt(last, "decisions late")
        else:
            self.on_time = latest_time
        return self._next(last)

    def _next(self, last: Observation) -> Observation:
        """Wait for the next decision's frame, the episode's end, staleness, or a fault that ends it."""
        p = self.params
        stale_after = p.stale_ms / 1000.0 / self.scale
        lost = None
        with self.cond:
            due = self.due
            while True:
                lost = self._unhealthy()
                if lost is not None:
                    break
                prey = self.prey_step
                outcome = "capture" if self.capture_frame is not None else "interrupted" if self.finished_elsewhere else None
                newer = prey is not None and prey["wall"] > due["wall"] and prey is not due
                if outcome is None and newer:
                    if prey["cell"] == self.goal:
                        outcome = "goal"
                    elif prey["t"] - self.t0 >= self.max_time:
                        outcome = "timeout"
                if outcome is not None:
                    self.step += 1
                    # a capture or a goal while the prey controller did not answer was not played by the robot
                    unreached = self._unreached() if outcome in ("capture", "goal") else None
                    if unreached is not None:
                        self.counts["interrupted"] += 1
                        outcome = "interrupted"
                    self.last = replace(self._observe(prey if newer else due), done=True, outcome=outcome)
                    if outcome == "interrupted":
                        self.reason = unreached or "the episode was finished by the experiment service (the guard or an operator)"
                        self.last.meta["reason"] = self.reason
                    break
                if newer and (prey["cell"] != due["cell"] or prey["t"] - due["t"] >= self.period - 1e-9):
                    return self._hand_over(prey)
                now = time.perf_counter()
                heard = prey["wall"] if prey is not None else due["wall"]
                if (now - heard) * self.scale >= p.tracking_timeout:
                    lost = f"tracking lost for {p.tracking_timeout:g} s"
                    break
                # a stale step when nothing new came for stale_ms, then one every stale_ms while it lasts
                mark = max(heard, self.handed_at) if last.stale else heard
                remaining = mark + stale_after - now
                if remaining <= 0:
                    self.counts["stale"] += 1
                    return self._hand_over(prey or due, stale=True)
                self.cond.wait(timeout=min(remaining, self._next_check()) + 1e-4)
        if lost is not None:
            return self._interrupt(last, lost)
        self._end(self.last.outcome)
        return self.last

    def _hand_over(self, prey: dict[str, Any], stale: bool = False) -> Observation:
        """The observation at which the next decision is due (called holding ``cond``)."""
        self.step += 1
        if not stale:
            self.due = prey
        self.last = self._observe(prey, stale=stale)
        self.handed_at = time.perf_counter()
        self.last.meta["handover_ms"] = round((self.handed_at - prey["wall"]) * 1000.0, 4)  # frame's arrival -> the agent has it
        return self.last

    def _interrupt(self, last: Observation, reason: str) -> Observation:
        with self.cond:
            self.counts["interrupted"] += 1
            self.step += 1
            self.reason = reason
            self.last = replace(last, step=self.step, done=True, outcome="interrupted", stale=True, predator=NO_CELL,
                                truth=NO_CELL, meta={**(last.meta or {}), "reason": reason})
        self._end("interrupted")
        return self.last

    def _end(self, outcome: str) -> None:
        """Stop the prey robot and finish the episode on the experiment service (both with timeouts)."""
        with self.cond:
            self.active = False
            self.destination = None
            now = time.perf_counter()
            self.counts["commands_unanswered"] += sum(1 for t in self.pending.values() if now - t >= self.params.request_timeout)
        answer = self.prey.request("stop")
        stopped = answer is not None and answer.body == "success"
        with self.cond:
            self.counts["stop_sent" if stopped else "stop_failed"] += 1
            self.stopped = stopped
        if not stopped:
            self.say(f"habitat: the prey robot did not confirm the stop ({_answer_text(answer) if answer else 'no answer'}): "
                     "stop it by hand if it moves")
        if not self.finished_elsewhere:
            # the outcome goes with it: the lab's server ignores the body, `hexplan habitat lab` records it
            note = {"outcome": outcome, "reason": self.reason, "health": self._health_locked()}
            answer = self._experiment_request("finish_episode", json.dumps(note, default=str))
            if answer is None or answer.body != "success":
                with self.cond:
                    self.counts["finish_failed"] += 1
        with self.cond:
            self.pending.clear()
            self.health_record = self._health()

    def faults(self) -> dict[str, int]:
        """This episode's counters (frames lost are the gaps in the tracker's frame numbers within a track)."""
        with self.cond:
            return dict(self.counts)

    def close(self) -> None:
        self.closing.set()
        if self.active:
            self._end("interrupted")
        if self.experiment_name is not None:
            self._experiment_request("finish_experiment", {"experiment_name": self.experiment_name})
        for conn in (self.tracking, self.experiment):
            if conn is not None:
                conn.close()
        self.prey.close()


def _answer_text(answer: Message) -> str:
    """A peer's answer as one line of text (a JSON string or ``{"error": ...}`` read out; control characters escaped)."""
    try:
        value = load_json(answer.body)
    except ValueError:
        value = answer.body
    if isinstance(value, dict) and isinstance(value.get("error"), str):
        value = value["error"]
    return str(value)[:300].encode("unicode_escape").decode("ascii")


def build(problem: Problem, params: HabitatParams | None, options: Any = None) -> HabitatTransport:
    """The ``habitat`` transport; ``options`` (``hexplan run -o key=value``) override ``params``."""
    params = params or HabitatParams()
    unknown = sorted(set(options or {}) - set(HabitatParams.__dataclass_fields__) - {"connect", "listen"})
    if unknown:
        raise ConfigError([Issue("--transport-opt", 0, 0, k, f"not a habitat option (known: {', '.join(HabitatParams.__dataclass_fields__)})")
                           for k in unknown])
    overrides = {k: v for k, v in (options or {}).items() if k in HabitatParams.__dataclass_fields__ and v is not None}
    params = replace(params, **overrides)
    check_params(params)
    return HabitatTransport(problem, params)


@hookimpl
def register_transports(register):
    register("habitat", build, params=HabitatParams,
             help="The lab's habitat: tracking, experiment and prey controller over tcp-messages.")
