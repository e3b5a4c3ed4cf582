"""The ``zenoh`` transport (the agent's end of the rig link) and the ``hexplan rig`` emulator command.

The agent asks the rig to start an episode, then each step sends its decision as a ``command`` and
waits for the tracking of the next prey step (docs/protocol.md). What can go wrong is handled here,
never passed on as a crash:

- tracking late or lost: when the next step's tracking is ``stale_ms`` (world time) overdue the step is
  returned with ``stale=True`` and the last known prey cell; a decision on a stale observation that
  holds is not sent, and the rig ignores commands for steps it has passed, so the prey holds;
- rig gone (no valid message for ``link_timeout`` wall seconds): the episode ends ``interrupted`` and
  the next :meth:`start_episode` reconnects with exponential backoff;
- malformed, out-of-order, foreign or unexpected messages: rejected and counted in :meth:`faults`;
- messages of another session (a forged ``ended`` or ``tracking``, an earlier episode's late ``ended``):
  counted as ``forged`` or ``stray`` and dropped, so they never end an episode or touch its counters;
- the rig serving another agent: it answers ``refused`` and :meth:`start_episode` raises :class:`RigBusy`.

Each episode is a session of the rig's (docs/protocol.md): the agent's ``start`` carries a fresh nonce,
the rig's ``started`` answers it with a token, and every later message of the episode carries that
token both ways. Without a Zenoh configuration file the link logs in with the password of the rig's
key file (``key``, default ``~/.config/hexplan/rig-keys/<rig>.key``), which only its user can read.

The deadline the agent gets is the rig's announced time to its next prey step, less ``margin_ms``.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

from hexplan import hookimpl
from hexplan.components import NO_CELL, Decision, Observation, Problem
from hexplan.errors import HexplanError, InputError
from hexplan.limits import out_of_range
from hexplan_plugins.transports import _protocol as proto
from hexplan_plugins.transports._link import KEY_USER, MODES, default_key_file, open_session, parse_endpoint, rig_password, session_config

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"


class RigBusy(HexplanError):
    """The rig serves another agent and refused this one (exit status 1)."""


@dataclass(frozen=True)
class ZenohParams:
    """The agent's side of the link (``plugins.zenoh.<key>`` or ``hexplan run`` options).

    ``connect``: the rig's endpoint (default: the configuration file's, else ``tcp/127.0.0.1:7447``); ``mode``: ``client`` (fails fast when nothing listens) or ``peer``;
    ``rig``: the rig's name in key expressions; ``agent``: this agent's id (default ``agent-<pid>``);
    ``zenoh_config``: a Zenoh configuration file (TLS, authentication; see docs/rig.md);
    ``allow_remote``: permit a non-loopback endpoint without a configuration file;
    ``key``: the rig's key file (default ``~/.config/hexplan/rig-keys/<rig>.key``; unused with ``zenoh_config``).
    ``stale_ms``: world ms past the expected step before the step is marked stale;
    ``link_timeout``: wall seconds of silence before the rig counts as gone (wall time: a stalled
    process or link does not run faster with the world); ``start_timeout``:
    wall seconds to (re)connect and start an episode; ``margin_ms``: wall ms kept back from the deadline;
    ``backoff_initial``/``backoff_max``: wall seconds between reconnection attempts.
    """

    connect: str = ""
    mode: Literal["client", "peer"] = "client"
    rig: str = "rig"
    agent: str = ""
    zenoh_config: str = ""
    allow_remote: bool = False
    key: str = ""
    stale_ms: float = 70.0
    link_timeout: float = 0.5
    start_timeout: float = 15.0
    margin_ms: float = 1.0
    backoff_initial: float = 0.05
    backoff_max: float = 2.0

    def __post_init__(self) -> None:
        # a ValueError here is a located issue (plugins.zenoh in the file, --set or --transport-opt)
        if self.mode not in MODES:
            raise ValueError(f"mode: must be one of {', '.join(MODES)}, got {self.mode!r}")
        if not proto.RIG_NAME.fullmatch(str(self.rig)):
            raise ValueError(f"rig: 1-64 letters, digits, '_' or '-', got {self.rig!r}")
        if self.agent and not proto.WORD.fullmatch(str(self.agent)):
            raise ValueError(f"agent: 1-64 letters, digits or _ . : -, got {self.agent!r}")
        for name, high in (("stale_ms", MAX_LINK_MS), ("margin_ms", MAX_LINK_MS), ("link_timeout", MAX_LINK_SECONDS),
                           ("start_timeout", MAX_LINK_SECONDS), ("backoff_initial", MAX_LINK_SECONDS), ("backoff_max", MAX_LINK_SECONDS)):
            problem = out_of_range(getattr(self, name), 0.0, high)
            if problem:
                raise ValueError(f"{name}: {problem}")


#: Upper limits of the link's times (docs/cli.md, "Input limits"): beyond an hour a timer is a hang,
#: and an infinite one overflows ``threading.Condition.wait``.
MAX_LINK_SECONDS = 3_600.0
MAX_LINK_MS = 3_600_000.0


def _check(params: ZenohParams) -> None:
    """What the params dataclass cannot check alone: the endpoint's syntax and whether it is local."""
    if params.connect:
        parse_endpoint(params.connect, "--connect")


