"""The rig emulator behind ``hexplan rig``: a simulated robot predator and tracked prey over Zenoh.

It speaks the wire protocol of docs/protocol.md as a physical rig would: it runs the world on its own
clock (:class:`~hexplan_plugins.transports._clock.ClockedWorld`: the predator plugin's kernels drive the
robot, the prey follows the agent's commands at prey speed), publishes tracking at ``tracking_hz`` of
world time and at every prey step, optionally with Gaussian position noise, and starts and ends
episodes when the agent asks. It can misbehave on purpose (:class:`LinkFaults`): lose, delay, reorder
and corrupt messages and drop the link for a while, so that the agent's fault handling can be tested
with no rig on the bench.

It serves one agent at a time (docs/protocol.md, "Sessions"): the agent whose ``start`` it accepted
holds the rig, under a random session token, until it sends ``stop`` or falls silent for
``agent_timeout``; a ``start`` from anyone else meanwhile is answered ``refused``, and a ``command``,
``stop`` or heartbeat without the current token is counted (``forged_in``) and dropped, never acted on.
Without a Zenoh configuration file its session is authenticated by user/password against the rig's
key file (:func:`~hexplan_plugins.transports._link.rig_password`).

All durations of the world and of injected faults (delays, jitter, disconnect times) are world time: at ``time_scale`` 4 a 50 ms jitter
is 12.5 ms on the wall clock, so a scaled run is the same experiment, faster. Only the liveness
timeout (``agent_timeout``) is wall time: a stalled process does not run faster with the world.
"""

from __future__ import annotations

import heapq
import math
from pathlib import Path
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from hexplan.components import Problem
from hexplan.limits import out_of_range
from hexplan_plugins.transports import _protocol as proto
from hexplan_plugins.transports._clock import ClockedWorld
from hexplan_plugins.transports._link import KEY_USER, check_endpoint, config_endpoints, default_key_file, open_session, rig_password, session_config

DEFAULT_LISTEN = "tcp/127.0.0.1:7447"


@dataclass(frozen=True)
class LinkFaults:
    """Faults the emulator injects. ``loss``/``malformed``: probability per message (both directions for
    loss, outgoing for corruption); ``delay_ms`` + uniform ``[0, jitter_ms]`` per message (both
    directions, so messages may arrive out of order); ``disconnect_at``: world seconds after the first
    episode starts after which the rig drops the link (at the first moment an episode is running, so
    always mid-episode), for ``disconnect_for`` seconds."""

    loss: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    disconnect_at: float | None = None
    disconnect_for: float = 0.0
    malformed: float = 0.0

    def problems(self) -> list[tuple[str, str]]:
        out = []
        for flag, value, high in (("--loss", self.loss, 1.0), ("--malformed", self.malformed, 1.0),
                                  ("--delay", self.delay_ms, MAX_LINK_DELAY_MS), ("--jitter", self.jitter_ms, MAX_LINK_DELAY_MS),
                                  ("--disconnect-for", self.disconnect_for, MAX_WORLD_SECONDS),
                                  ("--disconnect-at", self.disconnect_at, MAX_WORLD_SECONDS)):
            problem = None if value is None else out_of_range(value, 0.0, high)
            if problem:
                out.append((flag, problem))
        if self.disconnect_for > 0 and self.disconnect_at is None:
            out.append(("--disconnect-for", "needs --disconnect-at"))
        return out


#: Upper limits of the emulator's fault settings (docs/cli.md, "Input limits"): a minute of delay per
#: message, a day of world time before or during a disconnection.
MAX_LINK_DELAY_MS = 60_000.0
MAX_WORLD_SECONDS = 86_400.0


