"""``hexplan habitat guard``: the prey controller's port as the agent sees it, with a dead man's switch.

The agent sends its destinations here; the guard passes them to the prey controller and answers with
the controller's answer. It watches the agent: when the agent's connection closes, or nothing comes
from it for ``agent_timeout`` seconds (the ``habitat`` transport pings every 0.2 s, also while it
plans), the guard tells the prey controller to ``stop`` and, if an episode is open on the experiment
service, finishes it; the agent's episode log then ends at its last step, and the guard's log records
the episode as ``interrupted``. When the prey controller goes away (a restart), the guard reconnects
and sends the last destination again. Every request has a timeout; every event is logged and counted.

It serves one agent, as the rig does: the agent ``claim``s it (the ``habitat`` transport does at
start); another connection's ``claim``, ``set_destination`` or ``stop`` is refused with a message
saying so while that agent is connected, and its leaving trips nothing. ``status`` answers whether the
prey controller behind the guard answers ``!ping`` now (``hexplan habitat check`` and the transport's
wait between episodes ask it).
"""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path
from typing import IO, Any, Callable

from hexplan_plugins.habitat._wire import Connection, Message, Server, WireError


class PreyGuard:
    """See the module docstring. ``log``: a JSON-lines file of the guard's events (flushed as they come)."""

    def __init__(self, *, host: str = "127.0.0.1", port: int = 4591, prey_port: int = 4592, experiment_port: int = 4540,
                 agent_timeout: float = 1.0, request_timeout: float = 1.0, log: Path | None = None,
                 say: Callable[[str], None] | None = None):
        self.host, self.port, self.prey_port, self.experiment_port = host, port, prey_port, experiment_port
        self.agent_timeout, self.timeout = float(agent_timeout), float(request_timeout)
        self.say = say or (lambda line: print(line, file=sys.stderr, flush=True))
        self.log: IO[str] | None = open(log, "a", encoding="utf-8") if log is not None else None
        self.lock = threading.RLock()
        self.upstream_lock = threading.Lock()
        self.counts = {k: 0 for k in ("forwarded", "refused", "unanswered", "trips", "stops_sent", "stops_failed",
                                      "episodes_finished", "upstream_reconnects", "resent", "other_agents_refused")}
        self.agent: Connection | None = None
        self.agent_since = ""
        self.heard = 0.0
        self.destination: str | None = None
        self.episode_open = False
        self.upstream: Connection | None = None
        self.stopping = threading.Event()
        self.server: Server | None = None
        self.experiment: Connection | None = None

    def _record(self, event: str, **fields: Any) -> None:
        record = {"type": "guard", "event": event, "wall": time.strftime("%Y-%m-%dT%H:%M:%S"), **fields}
        with self.lock:
            if self.log is not None:  # None once serve() has ended
                self.log.write(json.dumps(record) + "\n")
                self.log.flush()
        self.say(f"guard: {event} " + " ".join(f"{k}={v}" for k, v in fields.items()))

    # --- upstream: the prey controller ------------------------------------------------------------
    def _to_prey(self, header: str, body: str) -> Message | None:
        with self.upstream_lock:
            for attempt in range(2):
                try:
                    if self.upstream is None or self.upstream.closed.is_set():
                        lost = self.upstream is not None
                        self.upstream = Connection.connect(self.host, self.prey_port, self.timeout, name="guard-prey")
                        if lost:
                            self.counts["upstream_reconnects"] += 1
                            self._record("prey controller back")
                    return self.upstream.request(header, body, self.timeout)
                except WireError:
                    continue
        return None

    # --- the agent's side -----------------------------------------------------------------------
    def _heard(self, conn: Connection, message: Message) -> None:
        # the agent is who claims the guard (or, for an agent that does not claim, sends a destination
        # while nobody holds it); its pings keep it alive (a pre-flight ping does not arm the guard)
        with self.lock:
            if self.agent is None and message.header == "set_destination":
                self._hold(conn)
            if conn is self.agent:
                self.heard = time.perf_counter()

    def _hold(self, conn: Connection) -> None:
        self.agent, self.heard, self.agent_since = conn, time.perf_counter(), time.strftime("%H:%M:%S")
        self._record("agent connected")

    def _other(self, conn: Connection) -> dict[str, str] | None:
        """The refusal for a connection that is not the agent while an agent holds the guard (holding ``lock``)."""
        if self.agent is None or conn is self.agent or self.agent.closed.is_set():
            return None
        self.counts["other_agents_refused"] += 1
        return {"error": f"another agent holds this prey guard (since {self.agent_since}): one agent per habitat; "
                         "stop that agent first"}

    def _claim(self, body: str, conn: Connection) -> Any:
        with self.lock:
            refusal = self._other(conn)
            if refusal is not None:
                return refusal
            if conn is not self.agent:
                self._hold(conn)
        return True

    def _status(self, body: str, conn: Connection) -> Any:
        answer = self._to_prey("!ping", "")
        with self.lock:
            agent = None if self.agent is None else "you" if conn is self.agent else "another"
        return {"guard": True, "prey_controller": answer is not None and answer.body == "success", "agent": agent}

    def _set_destination(self, body: str, conn: Connection) -> Any:
        with self.lock:
            refusal = self._other(conn)
            if refusal is not None:
                return refusal
            self.destination = body
        return self._forward("set_destination", body)

    def _forward(self, header: str, body: str) -> Any:
        answer = self._to_prey(header, body)
        with self.lock:
            if answer is None:
                self.counts["unanswered"] += 1
                return False
            self.counts["forwarded"] += 1
            if answer.body != "success":
                self.counts["refused"] += 1
        return answer.body

    def _stop(self, body: str, conn: Connection) -> Any:
        with self.lock:
            refusal = self._other(conn)
            if refusal is not None:
                return refusal
            self.destination = None
        return self._forward("stop", body)

    def _disconnected(self, conn: Connection) -> None:
        with self.lock:
            was_agent = conn is self.agent
        if was_agent:
            self._trip("agent disconnected")

    def _on_experiment(self, message: Message) -> None:
        with self.lock:
            if message.header == "episode_started":
                self.episode_open = True
            elif message.header == "episode_finished":
                self.episode_open = False

    def _trip(self, reason: str) -> None:
        """The agent is gone: stop the robot, close the open episode, and wait for an agent again."""
        with self.lock:
            if self.agent is None:
                return
            self.agent, self.destination = None, None
            self.counts["trips"] += 1
            episode_open = self.episode_open
        stopped = False
        for attempt in range(3):
            answer = self._to_prey("stop", "")
            stopped = answer is not None and answer.body == "success"  # a "fail" is no stop
            if stopped:
                break
        self.counts["stops_sent" if stopped else "stops_failed"] += 1
        finished = False
        if episode_open and self.experiment is not None:
            try:
                finished = self.experiment.request("finish_episode", "", timeout=self.timeout).body == "success"
            except WireError:
                finished = False
            self.counts["episodes_finished"] += finished
        # an agent that leaves between episodes is no fault, but the robot is stopped all the same
        self._record("interrupted" if episode_open else "agent gone", reason=reason, prey_stopped=stopped,
                     episode_finished=finished)

    # --- the loop -------------------------------------------------------------------------------
    def stop(self) -> None:
        self.stopping.set()

    def serve(self, ready: Callable[[], None] | None = None) -> dict[str, int]:
        self.server = Server(self.host, self.port, {"set_destination": self._set_destination, "stop": self._stop,
                                                    "claim": self._claim, "status": self._status},
                             on_disconnect=self._disconnected, on_message=self._heard, name="guard")
        if not self._subscribe_experiment():
            self.say(f"guard: no experiment service at {self.host}:{self.experiment_port} yet; trying again every 0.2 s")
        if ready is not None:
            ready()
        next_try = time.perf_counter() + 0.2
        try:
            while not self.stopping.wait(0.05):
                with self.lock:
                    silent = self.agent is not None and time.perf_counter() - self.heard > self.agent_timeout
                if silent:
                    self._trip(f"agent silent for {self.agent_timeout:g} s")
                self._watch_upstream()
                if (self.experiment is None or self.experiment.closed.is_set()) and time.perf_counter() >= next_try:
                    next_try = time.perf_counter() + 0.2
                    self._subscribe_experiment()
        finally:
            self.server.close()
            for conn in (self.upstream, self.experiment):
                if conn is not None:
                    conn.close()
            with self.lock:
                if self.log is not None:
                    self.log.close()
                    self.log = None
        return dict(self.counts)

    def _subscribe_experiment(self) -> bool:
        try:
            conn = Connection.connect(self.host, self.experiment_port, self.timeout, on_message=self._on_experiment,
                                      name="guard-experiment")
            conn.request("!subscribe", timeout=self.timeout)
        except WireError:
            return False
        self.experiment = conn
        return True

    def _watch_upstream(self) -> None:
        """Reconnect to a prey controller that went away, and give it the destination it lost."""
        with self.upstream_lock:
            lost = self.upstream is not None and self.upstream.closed.is_set()
        if not lost:
            return
        with self.lock:
            destination = self.destination if self.agent is not None else None
        if destination is None:
            return  # reconnected on the next request
        resent = self._to_prey("set_destination", destination) is not None  # reconnects (counted) if it can
        self.counts["resent"] += resent