class ZenohTransport:
    """The agent's end of a rig link (see the module docstring)."""

    realtime = True  # the agent warms its planner up before the first episode

    def __init__(self, problem: Problem, params: ZenohParams):
        self.problem = problem
        self.params = params
        self.keys = proto.Keys(params.rig)
        self.agent = params.agent or f"agent-{os.getpid()}"
        self.cells = problem.world.size
        self.visible = problem.world.visible
        self.world_key = problem.world.key
        self.endpoint = params.connect or ("(the configuration file's endpoints)" if params.zenoh_config else DEFAULT_ENDPOINT)
        self.connect = [params.connect or DEFAULT_ENDPOINT] if params.connect or not params.zenoh_config else []
        self.key_file = None if params.zenoh_config else (Path(params.key) if params.key else default_key_file(params.rig))
        self._config(password="")  # endpoints and the configuration file are checked now, the key at each connection
        self.cond = threading.Condition()
        self.counts = self._zero()
        self.totals = self._zero()
        self.rig_counts: dict[str, int] = {}
        self.scale = 1.0
        self.period = problem.arena.spacing / problem.arena.prey.speed_mps
        self.last_heard = -float("inf")
        self.tracking_span: list[int] | None = None  # first and last tracking seq of the episode, and how many came
        self.episode: int | None = None
        self.tracking: tuple[dict[str, Any], float] | None = None
        self.started: dict[str, Any] | None = None
        self.ended: dict[str, Any] | None = None
        self.refused: dict[str, Any] | None = None
        self.nonce = ""
        self.session_token: str | None = None  # of this agent's latest episode on the rig
        self.early: tuple[dict[str, Any], float] | None = None  # tracking that came before its 'started'
        self.world_mismatch: str | None = None
        self.version_error: str | None = None  # the rig speaks another protocol version
        self.last: Observation | None = None
        self.link_lost = False
        self.session = None
        self.publishers: dict[str, Any] = {}
        self.beat_seq = 0
        self.closing = threading.Event()
        self._connect(initial=True)
        self.beater = threading.Thread(target=self._heartbeats, name="hexplan-zenoh-heartbeat", daemon=True)
        self.beater.start()

    @staticmethod
    def _zero() -> dict[str, int]:
        return {k: 0 for k in ("malformed", "unexpected", "forged", "lost", "reordered", "stale", "interrupted", "reconnects",
                               "late_decisions", "start_retries", "stray")}

    # --- link -----------------------------------------------------------------------------------
    def _config(self, password: str | None = None):
        auth = None
        if self.key_file is not None:
            if password is None:
                password = rig_password(self.key_file)
            auth = {"user": KEY_USER, "password": password}
        return session_config(self.params.mode, connect=self.connect, config_file=self.params.zenoh_config or None,
                              allow_remote=self.params.allow_remote, auth=auth)

    def _open(self) -> None:
        session = open_session(self._config(), self.endpoint)
        self.publishers = {k: session.declare_publisher(getattr(self.keys, k)) for k in ("control", "command", "agent_heartbeat")}
        for key in (self.keys.tracking, self.keys.episode, self.keys.rig_heartbeat):
            session.declare_subscriber(key, self._on_sample)
        self.session = session

    def _close_session(self) -> None:
        session, self.session, self.publishers = self.session, None, {}
        if session is not None:
            try:
                session.close()
            except Exception:
                pass

    def _alive(self) -> bool:
        return time.perf_counter() - self.last_heard <= max(self.params.link_timeout, 1e-3)

    def _connect(self, initial: bool = False) -> None:
        """Get a live link: open (or reopen) the session with backoff until the rig's heartbeat is heard."""
        p = self.params
        give_up = time.perf_counter() + p.start_timeout
        wait = max(p.backoff_initial, 1e-3)
        reason = "no heartbeat"
        attempt = 0
        while True:
            if self.session is None or (attempt > 0 and attempt % 3 == 0):
                self._close_session()
                try:
                    self._open()
                except InputError:
                    raise  # the key file (missing, others', malformed): waiting longer will not mend it
                except HexplanError as exc:
                    reason = str(exc)
            with self.cond:
                self.cond.wait_for(self._alive, timeout=wait)
                if self._alive():
                    break
            attempt += 1
            if time.perf_counter() >= give_up:
                self._close_session()
                if self.version_error is not None:
                    reason = f"it speaks another protocol version: {self.version_error}"
                raise HexplanError(f"no rig {p.rig!r} answers at {self.endpoint} ({reason}) after {p.start_timeout:g} s: "
                                   "is `hexplan rig ARENA --listen ENDPOINT` running there with the same --rig name"
                                   + (f" and key file {self.key_file}?" if self.key_file is not None else "?"))
            wait = min(wait * 2, max(p.backoff_max, 1e-3))
        if self.link_lost and not initial:
            self.counts["reconnects"] += 1
        self.link_lost = False

    def _publish(self, which: str, message: dict[str, Any]) -> None:
        pub = self.publishers.get(which)
        if pub is None:
            return
        try:
            pub.put(proto.encode(message))
        except Exception:
            # a session closing under us is a link fault the liveness check will report
            pass

    def _heartbeats(self) -> None:
        while not self.closing.is_set():
            self.beat_seq += 1
            self._publish("agent_heartbeat", {"v": proto.VERSION, "type": "heartbeat", "rig": self.keys.rig, "from": "agent",
                                              "seq": self.beat_seq, "time_scale": self.scale, "episode": self.episode,
                                              "session": self.session_token})
            self.closing.wait(0.1 / self.scale)

    # --- messages in (zenoh's threads) ----------------------------------------------------------
    def _on_sample(self, sample: Any) -> None:
        received = time.perf_counter()
        try:
            payload = sample.payload.to_bytes()
            kind = proto.key_kind(str(sample.key_expr), self.keys)
            if kind is None:
                raise proto.ProtocolError("unexpected-key")
            msg = proto.decode(payload, proto.TYPES_ON[kind], self.cells)
        except proto.ProtocolError as exc:
            with self.cond:
                self.counts["unexpected" if exc.reason in ("unexpected-key", "unexpected-type") else "malformed"] += 1
                if exc.reason == "version":
                    self.version_error = str(exc)
            return
        with self.cond:
            if msg["rig"] != self.keys.rig:
                self.counts["unexpected"] += 1
                return
            self.last_heard = received
            handler = getattr(self, f"_on_{msg['type']}")
            handler(msg, received)
            self.cond.notify_all()

    def _on_heartbeat(self, msg: dict[str, Any], received: float) -> None:
        if self.started is None:  # within an episode the scale is its 'started''s: a heartbeat cannot change it
            self.scale = msg["time_scale"]

    def _on_started(self, msg: dict[str, Any], received: float) -> None:
        if msg["agent"] != self.agent or msg["episode"] != self.episode:
            self.counts["unexpected"] += 1
            return
        if msg["nonce"] != self.nonce:
            self.counts["forged"] += 1  # our name and episode, but not an answer to our request
            return
        if msg["world"] != self.world_key:
            self.world_mismatch = msg["world"]
            self.counts["unexpected"] += 1
            return
        self.started = msg
        self.session_token = msg["session"]
        self.scale, self.period = msg["time_scale"], msg["period"]
        early, self.early = self.early, None
        if early is not None and early[0]["session"] == msg["session"]:
            self._on_tracking(*early)

    def _on_refused(self, msg: dict[str, Any], received: float) -> None:
        if msg["agent"] != self.agent or msg["nonce"] != self.nonce or self.started is not None:
            self.counts["unexpected"] += 1
            return
        self.refused = msg

    def _session_of(self, msg: dict[str, Any]) -> bool:
        """Whether ``msg`` (of this episode) carries this episode's session token; counts it if not."""
        if self.started is None or msg["session"] != self.started["session"]:
            self.counts["forged"] += 1
            return False
        return True

    def _on_ended(self, msg: dict[str, Any], received: float) -> None:
        if msg["agent"] != self.agent or self.episode is None or msg["episode"] != self.episode:
            # an earlier episode's 'ended' repeated late, or somebody else's: never this episode's counters
            self.counts["stray" if self.episode is not None and msg["episode"] < self.episode else "unexpected"] += 1
            return
        if self._session_of(msg):
            self.rig_counts = dict(msg["faults"])
            self.ended = msg

    def _on_tracking(self, msg: dict[str, Any], received: float) -> None:
        if msg["episode"] != self.episode:
            # an earlier episode's last words (delayed), or somebody else's episode
            self.counts["stray" if self.episode is not None and msg["episode"] < self.episode else "unexpected"] += 1
            return
        if self.started is None:
            self.early = (msg, received)  # checked against the session once 'started' comes
            return
        if not self._session_of(msg):
            return
        seq = msg["seq"]
        span = self.tracking_span
        if span is None:
            self.tracking_span = [seq, seq, 1]
        else:
            span[0], span[1], span[2] = min(span[0], seq), max(span[1], seq), span[2] + 1
        current = self.tracking[0] if self.tracking is not None else None
        if current is not None and (seq < current["seq"] or msg["step"] < current["step"]):
            self.counts["reordered"] += 1  # overtaken by a newer one: too old to use
            return
        self.tracking = (msg, received)

    def _count_lost(self) -> None:
        # tracking messages are numbered by the rig: the ones in this episode's range never seen (valid or not)
        span = self.tracking_span
        if span is not None:
            self.counts["lost"] = max(0, span[1] - span[0] + 1 - span[2] - self.counts["malformed"])

    # --- the Transport protocol -----------------------------------------------------------------
    def start_episode(self, index: int, seed: int) -> Observation:
        with self.cond:
            self._count_lost()
            for k, v in self.counts.items():
                self.totals[k] += v
            self.counts = self._zero()
            self.rig_counts = {}
            self.tracking_span = None
        if self.link_lost or not self._alive():
            self.link_lost = True
            self._connect()
        with self.cond:
            self.episode, self.tracking, self.started, self.ended, self.world_mismatch = index, None, None, None, None
            self.refused, self.early, self.nonce = None, None, proto.new_token()
        give_up = time.perf_counter() + self.params.start_timeout
        request = {"v": proto.VERSION, "type": "start", "rig": self.keys.rig, "episode": index, "seed": int(seed),
                   "agent": self.agent, "world": self.world_key, "nonce": self.nonce, "session": self.session_token}
        while True:
            self._publish("control", request)
            with self.cond:
                self.cond.wait_for(lambda: self.tracking is not None or self.world_mismatch is not None or self.refused is not None,
                                   timeout=max(0.1 / self.scale, 0.01))
                if self.refused is not None and self.refused["reason"] == "world":
                    self.world_mismatch = "another world"
                if self.world_mismatch is not None:
                    raise HexplanError(f"the rig runs another world ({self.world_mismatch}, this agent {self.world_key}): "
                                       "start both with the same arena file and --set options")
                if self.refused is not None:
                    raise RigBusy(f"rig {self.params.rig!r} at {self.endpoint} is serving another agent "
                                  f"({self.refused['serving'] or 'unknown'}) and refused this one ({self.agent}): a rig serves "
                                  "one agent at a time. Wait until that run is over, or start another rig "
                                  "(`hexplan rig ... --rig NAME --listen ENDPOINT`).")
                if self.tracking is not None:
                    break
            self.counts["start_retries"] += 1
            if time.perf_counter() >= give_up:
                raise HexplanError(f"rig {self.params.rig!r} at {self.endpoint} did not start episode {index} "
                                   f"within {self.params.start_timeout:g} s")
            if not self._alive():
                self.link_lost = True
                self._connect()
        with self.cond:
            self.last = self._observe(*self.tracking)
        return self.last

    def _observe(self, msg: dict[str, Any], received: float, stale: bool = False) -> Observation:
        prey = msg["prey"]["cell"]
        seen = msg["predator"]["cell"] if msg["predator"] is not None else NO_CELL
        outcome = msg["outcome"]
        if outcome is None and self.ended is not None:
            outcome = self.ended["outcome"]
        return Observation(step=msg["step"], prey=prey,
                           predator=seen if seen >= 0 and self.visible[prey, seen] else NO_CELL,
                           done=outcome is not None, outcome=outcome, stale=stale, time=float(msg["time"]), truth=seen)

    def _step_due(self) -> float:
        msg, received = self.tracking
        return received + msg["next_step_in"] / self.scale

    def deadline_ms(self) -> float | None:
        with self.cond:
            if self.tracking is None or (self.last is not None and self.last.done):
                return None
            if self.last is not None and self.last.stale:
                return max(0.0, self.params.stale_ms / self.scale - self.params.margin_ms)
            return max(0.0, (self._step_due() - time.perf_counter()) * 1000.0 - self.params.margin_ms)

    def act(self, decision: Decision) -> Observation:
        last = self.last
        if last is None or last.done:
            raise RuntimeError("act() with no episode running")
        if self.deadline_ms() == 0.0:
            self.counts["late_decisions"] += 1
        cell = int(decision.cell)
        if not (last.stale and cell == last.prey) and 0 <= cell < self.cells:
            kind = "next" if 0 <= self.problem.world.distance[last.prey, cell] <= 1 else "waypoint"
            self._publish("command", {"v": proto.VERSION, "type": "command", "rig": self.keys.rig, "episode": self.episode,
                                      "step": last.step, "cell": cell, "kind": kind, "agent": self.agent,
                                      "session": self.started["session"]})
        with self.cond:
            stale_after = self.params.stale_ms / 1000.0 / self.scale
            if last.stale:
                limit = time.perf_counter() + stale_after
            else:
                limit = self._step_due() + stale_after
            fresh = lambda: self.ended is not None or (self.tracking is not None and (self.tracking[0]["step"] > last.step or self.tracking[0]["outcome"] is not None))  # noqa: E731
            while not fresh():
                now = time.perf_counter()
                if now >= limit:
                    break
                self.cond.wait(timeout=limit - now)
            if fresh():
                self.last = self._observe(*self.tracking)
                if self.last.done and self.ended is None:
                    # the rig's own account of the episode (its fault counters) follows the last tracking
                    self.cond.wait_for(lambda: self.ended is not None, timeout=0.25 / self.scale)
                if self.ended is not None:
                    self.last = self._final(self.last)
                return self.last
            if not self._alive():
                self.counts["interrupted"] += 1
                self.link_lost = True
                self.last = replace(last, done=True, outcome="interrupted", stale=True, predator=NO_CELL, truth=NO_CELL,
                                    time=last.time + (time.perf_counter() - self.tracking[1]) * self.scale)
            else:
                self.counts["stale"] += 1
                self.last = replace(last, stale=True, predator=NO_CELL, truth=NO_CELL,
                                    time=last.time + (time.perf_counter() - self.tracking[1]) * self.scale)
        if self.last.outcome == "interrupted":
            self._stop()
        return self.last

    def _final(self, last: Observation) -> Observation:
        """The episode's last observation as the rig ended it: its step count and cells are the rig's.

        ``ended`` may overtake the tracking of the final step (they travel on different keys), and that
        tracking may be lost: the step count then comes from ``ended`` rather than one step short.
        """
        end = self.ended
        if last.step == end["steps"] and last.done:
            return replace(last, outcome=end["outcome"])
        prey = end["prey"]["cell"]
        seen = end["predator"]["cell"] if end["predator"] is not None else NO_CELL
        return Observation(step=end["steps"], prey=prey, predator=seen if seen >= 0 and self.visible[prey, seen] else NO_CELL,
                           done=True, outcome=end["outcome"], stale=False, time=float(end["time"]), truth=seen)

    def _stop(self) -> None:
        if self.started is not None:
            self._publish("control", {"v": proto.VERSION, "type": "stop", "rig": self.keys.rig, "episode": self.episode,
                                      "agent": self.agent, "session": self.started["session"]})

    def faults(self) -> dict[str, int]:
        """This episode's fault counters, and the rig's (``rig_*``) once it has reported the episode's end."""
        with self.cond:
            self._count_lost()
            out = dict(self.counts)
            out.update({f"rig_{k}": v for k, v in self.rig_counts.items()})
        return out

    def close(self) -> None:
        """End the link; the rig is told (``stop`` with this session) that it is free for another agent."""
        if self.session is not None and self.started is not None:
            self._stop()
            time.sleep(0.05)  # let the stop leave before the session closes
        self.closing.set()
        self.beater.join(timeout=1.0)
        self._close_session()


def build(problem: Problem, params: ZenohParams, options: Any = None) -> ZenohTransport:
    """The ``zenoh`` transport; ``options`` (``connect``, ``zenoh_config``, ``mode``, ...) override ``params``."""
    params = params or ZenohParams()
    overrides = {k: v for k, v in (options or {}).items() if k in ZenohParams.__dataclass_fields__ and v not in (None, "")}
    params = replace(params, **overrides)
    _check(params)
    return ZenohTransport(problem, params)


@hookimpl
def register_transports(register):
    register("zenoh", build, params=ZenohParams, help="A rig (or `hexplan rig`) over Zenoh: tracking in, commands out.")
