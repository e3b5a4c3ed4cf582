"""The habitat under faults (issue 25's table, issue 26's rows 10-12): one test per fault, each on the
fake habitat behind the lab's own Python servers, or on the part the fault reaches.

Each test failed on the code before these rules (checked by running this file against it, with the
fake habitat's new fault injection). Nothing asserts on timing: the fake runs four times faster than
real time at 15 frames per habitat second, and every wait has a bound.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from hexplan.agent import Session
from hexplan.arena import load_arena
from hexplan.assemble import make_problem
from hexplan_plugins.habitat._wire import MAX_CONNECTIONS, MAX_PENDING_BYTES, Connection, Decoder, Message, Server, encode
from hexplan_plugins.habitat.bench import Child, free_ports
from hexplan_plugins.habitat.fake import FakeFaults
from hexplan_plugins.habitat.transport import HabitatParams

sys.path.insert(0, str(Path(__file__).resolve().parent))
from habitat_inprocess import InProcessHabitat, LabServers, lab_installed  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ARENA = ROOT / "arenas" / "cellworld-2022.yaml"
PLAYED = ("goal", "capture", "timeout")


needs_lab = pytest.mark.skipif(not lab_installed(), reason="the lab's servers are not installed: pip install -e '.[dev]'")


@pytest.fixture(scope="module")
def problem():
    return make_problem(load_arena(ARENA))


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    if not lab_installed():
        pytest.skip("the lab's servers are not installed: pip install -e '.[dev]'")
    servers = LabServers(tmp_path_factory.mktemp("lab"))
    yield servers
    servers.close()


def options(habitat: InProcessHabitat, **extra) -> dict:
    """The transport's options for ``habitat``: generous bounds (a loaded machine stalls processes), and
    only the keys this transport knows."""
    known = set(HabitatParams.__dataclass_fields__)
    chosen = {**habitat.options, "stop_after": 5.0, "tracking_timeout": 8.0, "max_delay_ms": 60000.0, "health_wait": 20.0,
              "controller_timeout": 2.0, "start_timeout": 10.0, **extra}
    return {k: v for k, v in chosen.items() if k in known}


def play(habitat: InProcessHabitat, episodes: int, log: Path | None = None, **extra):
    with Session(ARENA, "shortest-path", 10, filter="occupancy", transport="habitat",
                 transport_options=options(habitat, **extra)) as session:
        said: list[str] = []
        if hasattr(session.transport, "say"):
            session.transport.say = said.append
        results = session.play(0, range(episodes), log=log)
    return results, said


def when(condition, timeout: float = 20.0) -> bool:
    give_up = time.monotonic() + timeout
    while time.monotonic() < give_up:
        if condition():
            return True
        time.sleep(0.005)
    return False


def forge(habitat: InProcessHabitat, step: dict) -> None:
    """A step sent to the lab's tracking service by someone other than the camera tracker."""
    conn = Connection.connect("127.0.0.1", habitat.ports["tracking"], 2.0, name="forger")
    try:
        conn.post("send_step", json.dumps(step))
        time.sleep(0.05)
    finally:
        conn.close()