def corrupt(payload: bytes, rng: np.random.Generator) -> bytes:
    """One of the ways a message goes bad on a real link or in a buggy peer (see docs/protocol.md)."""
    kind = int(rng.integers(9))
    if kind == 0:
        return payload[: max(1, int(rng.integers(1, max(2, len(payload)))))]  # truncated
    if kind == 1:
        return payload.replace(b'"v":2', b'"v":99', 1)  # future version
    if kind == 2:
        return payload[:-1] + b',"extra":{"__import__":"os"}}'  # unknown field
    if kind == 3:
        return payload.replace(b'"step":', b'"step":"', 1).replace(b',"time"', b'","time"', 1)  # wrong type
    if kind == 4:
        return b'{"v":2,"type":"tracking","rig":"x","episode":0,"session":"s","seq":0,"step":0,"time":0,"next_step_in":0,' \
               b'"prey":{"cell":99999999,"x":0,"y":0},"predator":null,"outcome":null}'  # cell off the arena
    if kind == 5:
        return b"\xff\xfe" + payload  # not UTF-8
    if kind == 6:
        return payload.replace(b'"time":', b'"time":NaN,"t":', 1)  # NaN and a duplicate-free unknown key
    if kind == 7:
        return b"[" * 5000  # deep and too large
    return b'{"v":2,"type":"shutdown","path":"/etc/passwd"}'  # a type nobody defined


class _Scheduler:
    """Messages held back until their (wall-clock) delivery time."""

    def __init__(self) -> None:
        self.heap: list[tuple[float, int, Any]] = []
        self.n = 0

    def push(self, due: float, item: Any) -> None:
        self.n += 1
        heapq.heappush(self.heap, (due, self.n, item))

    def due(self, now: float) -> list[Any]:
        out = []
        while self.heap and self.heap[0][0] <= now:
            out.append(heapq.heappop(self.heap)[2])
        return out

    def next_time(self) -> float:
        return self.heap[0][0] if self.heap else math.inf

    def clear(self) -> None:
        self.heap.clear()


@dataclass
class _Episode:
    agent: str
    index: int
    seed: int
    origin: float  # wall clock at world time 0
    nonce: str = ""  # the start request's
    session: str = ""  # the token that binds the agent's messages to this episode
    released: bool = False  # the agent said stop: the rig is free for anyone
    ended_sent: int = 0
    counts_at_start: dict[str, int] = field(default_factory=dict)
    last_agent: float = 0.0
    final: dict[str, Any] | None = field(default=None)


