"""A fake habitat for the bench: a camera tracker, a robot predator and a prey robot with their controllers.

It stands in for the lab's C++ programs and speaks their messages on their ports:

- the *tracker* is a client of the tracking service: every frame (90 per second of habitat time) it
  sends ``send_step`` with the predator's Step then the prey's (canonical location, rotation in degrees,
  frame number, time stamp in seconds); a frame is lost with probability ``frame_loss`` (5%);
- the *predator* is driven by the arena's predator plugin (``cellworld-2022``: the reactive robot) in
  continuous time: a turn of kernel sub-steps every prey step time, as in lockstep (the one rule of
  :mod:`hexplan.clock`), gliding from cell centre to cell centre over each sub-step's share of the
  turn; its controller serves ``set_destination``, ``set_behavior``, ``pause``, ``resume`` and ``stop``, and reports a capture (the arena's capture rule on the two tracked
  cells) to the experiment service with the frame number, once per episode;
- the *prey robot* moves in a straight line towards its destination at the prey's speed (0.76 m/s);
  its controller serves ``set_destination`` (cell coordinates; dropped after 5 s, as the lab's is) and
  ``stop``.

It follows the experiment service: ``episode_started`` puts the prey at the start and spawns the
predator (episode ``k`` seeded from ``(seed, k)``); ``episode_finished`` freezes both. Faults for the
tests: a tracker stall and a prey controller restart at given times of a given episode.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from hexplan import rng as kernel_rng
from hexplan.clock import PredatorClock
from hexplan.components import Problem
from hexplan.rules import capture_args, captured
from hexplan_plugins.habitat._cells import Cells
from hexplan_plugins.habitat._wire import Connection, Message, Server, WireError, load_json

DESTINATION_EXPIRY_S = 5.0


@dataclass(frozen=True)
class FakeFaults:
    """``frame_loss``: probability a frame is lost. ``stall_*``: the tracker sends nothing for ``stall_for``
    seconds from ``stall_at`` seconds into episode ``stall_episode`` (0-based, in the order episodes
    start). ``prey_restart_*``: the prey controller goes away (connections dropped, destination
    forgotten) for ``prey_restart_for`` seconds from ``prey_restart_at`` into episode ``prey_restart_episode``.
    ``tracker_restart_*``: the camera tracker restarts (frame numbers from 1 and time stamps from 0 again,
    a new connection). ``delay_*``: from ``delay_at`` into episode ``delay_episode`` on, every step leaves
    ``delay_s`` plus a uniform draw in [0, ``jitter_s``] wall seconds late, in order (as through a relay)."""

    frame_loss: float = 0.05
    tracker_restart_episode: int | None = None
    tracker_restart_at: float = 0.5
    delay_episode: int | None = None
    delay_at: float = 0.5
    delay_s: float = 0.0
    jitter_s: float = 0.0
    stall_episode: int | None = None
    stall_at: float = 0.5
    stall_for: float = 2.0
    prey_restart_episode: int | None = None
    prey_restart_at: float = 0.5
    prey_restart_for: float = 0.3


class FakeHabitat:
    """Serve the fake habitat until :meth:`stop`; see the module docstring. Times are habitat seconds
    (``time_scale`` of them per wall second)."""

    def __init__(self, problem: Problem, *, host: str = "127.0.0.1", tracking_port: int = 4510, experiment_port: int = 4540,
                 prey_port: int = 4592, predator_port: int = 4590, fps: float = 90.0, time_scale: float = 1.0, seed: int = 0,
                 faults: FakeFaults = FakeFaults(), say: Callable[[str], None] | None = None):
        self.problem = problem
        self.host = host
        self.ports = {"tracking": tracking_port, "experiment": experiment_port, "prey": prey_port, "predator": predator_port}
        self.fps, self.scale, self.seed, self.faults = float(fps), float(time_scale), int(seed), faults
        self.say = say or (lambda line: print(line, file=sys.stderr, flush=True))
        self.cells = Cells(problem)
        self.w = problem.world.arrays()
        self.model = problem.predator
        self.capture = capture_args(problem.arena.capture)
        self.period = problem.arena.spacing / problem.arena.prey.speed_mps
        self.clock = PredatorClock(self.model, self.period)
        self.prey_speed = problem.arena.prey.speed_mps / self.cells.metres  # canonical units per second
        self.rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(2**31,)))
        self.lock = threading.Lock()
        self.stopping = threading.Event()
        self.counts = {k: 0 for k in ("frames", "frames_lost", "frames_stalled", "steps_sent", "episodes_started",
                                      "episodes_finished", "captures_reported", "destinations", "destinations_refused",
                                      "destinations_expired", "prey_stops", "predator_commands", "prey_restarts",
                                      "tracking_reconnects", "tracker_restarts", "frames_skipped")}
        self.events: list[dict[str, Any]] = []  # what the tests read: stops, captures, restarts with their frames
        self.time = 0.0
        self.frame = 0
        self.episode = -1
        self.running = False
        self.captured = False
        self.paused = False
        self._place(int(self.w.start))
        self._warm()
        self.prey_server: Server | None = None
        self.predator_server: Server | None = None
        self.tracker: Connection | None = None
        self.experiment: Connection | None = None
        self.restart_at: float | None = None
        self.restart_until: float | None = None
        self.stall: tuple[float, float] | None = None
        self.tracker_restart_at: float | None = None
        self.frame_base, self.stamp_base = 0, 0.0  # a restarted tracker counts frames and time from here
        self.delay_from: float | None = None
        self.late_steps: deque[tuple[float, int, str]] = deque()  # (wall time due, order, body): delayed steps

    # --- the world ------------------------------------------------------------------------------
    def _place(self, prey_cell: int) -> None:
        self.prey_xy = self.cells.xy[prey_cell].copy()
        self.prey_heading = 0.0
        self.destination: np.ndarray | None = None
        self.destination_expires = 0.0
        self.state = np.zeros(self.model.state_size, dtype=np.int32)
        self.predator_xy = self.cells.xy[int(self.w.goal)].copy()
        self.predator_from = self.predator_to = self.predator_xy.copy()
        self.predator_heading = 0.0
        self.segment = (0.0, 1.0)

    def _warm(self) -> None:
        """Run the predator's kernels once on scratch state: their first call loads (or compiles) them,
        0.4 s and more, and inside the first episode's reset it held the camera loop up, so that frames
        went out late and then skipped, a fault the agent was not asked to meet."""
        state = np.zeros(self.model.state_size, dtype=np.int32)
        stream = kernel_rng.stream(np.random.default_rng(0))
        start = int(self.w.start)
        self.model.spawn(self.w, self.model.params, start, stream, state)
        self.model.step(self.w, self.model.params, state, start, stream)
        code, radius, los = self.capture
        captured(self.w, start, int(state[0]), code, radius, los)

    def _reset(self) -> None:
        self.episode += 1
        self.counts["episodes_started"] += 1
        self.stream = kernel_rng.stream(np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(self.episode,))))
        start = int(self.w.start)
        self._place(start)
        self.model.spawn(self.w, self.model.params, start, self.stream, self.state)
        self.predator_xy = self.cells.xy[int(self.state[0])].copy()
        self.predator_from = self.predator_to = self.predator_xy.copy()
        self.episode_origin = self.time
        self.clock.reset(self.stream, origin=self.time)
        self.captured = False
        self.paused = False
        self.running = True
        self.stall = None
        f = self.faults
        if f.stall_episode == self.episode:
            self.stall = (self.time + f.stall_at, self.time + f.stall_at + f.stall_for)
        self.restart_at = self.time + f.prey_restart_at if f.prey_restart_episode == self.episode else None
        if f.tracker_restart_episode == self.episode:
            self.tracker_restart_at = self.time + f.tracker_restart_at
        if f.delay_episode == self.episode:
            self.delay_from = self.time + f.delay_at

    def _advance(self, dt: float) -> None:
        t = self.time
        # prey robot: straight towards the destination at its speed
        if self.destination is not None and t >= self.destination_expires:
            self.destination = None
            self.counts["destinations_expired"] += 1
        if self.destination is not None:
            delta = self.destination - self.prey_xy
            gap = float(np.hypot(*delta))
            if gap > 1e-12:
                step = min(gap, self.prey_speed * dt)
                self.prey_xy = self.prey_xy + delta / gap * step
                self.prey_heading = math.degrees(math.atan2(delta[1], delta[0]))
        # robot predator: its turns' sub-steps as they fall due, gliding to the chosen cell over the sub-step's slot
        if not self.paused:
            while self.clock.due <= t:
                due = self.clock.due
                if not self.clock.take():
                    continue
                prey_cell = self.cells.nearest(*self.prey_xy)
                before = int(self.state[0])
                self.model.step(self.w, self.model.params, self.state, prey_cell, self.stream)
                self.predator_from = self.predator_xy.copy()
                self.predator_to = self.cells.xy[int(self.state[0])].copy()
                if int(self.state[0]) != before:
                    d = self.predator_to - self.predator_from
                    self.predator_heading = math.degrees(math.atan2(d[1], d[0]))
                self.segment = (due, self.clock.slot)
            began, length = self.segment
            f = min(1.0, max(0.0, (t - began) / length)) if math.isfinite(length) else 1.0
            self.predator_xy = self.predator_from + (self.predator_to - self.predator_from) * f
        if not self.captured:
            code, radius, los = self.capture
            prey_cell, predator_cell = self.cells.nearest(*self.prey_xy), self.cells.nearest(*self.predator_xy)
            if captured(self.w, prey_cell, predator_cell, code, radius, los):
                self.captured = True
                self.counts["captures_reported"] += 1
                self.events.append({"event": "capture", "episode": self.episode, "frame": self.frame})
                self._to_experiment("capture", {"frame": self.frame})

    # --- controllers ----------------------------------------------------------------------------
    def _prey_routes(self) -> dict[str, Callable[[str, Connection], Any]]:
        def set_destination(body: str, conn: Connection) -> bool:
            where = load_json(body)
            # cell coordinates (integers), or a location in canonical units (the lab's controller client's form)
            located = isinstance(where, dict) and any(isinstance(where.get(k), float) for k in ("x", "y"))
            cell = self.cells.nearest(float(where["x"]), float(where["y"])) if located else self.cells.cell_of(where)
            with self.lock:
                if cell < 0 or not self.cells.free[cell]:
                    self.counts["destinations_refused"] += 1
                    return False
                self.destination = self.cells.xy[cell].copy()
                self.destination_expires = self.time + DESTINATION_EXPIRY_S
                self.counts["destinations"] += 1
            return True

        def stop(body: str, conn: Connection) -> bool:
            with self.lock:
                self.destination = None
                self.counts["prey_stops"] += 1
                self.events.append({"event": "prey_stop", "episode": self.episode, "frame": self.frame, "running": self.running})
            return True

        return {"set_destination": set_destination, "stop": stop}

    def _predator_routes(self) -> dict[str, Callable[[str, Connection], Any]]:
        def command(pause: bool | None):
            def handler(body: str, conn: Connection) -> bool:
                with self.lock:
                    self.counts["predator_commands"] += 1
                    if pause is not None:
                        self.paused = pause
                return True
            return handler

        return {"set_destination": command(None), "set_behavior": command(None), "pause": command(True),
                "resume": command(False), "stop": command(True)}

    def _open_prey(self) -> None:
        self.prey_server = Server(self.host, self.ports["prey"], self._prey_routes(), name="fake-prey")

    # --- links ----------------------------------------------------------------------------------
    def _on_experiment(self, message: Message) -> None:
        # at once, not at the next frame: the service broadcasts before it answers the agent, so the
        # world is reset before the agent can send its first destination
        with self.lock:
            if message.header == "episode_started":
                self._reset()
            elif message.header == "episode_finished" and self.running:
                self.running = False
                self.destination = None
                self.counts["episodes_finished"] += 1

    def _to_experiment(self, header: str, body: dict[str, Any]) -> None:
        try:
            if self.experiment is not None:
                self.experiment.post(header, json.dumps(body))
        except WireError:
            self.say(f"fake habitat: could not report {header} to the experiment service")

    def _connect(self, wait: float) -> None:
        """Connect to the tracking and experiment services, trying for ``wait`` seconds (they may be starting)."""
        h = self.host
        give_up = time.monotonic() + wait
        while True:
            try:
                if self.tracker is None:
                    self.tracker = Connection.connect(h, self.ports["tracking"], 2.0, name="fake-tracker")
                self.experiment = Connection.connect(h, self.ports["experiment"], 2.0, on_message=self._on_experiment,
                                                     name="fake-experiment")
                self.experiment.request("!subscribe", timeout=2.0)
                return
            except WireError:
                if time.monotonic() >= give_up or self.stopping.wait(0.1):
                    raise

    def _send_steps(self) -> None:
        stamp = round(self.time - self.stamp_base, 6)
        delayed = self.delay_from is not None and self.time >= self.delay_from
        for name, xy, heading in (("predator", self.predator_xy, self.predator_heading), ("prey", self.prey_xy, self.prey_heading)):
            step = {"time_stamp": stamp, "agent_name": name, "frame": self.frame - self.frame_base,
                    "location": {"x": round(float(xy[0]), 7), "y": round(float(xy[1]), 7)},
                    "rotation": round(heading, 3), "data": ""}
            body = json.dumps(step, separators=(",", ":"))
            if delayed:
                # in order, as a relay on one TCP stream would: a step never overtakes the one before it
                late = self.faults.delay_s + self.faults.jitter_s * float(self.rng.random())
                due = max(time.perf_counter() + late, self.late_steps[-1][0] if self.late_steps else 0.0)
                self.late_steps.append((due, self.counts["steps_sent"], body))
                self.counts["steps_sent"] += 1
                continue
            if not self._post_step(body):
                return

    def _post_step(self, body: str) -> bool:
        try:
            self.tracker.post("send_step", body)
            self.counts["steps_sent"] += 1
            return True
        except WireError:
            self._reconnect_tracker()
            return False

    def _send_late(self) -> None:
        """The delayed steps whose time has come, in the order of their times."""
        now = time.perf_counter()
        while self.late_steps and self.late_steps[0][0] <= now:
            self._post_step(self.late_steps.popleft()[2])

    def _reconnect_tracker(self) -> None:
        try:
            self.tracker = Connection.connect(self.host, self.ports["tracking"], 0.5, name="fake-tracker")
            self.counts["tracking_reconnects"] += 1
        except WireError:
            pass

    # --- the loop -------------------------------------------------------------------------------
    def stop(self) -> None:
        self.stopping.set()

    def serve(self, ready: Callable[[], None] | None = None, connect_wait: float = 30.0) -> dict[str, Any]:
        """Run until :meth:`stop`; returns the counters and events. ``connect_wait``: seconds to wait for
        the tracking and experiment services to come up."""
        self._open_prey()
        self.predator_server = Server(self.host, self.ports["predator"], self._predator_routes(), name="fake-predator")
        try:
            self._connect(connect_wait)
        except WireError:
            self.prey_server.close()
            self.predator_server.close()
            raise
        if ready is not None:
            ready()
        dt = 1.0 / self.fps
        origin = time.perf_counter()
        try:
            while not self.stopping.is_set():
                # a camera keeps time: when this loop falls behind, frames are skipped (the agent sees them
                # lost), never shot late, so time stamps follow the wall clock as a real tracker's do
                due = int((time.perf_counter() - origin) * self.scale * self.fps)
                skipped = max(0, due - self.frame - 1)
                self.counts["frames_skipped"] += skipped
                self.frame += 1 + skipped
                self.time = self.frame * dt
                with self.lock:
                    if self.running:
                        self._advance(dt * (1 + skipped))
                    self._faults()
                    stalled = self.running and self.stall is not None and self.stall[0] <= self.time < self.stall[1]
                    if self.running and self.stall is not None:  # skipped frames inside the stall count as stalled too
                        self.counts["frames_stalled"] += sum(1 for k in range(self.frame - skipped, self.frame)
                                                             if self.stall[0] <= k * dt < self.stall[1])
                self.counts["frames"] += 1
                self._send_late()
                if stalled:
                    self.counts["frames_stalled"] += 1
                elif self.rng.random() < self.faults.frame_loss:
                    self.counts["frames_lost"] += 1
                else:
                    self._send_steps()
                pause = origin + self.frame * dt / self.scale - time.perf_counter()
                if pause > 0:
                    self.stopping.wait(pause)
        finally:
            for server in (self.prey_server, self.predator_server):
                if server is not None:
                    server.close()
            for conn in (self.tracker, self.experiment):
                if conn is not None:
                    conn.close()
        return {"counts": dict(self.counts), "events": list(self.events)}

    def _faults(self) -> None:
        if self.tracker_restart_at is not None and self.time >= self.tracker_restart_at:
            self.tracker_restart_at = None
            self.frame_base, self.stamp_base = self.frame - 1, self.time  # the next frame is number 1 at time 0
            if self.tracker is not None:
                self.tracker.close()  # a restarted tracker connects afresh
            self._reconnect_tracker()
            self.counts["tracker_restarts"] += 1
            self.events.append({"event": "tracker_restart", "episode": self.episode, "frame": self.frame})
            self.say("fake habitat: camera tracker restarted (fault injection)")
        if self.restart_at is not None and self.time >= self.restart_at:
            self.restart_at = None
            self.prey_server.close()
            self.destination = None  # a controller that restarts has forgotten where it was going
            self.restart_until = self.time + self.faults.prey_restart_for
            self.counts["prey_restarts"] += 1
            self.events.append({"event": "prey_restart", "episode": self.episode, "frame": self.frame})
            self.say("fake habitat: prey controller down (fault injection)")
        if self.restart_until is not None and self.time >= self.restart_until:
            self.restart_until = None
            self._open_prey()
            self.say("fake habitat: prey controller up again")