def read_log(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


# --- issue 25 -------------------------------------------------------------------------------------------

@needs_lab
def test_prey_controller_down_interrupts_the_episode_and_the_next_one_waits(problem, lab, tmp_path):
    """Row 1: the prey controller goes away mid-episode. That episode ends interrupted with its reason (never
    a capture or a goal), the stop the guard answers "fail" is a failed stop, and the next episode starts
    only once the controller answers again."""
    faults = FakeFaults(frame_loss=0.0, prey_restart_episode=0, prey_restart_at=0.3, prey_restart_for=16.0)
    with InProcessHabitat(problem, lab, tmp_path, faults=faults) as habitat:
        results, said = play(habitat, 2)
    first, second = results
    assert first["outcome"] == "interrupted" and first["reason"] == "prey controller unreachable"
    assert first["faults"]["stop_failed"] >= 1 and first["faults"]["stop_sent"] == 0 and first["health"]["stopped"] is False
    assert first["health"]["commands_refused"] + first["health"]["commands_unanswered"] >= 1
    assert any("waiting before the next episode" in line and "prey controller" in line for line in said), said
    assert second["outcome"] in PLAYED and second["health"]["stopped"] is True
    # the lab's folder says so too
    outcomes = [json.loads(line) for path in lab.logs.glob("*_outcomes.jsonl") for line in path.read_text().splitlines()]
    assert any(o.get("outcome") == "interrupted" and o.get("reason") == "prey controller unreachable" for o in outcomes)


@needs_lab
def test_a_restarted_tracker_is_followed_at_once(problem, lab, tmp_path):
    """Row 2: the camera tracker restarts (frame numbers from 1, time stamps from 0): the agent
    resynchronises within a few frames and the episode goes on to its end."""
    faults = FakeFaults(frame_loss=0.0, tracker_restart_episode=0, tracker_restart_at=1.0)
    with InProcessHabitat(problem, lab, tmp_path, faults=faults) as habitat:
        results, said = play(habitat, 2)
        restarts = habitat.fake.counts["tracker_restarts"]
    assert restarts == 1
    assert [(r["outcome"], r.get("reason")) for r in results if r["outcome"] not in PLAYED] == []
    assert results[0]["faults"]["tracker_restarts"] == 1 and results[0]["faults"]["start_failed"] == 0
    assert results[0]["health"]["longest_gap_ms"] < 2000.0  # habitat ms: a few frames, not until the numbers catch up


@needs_lab
def test_one_forged_frame_number_does_not_blind_the_agent(problem, lab, tmp_path):
    """Row 3: one prey step numbered 10^9 is rejected and counted; the agent keeps seeing the real frames."""
    with InProcessHabitat(problem, lab, tmp_path) as habitat:
        box: dict = {}

        def forger():
            transport = box["session"].transport
            if when(lambda: transport.active and transport.prey_step is not None and transport.last is not None and transport.last.step >= 2):
                s = transport.prey_step
                forge(habitat, {"time_stamp": s["time_stamp"], "agent_name": "prey", "frame": 10**9,
                                "location": {"x": s["x"], "y": s["y"]}, "rotation": 0.0, "data": ""})
                box["forged"] = True

        with Session(ARENA, "shortest-path", 10, filter="occupancy", transport="habitat", transport_options=options(habitat)) as session:
            box["session"] = session
            thread = threading.Thread(target=forger, daemon=True)
            thread.start()
            results = session.play(0, range(2))
            thread.join(5)
    assert box.get("forged")
    assert [(r["outcome"], r.get("reason")) for r in results if r["outcome"] not in PLAYED] == []
    assert results[0]["faults"]["frames_lost"] < 100
    assert results[0]["faults"]["rejected"] >= 1


@needs_lab
def test_one_forged_frame_at_the_goal_does_not_end_the_episode(problem, lab, tmp_path):
    """Row 4: one prey step at the goal, the real prey far from it: rejected (a jump no animal makes), and
    the episode is not logged as reached at that frame."""
    goal_xy = problem.world.grid.canonical_positions[int(problem.world.goal)]
    log = tmp_path / "run.jsonl"
    with InProcessHabitat(problem, lab, tmp_path) as habitat:
        box: dict = {}

        def forger():
            transport = box["session"].transport
            if when(lambda: transport.active and transport.last is not None and transport.last.step >= 2):
                s = transport.prey_step
                box["frame"] = s["frame"] + 1
                forge(habitat, {"time_stamp": s["time_stamp"] + 0.01, "agent_name": "prey", "frame": s["frame"] + 1,
                                "location": {"x": float(goal_xy[0]), "y": float(goal_xy[1])}, "rotation": 0.0, "data": ""})

        with Session(ARENA, "shortest-path", 10, filter="occupancy", transport="habitat", transport_options=options(habitat)) as session:
            box["session"] = session
            thread = threading.Thread(target=forger, daemon=True)
            thread.start()
            results = session.play(0, range(1), log=log)
            thread.join(5)
    assert "frame" in box
    # it went on well past the forged frame (the start is 20 cells from the goal), which it never decided on
    assert results[0]["steps"] > 10
    steps = [r for r in read_log(log) if r["type"] == "step"]
    assert all(s["tracking"]["frame"] != box["frame"] for s in steps)
    assert results[0]["faults"]["rejected"] >= 1


@needs_lab
@pytest.mark.parametrize("delay, jitter", [(0.4, 0.0), (0.0, 0.6)], ids=["delayed", "jittered"])
def test_delayed_tracking_is_measured_and_stops_the_episode(problem, lab, tmp_path, delay, jitter):
    """Row 5: from 1 s into the episode every step leaves late (a constant delay, or jitter through an
    in-order relay): the delay is measured, and beyond its bound the episode stops, interrupted."""
    faults = FakeFaults(frame_loss=0.0, delay_episode=0, delay_at=1.0, delay_s=delay, jitter_s=jitter)
    with InProcessHabitat(problem, lab, tmp_path, faults=faults) as habitat:
        results, said = play(habitat, 1, max_delay_ms=600.0, stop_after=1.0, tracking_timeout=8.0)
    result = results[0]
    assert result["outcome"] == "interrupted" and "delayed" in (result.get("reason") or "")
    assert result["health"]["delay_ms"]["max"] > 600.0 and result["faults"]["delayed_frames"] > 0


@needs_lab
def test_a_lab_server_restarts_in_place_after_a_crash(tmp_path):
    """Row 6: the tracking server is killed while a client is connected and started again on its port at
    once: it binds (socket reuse), where the lab's own would fail with "Address already in use"."""
    port = free_ports(1)[0]
    first = Child("lab tracking server", ["habitat", "lab", "tracking", "--port", str(port)]).wait()
    client = socket.create_connection(("127.0.0.1", port), timeout=2.0)
    try:
        client.sendall(encode(Message("!ping", "", "1")))
        client.settimeout(2.0)
        assert client.recv(4096)  # the server has accepted the connection and answered
        os.kill(first.proc.pid, signal.SIGKILL)  # its end of the connection closes first ...
        first.proc.wait(timeout=10)
    finally:
        client.close()  # ... then the client's: the server's side of it waits in TIME_WAIT for a minute
        first.stop(timeout=5.0)
    second = Child("lab tracking server", ["habitat", "lab", "tracking", "--port", str(port)])
    try:
        second.wait(timeout=30.0)  # raises unless it said it listens
        assert second.ready and second.proc.poll() is None
    finally:
        second.stop(timeout=5.0)


@needs_lab
def test_check_fails_when_the_prey_controller_behind_the_guard_is_down(problem, lab, tmp_path):
    """Row 7: `hexplan habitat check` through the guard with the prey controller down does not pass."""
    from hexplan_plugins.habitat.preflight import preflight

    with InProcessHabitat(problem, lab, tmp_path) as habitat:
        ports = habitat.ports
        wanted = {"tracking": ports["tracking"], "experiment": ports["experiment"], "prey": ports["guard"], "predator": ports["predator"]}
        assert preflight("127.0.0.1", wanted, 0.3, 1.0)["ok"]  # all up: it passes
        habitat.fake.prey_server.close()  # the prey controller goes away; the guard still answers
        report = preflight("127.0.0.1", wanted, 0.3, 1.0)
    assert report["ok"] is False
    assert report["services"]["prey"]["answers"] is True and report["services"]["prey"]["prey_controller"] is False


# --- issue 26, rows 10-12 -------------------------------------------------------------------------------

def test_partial_messages_and_connections_are_bounded():
    """Row 10: parts of messages that never complete hold at most MAX_PENDING_BYTES per connection, and a
    server keeps at most MAX_CONNECTIONS connections (and reader threads) however many come."""
    decoder = Decoder()
    for ident in range(40):
        data = b"".join(json.dumps({"header": "h", "body": "x" * 1024, "id": f"m{ident}", "seq": seq, "parts": 50}).encode() + b"\0"
                        for seq in range(40))
        decoder.feed(data)
    held = sum(len(p["body"]) for pieces in decoder.partial.values() for p in pieces)
    assert held <= MAX_PENDING_BYTES and decoder.malformed > 0
    server = Server("127.0.0.1", 0, {})
    socks = []
    try:
        before = threading.active_count()
        for _ in range(MAX_CONNECTIONS + 30):
            socks.append(socket.create_connection(("127.0.0.1", server.port), timeout=2.0))
        assert when(lambda: len(server.connections) >= MAX_CONNECTIONS, 5.0)
        time.sleep(0.2)
        assert len(server.connections) <= MAX_CONNECTIONS
        assert threading.active_count() - before <= MAX_CONNECTIONS
    finally:
        for s in socks:
            s.close()
        server.close()


class StandIns:
    """Tracking, experiment and prey services of hexplan's own wire code, in this process."""

    def __init__(self, experiment_routes: dict | None = None):
        self.tracking = Server("127.0.0.1", 0, {})
        self.experiment = Server("127.0.0.1", 0, experiment_routes or {
            "start_experiment": lambda body, conn: {"experiment_name": "x_t"},
            "start_episode": lambda body, conn: True, "finish_episode": lambda body, conn: True,
            "finish_experiment": lambda body, conn: True})
        self.stops = 0
        self.prey = Server("127.0.0.1", 0, {"set_destination": lambda body, conn: True,
                                            "stop": lambda body, conn: setattr(self, "stops", self.stops + 1) or True})

    def params(self, prey_port: int | None = None) -> HabitatParams:
        return HabitatParams(tracking_port=self.tracking.port, experiment_port=self.experiment.port,
                             prey_port=prey_port or self.prey.port, request_timeout=0.5, throughput=30.0)

    def close(self) -> None:
        for s in (self.tracking, self.experiment, self.prey):
            s.close()


def test_a_hostile_experiment_service_is_an_error_not_a_traceback(problem):
    """Row 11: deep nesting in the experiment service's answer, a capture of 1e999: a clear error and a
    counted malformed message; no exception escapes into any thread."""
    from hexplan.errors import HexplanError
    from hexplan_plugins.habitat.transport import HabitatTransport

    nested = "[" * 100_000 + "]" * 100_000
    stand = StandIns({"start_experiment": lambda body, conn: nested, "start_episode": lambda body, conn: True,
                      "finish_episode": lambda body, conn: True, "finish_experiment": lambda body, conn: True})
    escaped: list = []
    hook, threading.excepthook = threading.excepthook, lambda args: escaped.append(args.exc_type)
    transport = None
    try:
        transport = HabitatTransport(problem, stand.params())
        transport.problems = lambda: []  # no tracking in this stand-in: the experiment's answer is what is tested
        with pytest.raises(HexplanError, match="did not start an experiment"):
            transport.start_episode(0, 1)
        transport.active = True  # as during an episode: a capture is read
        stand.experiment.broadcast("capture", "1e999")
        stand.experiment.broadcast("capture", nested)
        assert when(lambda: transport.counts["malformed"] >= 2, 5.0)
        assert transport.capture_frame is None
        transport.active = False
    finally:
        threading.excepthook = hook
        if transport is not None:
            transport.close()
        stand.close()
    assert escaped == []


def test_a_second_agent_is_refused_and_the_guard_serves_the_first(problem, tmp_path):
    """Row 12: two agents on one habitat and guard: the second is refused with a message saying why; its
    leaving does not stop the first agent's robot; its destinations and stops are refused."""
    from hexplan.errors import HexplanError
    from hexplan_plugins.habitat.guard import PreyGuard
    from hexplan_plugins.habitat.transport import HabitatTransport

    stand = StandIns()
    guard_port = free_ports(1)[0]
    guard = PreyGuard(port=guard_port, prey_port=stand.prey.port, experiment_port=stand.experiment.port, agent_timeout=2.0,
                      request_timeout=0.5, log=tmp_path / "guard.jsonl", say=lambda line: None)
    up = threading.Event()
    thread = threading.Thread(target=guard.serve, kwargs={"ready": up.set}, daemon=True)
    thread.start()
    first = None
    try:
        assert up.wait(5.0)
        first = HabitatTransport(problem, stand.params(guard_port))
        with pytest.raises(HexplanError, match="another agent"):
            HabitatTransport(problem, stand.params(guard_port))
        other = Connection.connect("127.0.0.1", guard_port, 1.0)
        try:
            assert "another agent" in other.request("set_destination", '{"x": 2, "y": 0}', timeout=2.0).body
            assert "another agent" in other.request("stop", "", timeout=2.0).body
        finally:
            other.close()
        time.sleep(0.3)
        assert guard.counts["trips"] == 0 and stand.stops == 0  # nobody left that the guard serves
        assert guard.agent is not None and not guard.agent.closed.is_set()
    finally:
        if first is not None:
            first.close()
        guard.stop()
        thread.join(5)
        stand.close()


# --- the lab's record and the runbook ------------------------------------------------------------------

def test_the_lab_record_names_the_lab_world_and_world_names_stay_text(problem):
    """An arena imported from the lab's files is recorded under the lab's world name (``21_05``, which the
    lab's ``cellworld`` loads); ``-O occlusions=21_05`` is the text 21_05, not the integer 2105."""
    from hexplan.cli.commands.run import parse_options
    from hexplan_plugins.habitat.transport import HabitatTransport

    assert parse_options(["occlusions=21_05", "prefix=00_10", "throughput=30"]) == {"occlusions": "21_05", "prefix": "00_10", "throughput": 30}
    asked: list = []
    stand = StandIns({"start_experiment": lambda body, conn: asked.append(json.loads(body)) or {"experiment_name": "x_t"},
                      "start_episode": lambda body, conn: False, "finish_episode": lambda body, conn: True,
                      "finish_experiment": lambda body, conn: True})
    lab_problem = dataclasses.replace(problem, arena=dataclasses.replace(problem.arena, name="cellworld-21_05"))
    transport = HabitatTransport(lab_problem, stand.params())
    try:
        transport.problems = lambda: []  # no tracking in this stand-in: the record is what is tested
        obs = transport.start_episode(0, 1)
        assert obs.done and obs.outcome == "interrupted"
    finally:
        transport.close()
        stand.close()
    assert asked[0]["world"]["occlusions"] == "21_05"


def runbook_snippets() -> list[str]:
    text = (ROOT / "docs" / "habitat.md").read_text()
    import textwrap

    blocks, inside, current = [], False, []
    for line in text.splitlines():
        if line.strip() == "```python":
            inside, current = True, []
        elif inside and line.strip() == "```":
            inside = False
            blocks.append(textwrap.dedent("\n".join(current)))  # a block inside a list item is indented
        elif inside:
            current.append(line)
    return blocks


@needs_lab
def test_the_runbook_python_snippets_run_as_written(tmp_path):
    """Every ```python block of docs/habitat.md runs as it is written (ports from the lab's own variables)."""
    snippets = runbook_snippets()
    assert snippets, "docs/habitat.md has no python snippet"
    tracking, experiment = free_ports(2)
    env = {**os.environ, "CELLWORLD_AGENT_TRACKING_PORT": str(tracking), "CELLWORLD_EXPERIMENT_SERVICE_PORT": str(experiment)}
    probe = ("\nimport socket as _s\nfor _p in (%d, %d):\n    _s.create_connection(('127.0.0.1', _p), timeout=2).close()\nprint('served')\n"
             % (tracking, experiment))
    for snippet in snippets:
        done = subprocess.run([sys.executable, "-c", snippet + probe], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
        assert done.returncode == 0 and "served" in done.stdout, done.stderr[-2000:]