class RigEmulator:
    """Serve one arena's world over Zenoh at ``listen`` until :meth:`stop` (see the module docstring).

    ``say``: where progress lines go (stderr by default). ``counts``: fault and traffic counters.
    ``lockstep``: take the prey step as soon as a valid command arrives instead of on the clock (for
    measuring the link's own overhead per decision: ``hexplan bench transport``).
    """

    def __init__(self, problem: Problem, listen: str | None = None, *, rig: str = "rig", time_scale: float = 1.0, noise_m: float = 0.0,
                 late: str = "hold", faults: LinkFaults = LinkFaults(), seed: int = 0, tracking_hz: float = 30.0,
                 heartbeat_hz: float = 10.0, agent_timeout: float = 1.0, config_file: str | None = None,
                 allow_remote: bool = False, mode: str = "peer", lockstep: bool = False, key_file: str | None = None,
                 say: Callable[[str], None] | None = None):
        self.problem = problem
        self.lockstep = lockstep  # the world steps as soon as a command comes (to measure the link alone)
        self.keys = proto.Keys(rig)
        self.scale = float(time_scale)
        self.noise = float(noise_m)
        self.faults = faults
        self.rng = np.random.default_rng(seed)
        self.world = ClockedWorld(problem, late=late)
        self.tracking_dt = 1.0 / tracking_hz
        self.heartbeat_dt = 1.0 / heartbeat_hz
        self.agent_timeout = agent_timeout
        if listen is not None:  # a bad endpoint is refused before any key file is made
            check_endpoint(listen, allow_remote or config_file is not None, "--listen")
        auth = None
        if config_file is None:  # authenticated by default: agents log in with the key file's password
            self.key_file = Path(key_file) if key_file else default_key_file(rig)
            password = rig_password(self.key_file, create=True)
            auth = {"user": KEY_USER, "password": password, "dictionary_file": str(self.key_file.absolute())}
        else:
            self.key_file = None
        if listen is None and config_file is None:
            listen = DEFAULT_LISTEN
        self.config = session_config(mode, listen=[listen] if listen else [], config_file=config_file,
                                     allow_remote=allow_remote, auth=auth)
        self.listen = listen or ", ".join(config_endpoints(self.config, "listen")) or "(no endpoint)"
        self.say = say or (lambda line: print(line, file=sys.stderr, flush=True))
        self.cells = problem.world.size
        self.free_cells = problem.world.free_cells
        self.free_xy = np.asarray(problem.world.grid.positions, dtype=np.float64)[self.free_cells]
        self.counts: dict[str, int] = {k: 0 for k in (
            "episodes", "tracking_sent", "dropped_out", "dropped_in", "malformed_out", "rejected_in", "unexpected_in",
            "forged_in", "refused_starts", "late_commands", "illegal_commands", "deadline_misses", "disconnects", "agent_lost")}
        self.inbox: deque[tuple[float, str, bytes]] = deque()
        self.wake = threading.Event()
        self.stopping = threading.Event()
        self.outgoing = _Scheduler()
        self.incoming = _Scheduler()
        self.seq: dict[str, int] = {}
        self.episode: _Episode | None = None
        self.finished: deque[tuple[str, int, str]] = deque(maxlen=256)
        self.past_sessions: deque[str] = deque(maxlen=256)
        self.session = None
        self.publishers: dict[str, Any] = {}
        self.first_start: float | None = None
        self.disconnected_until: float | None = None
        self.disconnect_done = False
        self.misses_counted = 0
        self.version_warned = False
        self._warm_up()

    def _warm_up(self) -> None:
        # the predator's kernels compile (or load from numba's cache) on their first call: do it now, not
        # in the first episode, where the rig's loop would stall for as long and the agent hear nothing
        self.world.reset(0)
        self.world.advance(3 * self.world.period)
        self.world.reset(0)

    # --- link -----------------------------------------------------------------------------------
    def _open(self) -> None:
        self.session = open_session(self.config, self.listen)
        self.publishers = {k: self.session.declare_publisher(getattr(self.keys, k))
                           for k in ("tracking", "episode", "rig_heartbeat")}
        for key in (self.keys.control, self.keys.command, self.keys.agent_heartbeat):
            self.session.declare_subscriber(key, self._on_sample)

    def _close(self) -> None:
        if self.session is not None:
            try:
                self.session.close()
            except Exception:
                pass
        self.session = None
        self.publishers = {}

    def _on_sample(self, sample: Any) -> None:
        # zenoh's thread: only hand the bytes over, everything else happens on the rig's loop
        self.inbox.append((time.perf_counter(), str(sample.key_expr), sample.payload.to_bytes()))
        self.wake.set()

    def _delay(self) -> float:
        f = self.faults
        if f.delay_ms <= 0 and f.jitter_ms <= 0:
            return 0.0
        return (f.delay_ms + self.rng.uniform(0.0, f.jitter_ms)) / 1000.0 / self.scale

    def _send(self, which: str, message: dict[str, Any]) -> None:
        message["seq"] = self.seq[which] = self.seq.get(which, -1) + 1
        payload = proto.encode(message)
        if self.rng.random() < self.faults.loss:
            self.counts["dropped_out"] += 1
            return
        if self.rng.random() < self.faults.malformed:
            payload = corrupt(payload, self.rng)
            self.counts["malformed_out"] += 1
        delay = self._delay()
        if delay > 0:
            self.outgoing.push(time.perf_counter() + delay, (which, payload))
        else:
            self._put(which, payload)

    def _put(self, which: str, payload: bytes) -> None:
        pub = self.publishers.get(which)
        if pub is not None:  # nothing goes out while the link is down
            pub.put(payload)

    # --- messages in ----------------------------------------------------------------------------
    def _receive(self, now: float) -> None:
        while self.inbox:
            arrived, key, payload = self.inbox.popleft()
            if self.rng.random() < self.faults.loss:
                self.counts["dropped_in"] += 1
                continue
            delay = self._delay()
            if delay > 0:
                self.incoming.push(arrived + delay, (key, payload))
            else:
                self._handle(key, payload, now)
        for key, payload in self.incoming.due(now):
            self._handle(key, payload, now)

    def _handle(self, key: str, payload: bytes, now: float) -> None:
        kind = proto.key_kind(key, self.keys)
        if kind is None:
            self.counts["unexpected_in"] += 1
            return
        try:
            msg = proto.decode(payload, proto.TYPES_ON[kind], self.cells)
        except proto.ProtocolError as exc:
            self.counts["rejected_in"] += 1
            if exc.reason == "version" and not self.version_warned:
                self.version_warned = True
                self.say(f"rejected a message of another protocol version ({exc}); agent and rig must run the same hexplan")
            return
        ep = self.episode
        if msg["type"] in ("command", "stop", "heartbeat") and msg.get("session") is not None:
            if ep is None or msg["session"] != ep.session:
                if msg["session"] not in self.past_sessions:
                    self.counts["forged_in"] += 1  # not a session this rig issued: never acted on
                elif msg["type"] != "heartbeat":
                    self.counts["unexpected_in"] += 1  # a late word about an earlier episode
                return
            ep.last_agent = now  # only the agent the rig serves keeps its session alive
        handler = getattr(self, f"_on_{msg['type']}", None)
        if handler is not None:
            handler(msg, now)

    def _on_heartbeat(self, msg: dict[str, Any], now: float) -> None:
        pass

    def _serving(self, now: float) -> _Episode | None:
        """The episode of the agent this rig serves now (running or its last one), or None when free."""
        ep = self.episode
        if ep is None or ep.released or now - ep.last_agent > self.agent_timeout:
            return None
        return ep

    def _refuse(self, msg: dict[str, Any], reason: str, serving: str | None) -> None:
        self.counts["refused_starts"] += 1
        self._send("episode", {"v": proto.VERSION, "type": "refused", "rig": self.keys.rig, "episode": msg["episode"],
                               "agent": msg["agent"], "nonce": msg["nonce"], "reason": reason, "serving": serving})

    def _on_start(self, msg: dict[str, Any], now: float) -> None:
        if msg["world"] != self.problem.world.key:
            self.say(f"refused start of episode {msg['episode']}: the agent's world {msg['world']} is not this rig's {self.problem.world.key} (same arena file?)")
            self._refuse(msg, "world", None)
            return
        ep = self.episode
        if ep is not None and (ep.agent, ep.index, ep.nonce) == (msg["agent"], msg["episode"], msg["nonce"]):
            if not self.world.done:
                self._send_started(ep)  # the agent did not hear the first answer
            return
        if (msg["agent"], msg["episode"], msg["nonce"]) in self.finished:
            self.counts["unexpected_in"] += 1  # a start that arrived after its episode was over
            return
        serving = self._serving(now)
        if serving is not None and msg["session"] != serving.session:
            # one agent at a time: another agent's start (or a forged one) never interrupts the session
            if serving.agent != msg["agent"]:
                self.say(f"refused start of episode {msg['episode']} from {msg['agent']}: serving {serving.agent}")
            self._refuse(msg, "busy", serving.agent)
            return
        if ep is not None:
            self.past_sessions.append(ep.session)
            if not self.world.done:
                self._end("interrupted", now)  # the agent it serves moved on to its next episode
        self.world.reset(msg["seed"])
        self.misses_counted = 0
        self.counts["episodes"] += 1
        self.episode = _Episode(msg["agent"], msg["episode"], msg["seed"], origin=now, nonce=msg["nonce"],
                                session=proto.new_token(), last_agent=now, counts_at_start=dict(self.counts))
        if self.first_start is None:
            self.first_start = now
        self._send_started(self.episode)
        self._track(now)

    def _send_started(self, ep: _Episode) -> None:
        self._send("episode", {"v": proto.VERSION, "type": "started", "rig": self.keys.rig, "episode": ep.index,
                               "agent": ep.agent, "nonce": ep.nonce, "session": ep.session, "seed": ep.seed,
                               "world": self.problem.world.key, "period": self.world.period, "time_scale": self.scale})

    def _on_stop(self, msg: dict[str, Any], now: float) -> None:
        # _handle let only the current session's stop through: end its episode if running, and free the rig
        ep = self.episode
        if msg["episode"] == ep.index and not self.world.done:
            self.world.end("interrupted")
            self._end("interrupted", now)
        ep.released = True

    def _on_command(self, msg: dict[str, Any], now: float) -> None:
        ep = self.episode
        if ep.index != msg["episode"] or self.world.done:
            self.counts["unexpected_in"] += 1
            return
        self._advance(now)  # decide lateness against the world as it is now
        if self.world.done:
            return
        if msg["step"] < self.world.step:
            self.counts["late_commands"] += 1
            return
        if msg["step"] > self.world.step:
            self.counts["unexpected_in"] += 1
            return
        cell = msg["cell"]
        if msg["kind"] == "next" and self.problem.world.distance[self.world.prey, cell] > 1:
            self.counts["illegal_commands"] += 1
            return
        if not self.world.command(cell):
            self.counts["illegal_commands"] += 1
        elif self.lockstep:
            ep.origin = now - self.world.next_step_time / self.scale - 1e-9
            self._advance(now)

    # --- world and messages out -----------------------------------------------------------------
    def _world_time(self, now: float) -> float:
        return (now - self.episode.origin) * self.scale

    def _advance(self, now: float) -> None:
        ep = self.episode
        if ep is None or self.world.done:
            return
        steps = self.world.advance(self._world_time(now))
        self.counts["deadline_misses"] += self.world.misses - self.misses_counted
        self.misses_counted = self.world.misses
        if steps or self.world.done:
            self._track(now)
        if self.world.done:
            self._end(self.world.outcome, now)

    def _position(self, cell: int) -> dict[str, Any]:
        xy = np.asarray(self.problem.world.grid.positions[cell], dtype=np.float64)
        if self.noise > 0:
            xy = xy + self.rng.normal(0.0, self.noise, size=2)
            cell = int(self.free_cells[np.argmin(((self.free_xy - xy) ** 2).sum(axis=1))])
        return {"cell": int(cell), "x": round(float(xy[0]), 5), "y": round(float(xy[1]), 5)}

    def _track(self, now: float) -> None:
        ep = self.episode
        if ep is None:
            return
        world = self.world
        t = world.time if world.done else self._world_time(now)
        self.counts["tracking_sent"] += 1
        self._send("tracking", {
            "v": proto.VERSION, "type": "tracking", "rig": self.keys.rig, "episode": ep.index, "session": ep.session, "step": world.step,
            "time": round(max(t, 0.0), 6), "next_step_in": 0.0 if world.done else round(max(world.next_step_time - t, 0.0), 6),
            "prey": self._position(world.prey), "predator": self._position(world.predator), "outcome": world.outcome,
        })

    def _end(self, outcome: str, now: float) -> None:
        ep = self.episode
        self.world.end(outcome)
        ep.final = {"v": proto.VERSION, "type": "ended", "rig": self.keys.rig, "episode": ep.index, "agent": ep.agent,
                    "session": ep.session, "outcome": self.world.outcome, "steps": self.world.step, "time": round(self.world.time, 6),
                    "prey": self._position(self.world.prey), "predator": self._position(self.world.predator),
                    "faults": {k: v - ep.counts_at_start.get(k, 0) for k, v in self.counts.items() if k != "episodes"}}
        self.finished.append((ep.agent, ep.index, ep.nonce))
        self.say(f"episode {ep.index} ({ep.agent}): {self.world.outcome} after {self.world.step} steps")
        self._send_ended(ep)

    def _send_ended(self, ep: _Episode) -> None:
        ep.ended_sent += 1
        self._send("episode", dict(ep.final))

    def _heartbeat(self, now: float) -> None:
        ep = self.episode
        self._send("rig_heartbeat", {"v": proto.VERSION, "type": "heartbeat", "rig": self.keys.rig, "from": "rig",
                                     "time_scale": self.scale, "episode": ep.index if ep is not None else None, "session": None})
        if ep is not None and self.world.done and ep.ended_sent < 5:
            self._send_ended(ep)  # an 'ended' lost on the way is sent again a few times

    # --- the loop -------------------------------------------------------------------------------
    def stop(self) -> None:
        self.stopping.set()
        self.wake.set()

    def serve(self, ready: Callable[[], None] | None = None) -> dict[str, int]:
        """Run until :meth:`stop`; returns the counters. ``ready`` is called once the link is up."""
        self._open()
        if ready is not None:
            ready()
        next_track = next_beat = time.perf_counter()
        try:
            while not self.stopping.is_set():
                now = time.perf_counter()
                if self.disconnected_until is not None:
                    if now >= self.disconnected_until:
                        self.disconnected_until = None
                        self._open()
                        self.say("link up again")
                        next_beat = now
                    else:
                        self._sleep(self.disconnected_until - now, watch_inbox=False)
                        continue
                f = self.faults
                running = self.episode is not None and not self.world.done
                if (f.disconnect_at is not None and not self.disconnect_done and self.first_start is not None and running
                        and (now - self.first_start) * self.scale >= f.disconnect_at):
                    self._disconnect(now)
                    continue
                self._receive(now)
                self._advance(now)
                ep = self.episode
                if ep is not None and not self.world.done and now - ep.last_agent > self.agent_timeout:
                    self.counts["agent_lost"] += 1
                    self._end("interrupted", now)
                if now >= next_track:
                    if ep is not None and not self.world.done:
                        self._track(now)
                    next_track = now + self.tracking_dt / self.scale
                if now >= next_beat:
                    self._heartbeat(now)
                    next_beat = now + self.heartbeat_dt / self.scale
                for which, payload in self.outgoing.due(now):
                    self._put(which, payload)
                wake_at = min(next_track, next_beat, self.outgoing.next_time(), self.incoming.next_time())
                if ep is not None and not self.world.done:
                    wake_at = min(wake_at, ep.origin + min(self.world.next_step_time, self.world.next_predator) / self.scale)
                self._sleep(wake_at - time.perf_counter())
        finally:
            self._close()
        return dict(self.counts)

    def _disconnect(self, now: float) -> None:
        self.disconnect_done = True
        self.counts["disconnects"] += 1
        ep = self.episode
        if ep is not None and not self.world.done:
            self._end("interrupted", now)  # goes out once the link is back, unless the agent moved on
        self.outgoing.clear()
        self.incoming.clear()
        self.inbox.clear()
        self._close()
        self.disconnected_until = now + self.faults.disconnect_for / self.scale
        self.say(f"link down for {self.faults.disconnect_for:g} s (fault injection)")

    def _sleep(self, seconds: float, watch_inbox: bool = True) -> None:
        if seconds <= 0:
            return
        if watch_inbox:
            if self.wake.wait(min(seconds, 0.05)):
                self.wake.clear()
        else:
            self.stopping.wait(min(seconds, 0.05))
