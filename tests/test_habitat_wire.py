"""The habitat's pieces in one process: tcp-messages framing (checked against the lab's own parser),
cells and coordinates, the prey guard's dead man's switch, and the transport's decision rules against
in-process stand-in services."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import pytest

from hexplan.arena import load_arena
from hexplan.assemble import make_problem
from hexplan.components import NO_CELL, Decision
from hexplan_plugins.habitat._cells import Cells
from hexplan_plugins.habitat._wire import PART_BODY, Connection, Decoder, Message, Server, WireError, encode
from hexplan_plugins.habitat.bench import free_ports
from hexplan_plugins.habitat.guard import PreyGuard
from hexplan_plugins.habitat.transport import HabitatParams, HabitatTransport, parse_step

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def problem():
    return make_problem(load_arena(ROOT / "arenas" / "cellworld-2022.yaml"))


# --- framing -----------------------------------------------------------------------------------------

def test_long_bodies_travel_in_parts_and_arrive_whole_from_any_split():
    body = json.dumps({"data": "x" * 2500})
    data = encode(Message("big", body, "id-1"))
    assert data.count(b"\0") == len(body) // PART_BODY + 1
    assert len(encode(Message("edge", "y" * PART_BODY, "e"))[:-1].split(b"\0")) == 2  # the lab's rule: 1024 chars take two parts
    decoder = Decoder()
    out = []
    for i in range(len(data)):
        out.extend(decoder.feed(data[i:i + 1]))
    assert out == [Message("big", body, "id-1")] and decoder.malformed == 0


def test_garbage_is_counted_and_dropped():
    decoder = Decoder()
    good = encode(Message("ok", "1", "a"))
    out = decoder.feed(b"not json\0" + b'{"header": 1, "body": "", "id": ""}\0' + b'{"header":"h","body":"b","id":"i","seq":5,"parts":2}\0' + good)
    assert out == [Message("ok", "1", "a")] and decoder.malformed == 3
    decoder.feed(b"z" * (2 << 20))  # no terminator in sight
    assert decoder.malformed == 4 and decoder.feed(good) == [Message("ok", "1", "a")]


def test_the_lab_parser_reads_our_parts_and_we_read_its():
    message_module = pytest.importorskip("tcp_messages.message", reason="the lab's tcp-messages is not installed")
    body = json.dumps({"frame": 3, "text": "é" * 1500})
    parts = encode(Message("prey_step", body, "abc")).split(b"\0")[:-1]
    lab_parts = message_module.MessageParts()
    for raw in parts:
        lab_parts.append(message_module.MessagePart.parse(raw.decode()))
    joined = lab_parts.join()
    assert (joined.header, joined.body, joined.id) == ("prey_step", body, "abc")
    theirs = message_module.MessageParts(message_module.Message("capture", "17"))
    decoded = Decoder().feed(b"".join(str(p).encode() + b"\0" for p in theirs))
    assert [(m.header, m.body) for m in decoded] == [("capture", "17")]


def test_requests_answer_or_time_out_and_broadcasts_reach_subscribers():
    server = Server("127.0.0.1", 0, {"echo": lambda body, conn: body, "silent": lambda body, conn: None})
    try:
        got = []
        client = Connection.connect("127.0.0.1", server.port, 1.0, on_message=got.append)
        assert client.request("echo", "hello", timeout=1.0).body == "hello"
        assert client.request("!ping", timeout=1.0).body == "success"
        assert client.request("!subscribe", timeout=1.0).body == "success"
        server.broadcast("news", "42")
        t0 = time.monotonic()
        with pytest.raises(WireError, match="no answer"):
            client.request("silent", "", timeout=0.2)
        assert time.monotonic() - t0 < 2.0
        deadline = time.monotonic() + 2
        while not got and time.monotonic() < deadline:
            time.sleep(0.01)
        assert [(m.header, m.body) for m in got] == [("news", "42")]
        client.close()
    finally:
        server.close()
    with pytest.raises(WireError, match="cannot connect"):
        Connection.connect("127.0.0.1", server.port, 0.5)


def test_a_peer_that_stops_reading_cannot_block_a_sender_forever():
    import socket

    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(1)
    try:
        sock = socket.create_connection(listener.getsockname(), timeout=1.0)
        conn = Connection(sock, send_timeout=0.3)
        peer, _ = listener.accept()  # accepted, never read
        t0 = time.monotonic()
        with pytest.raises(WireError):
            for _ in range(10_000):
                conn.post("flood", "x" * 1000)
        assert time.monotonic() - t0 < 5.0 and conn.closed.is_set()
        peer.close()
    finally:
        listener.close()


# --- cells and steps ---------------------------------------------------------------------------------

def test_cells_coordinates_and_nearest_free_cell(problem):
    cells = Cells(problem)
    assert cells.spacing == pytest.approx(0.046875) and cells.metres == pytest.approx(2.34, rel=1e-3)
    start = int(problem.world.start)
    assert cells.coordinates_of(start) == {"x": -20, "y": 0} and cells.cell_of({"x": -20, "y": 0}) == start
    assert cells.cell_of({"x": 1, "y": 0}) == -1 and cells.cell_of({"x": "a"}) == -1
    obstacle = int(problem.arena.obstacles[0])
    ox, oy = cells.xy[obstacle]
    assert cells.nearest(ox, oy) != obstacle and cells.free[cells.nearest(ox, oy)]
    for cell in cells.free_ids[::17]:
        x, y = cells.xy[cell]
        assert cells.nearest(x + 0.01, y - 0.01) == cell


def test_parse_step_takes_steps_and_nothing_else():
    good = {"time_stamp": 1.5, "agent_name": "prey", "frame": 7, "location": {"x": 0.5, "y": 0.4}, "rotation": 90, "data": ""}
    assert parse_step(json.dumps(good))["frame"] == 7
    for bad in ("", "[]", json.dumps({**good, "frame": "7"}), json.dumps({**good, "location": {"x": float("nan"), "y": 0}}),
                json.dumps({**good, "frame": -1}), json.dumps({**good, "location": None}), json.dumps({**good, "agent_name": 3})):
        assert parse_step(bad) is None


# --- the guard ---------------------------------------------------------------------------------------

def test_guard_stops_the_robot_when_the_agent_falls_silent(tmp_path):
    calls = []
    prey = Server("127.0.0.1", 0, {"set_destination": lambda body, conn: calls.append(("set", body)) or True,
                                   "stop": lambda body, conn: calls.append(("stop", body)) or True})
    guard_port, experiment_port = free_ports(2)
    guard = PreyGuard(port=guard_port, prey_port=prey.port, experiment_port=experiment_port, agent_timeout=0.3,
                      request_timeout=0.5, log=tmp_path / "guard.jsonl", say=lambda line: None)
    up = threading.Event()
    thread = threading.Thread(target=guard.serve, kwargs={"ready": up.set}, daemon=True)
    thread.start()
    try:
        assert up.wait(5)
        checker = Connection.connect("127.0.0.1", guard_port, 1.0)
        assert checker.request("!ping", timeout=1.0).body == "success"
        checker.close()  # a pre-flight check comes and goes: no agent, no trip
        time.sleep(0.5)
        assert guard.counts["trips"] == 0 and calls == []
        agent = Connection.connect("127.0.0.1", guard_port, 1.0)
        assert agent.request("set_destination", '{"x": 2, "y": 0}', timeout=1.0).body == "success"
        time.sleep(0.8)  # then silence
        assert calls == [("set", '{"x": 2, "y": 0}'), ("stop", "")]
        assert guard.counts["trips"] == 1 and guard.counts["stops_sent"] == 1
        events = [json.loads(line) for line in (tmp_path / "guard.jsonl").read_text().splitlines()]
        assert events[-1]["event"] == "agent gone" and events[-1]["prey_stopped"] is True
        agent.close()
    finally:
        guard.stop()
        thread.join(5)
        prey.close()


# --- the transport's rules against stand-in services --------------------------------------------------

class StandIns:
    """Tracking, experiment and prey services in this process; frames are sent by the test."""

    def __init__(self, problem):
        self.cells = Cells(problem)
        self.frame = 0
        self.stamp = 0.0
        self.destinations: list[int] = []
        self.stops = 0
        self.tracking = Server("127.0.0.1", 0, {})
        self.experiment = Server("127.0.0.1", 0, {
            "start_experiment": lambda body, conn: {"experiment_name": "x_t"},
            "start_episode": lambda body, conn: self.experiment.broadcast("episode_started", "x_t") or True,
            "finish_episode": lambda body, conn: self.experiment.broadcast("episode_finished", "x_t") or True,
            "finish_experiment": lambda body, conn: True})
        self.prey = Server("127.0.0.1", 0, {
            "set_destination": lambda body, conn: self.destinations.append(self.cells.cell_of(json.loads(body))) or True,
            "stop": lambda body, conn: setattr(self, "stops", self.stops + 1) or True})

    def options(self, **extra):
        return HabitatParams(tracking_port=self.tracking.port, experiment_port=self.experiment.port, prey_port=self.prey.port,
                             request_timeout=0.5, start_timeout=2.0, throughput=30.0, **extra)

    def frames(self, prey_cell: int, predator_cell: int | None, n: int = 1, dt: float = 1 / 90) -> None:
        for _ in range(n):
            self.frame += 1
            self.stamp += dt
            for name, cell in (("predator", predator_cell), ("prey", prey_cell)):
                if cell is None:
                    continue
                x, y = self.cells.xy[cell]
                self.tracking.broadcast(f"{name}_step", json.dumps({"time_stamp": self.stamp, "agent_name": name, "frame": self.frame,
                                                                    "location": {"x": x, "y": y}, "rotation": 0.0, "data": ""}))
            time.sleep(0.002)

    def close(self):
        for s in (self.tracking, self.experiment, self.prey):
            s.close()


def feed_until(stand, transport, prey, predator, cond, limit=400):
    for _ in range(limit):
        if cond():
            return
        stand.frames(prey, predator)


def test_transport_rules_illegal_late_capture_and_stop(problem):
    stand = StandIns(problem)
    transport = None
    try:
        transport = HabitatTransport(problem, stand.options(stop_after=0.2, resend_s=0.3))
        assert transport.counts["throughput_unanswered"] == 1  # the stand-in, like the lab's Python server, has no such route
        start, goal = int(problem.world.start), int(problem.world.goal)
        w = problem.world
        neighbour = next(int(c) for c in range(w.size) if w.free[c] and w.distance[start, c] == 1)
        result = {}
        thread = threading.Thread(target=lambda: result.setdefault("obs", transport.start_episode(0, 1)), daemon=True)
        thread.start()
        feed_until(stand, transport, start, goal, lambda: not thread.is_alive())
        obs = result["obs"]
        assert obs.prey == start and obs.step == 0 and obs.meta["frame"] == stand.frame
        assert obs.predator in (NO_CELL, goal) and obs.truth == goal
        # an illegal decision (a cell two away) is never sent; the next step comes one step time later
        far = next(int(c) for c in range(w.size) if w.free[c] and w.distance[start, c] == 2)
        stepper = threading.Thread(target=lambda: result.__setitem__("obs", transport.act(Decision(cell=far))), daemon=True)
        stepper.start()
        feed_until(stand, transport, start, goal, lambda: not stepper.is_alive())
        assert transport.counts["illegal_decisions"] == 1 and stand.destinations == []
        assert result["obs"].step == 1 and result["obs"].time >= transport.period - 1e-6
        # a legal decision in time is sent at once; the prey entering the new cell makes the next one due
        stepper = threading.Thread(target=lambda: result.__setitem__("obs", transport.act(Decision(cell=neighbour))), daemon=True)
        stepper.start()
        feed_until(stand, transport, neighbour, goal, lambda: not stepper.is_alive())
        assert stand.destinations == [neighbour] and result["obs"].prey == neighbour
        # the destination is sent again before the controller's expiry, with no decision in between
        time.sleep(0.7)
        assert stand.destinations.count(neighbour) >= 2 and transport.counts["resends"] >= 1
        # late decisions for longer than stop_after: the prey is told to stop, the episode is interrupted
        stand.frames(neighbour, goal, n=40)
        time.sleep(transport.period + 0.05)
        for _ in range(4):
            if result["obs"].done:
                break
            stand.frames(neighbour, goal, n=30)
            stepper = threading.Thread(target=lambda: result.__setitem__("obs", transport.act(Decision(cell=neighbour))), daemon=True)
            stepper.start()
            feed_until(stand, transport, neighbour, goal, lambda: not stepper.is_alive())
            time.sleep(transport.period + 0.05)
        assert result["obs"].done and result["obs"].outcome == "interrupted"
        assert transport.counts["late_decisions"] >= 1 and transport.counts["interrupted"] == 1 and stand.stops >= 1
        # a capture broadcast during the next episode ends it as a capture
        thread = threading.Thread(target=lambda: result.__setitem__("obs", transport.start_episode(1, 2)), daemon=True)
        thread.start()
        feed_until(stand, transport, start, goal, lambda: not thread.is_alive())
        stepper = threading.Thread(target=lambda: result.__setitem__("obs", transport.act(Decision(cell=start))), daemon=True)
        stepper.start()
        stand.experiment.broadcast("capture", str(stand.frame))
        feed_until(stand, transport, start, goal, lambda: not stepper.is_alive())
        assert result["obs"].done and result["obs"].outcome == "capture"
    finally:
        if transport is not None:
            transport.close()
        stand.close()


# --- the commands' bad input -------------------------------------------------------------------------

@pytest.mark.parametrize("args, code, message", [
    (["run", "ARENA", "-p", "tlppo", "-t", "habitat", "-o", "bogus=1", "-q"], 2, "not a habitat option"),
    (["run", "ARENA", "-p", "tlppo", "-t", "habitat", "-o", "host=10.0.0.1", "-q"], 2, "not a loopback address"),
    (["run", "ARENA", "-p", "tlppo", "-t", "habitat", "-o", "resend_s=6", "-q"], 2, "5 s destination expiry"),
    (["run", "ARENA", "-p", "tlppo", "-t", "habitat", "-o", "tracking_port=FREE", "-q"], 1, "do not answer"),
    (["habitat", "lab", "tracking", "--port", "70000"], 2, "must be a port"),
    (["habitat", "lab", "nothing", "--port", "4510"], 2, "expected one of"),
    (["habitat", "guard", "--host", "0.0.0.0"], 2, "every interface"),
    (["habitat", "fake", "nope.yaml"], 2, "arena file not found"),
    (["habitat", "fake", "ARENA", "--frame-loss", "2"], 2, "a probability"),
    (["bench", "habitat", "nope.yaml"], 2, "arena file not found"),
])
def test_bad_input_is_a_message_and_an_exit_status(capsys, args, code, message):
    from hexplan.cli import main

    free = str(free_ports(1)[0])
    argv = [str(ROOT / "arenas" / "cellworld-2022.yaml") if a == "ARENA" else a.replace("FREE", free) for a in args]
    assert main(argv) == code
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


# --- frames judged on sense ----------------------------------------------------------------------------

def test_frame_judge_follows_a_restart_rejects_forgeries_and_drops_overtaken_frames(problem):
    from hexplan_plugins.habitat._frames import FrameBounds, FrameJudge

    cells = Cells(problem)
    counts = {k: 0 for k in ("frames_lost", "rejected", "old", "resyncs", "tracker_restarts")}
    judge = FrameJudge(cells, FrameBounds(), 1.0, counts)
    start = cells.xy[int(problem.world.start)]
    goal = cells.xy[int(problem.world.goal)]
    clock = {"wall": 100.0}

    def step(frame, stamp, xy=start):
        clock["wall"] += 1 / 90
        return judge.judge({"frame": frame, "time_stamp": stamp, "x": float(xy[0]), "y": float(xy[1]), "wall": clock["wall"]})

    on = 60.0  # the tracker has been running for a minute
    assert [step(f, on + f / 90) for f in range(1, 11)] == ["accept"] * 10
    assert step(10**9, on + 11 / 90) == "rejected"  # a forged number
    assert step(11, on + 11 / 90, goal) == "rejected"  # a jump across the arena in one frame
    assert step(12, on + 12 / 90) == "accept" and judge.track.last["frame"] == 12  # the real track goes on
    assert step(9, on + 9 / 90) == "old" and step(12, on + 12 / 90) == "old"  # overtaken on its way, or twice
    assert step(13, on + 13 / 90, (5.0, 5.0)) == "rejected"  # off the arena
    t_before = judge.track.last["t"]
    # the tracker restarts: numbers from 1, time stamps from 0; followed after resync_frames frames
    assert [step(f, f / 90) for f in (1, 2, 3)] == ["rejected", "rejected", "resync"]
    assert counts["tracker_restarts"] == 1 and judge.track.last["frame"] == 3
    assert judge.track.last["t"] > t_before  # the episode's clock did not jump back
    assert step(4, 4 / 90) == "accept"
    assert counts["rejected"] == 3 and counts["frames_lost"] == 1  # frame 11 (rejected) is the one lost
    # delay: frames arriving later than the least delayed one by more and more
    for f in range(5, 15):
        clock["wall"] += 0.05
        judge.judge({"frame": f, "time_stamp": f / 90, "x": float(start[0]), "y": float(start[1]), "wall": clock["wall"]})
    assert judge.track.last["delay"] > 0.3


@pytest.mark.parametrize("after", ["stall", "jump", "restart"])
def test_a_late_frame_before_a_gap_hands_its_lateness_to_no_frame_after_it(problem, after):
    """A frame that came 0.7 s late (a relay's backlog, a tracker that was held up), then a gap: the frames
    after it, on time, read no delay, and the frames the tracker skipped are counted lost (a restart's
    numbers cannot say how many). Before, the resync's shift carried the 0.7 s to every later frame."""
    from hexplan_plugins.habitat._frames import FrameBounds, FrameJudge

    cells = Cells(problem)
    counts = {k: 0 for k in ("frames_lost", "rejected", "old", "resyncs", "tracker_restarts")}
    judge = FrameJudge(cells, FrameBounds(), 1.0, counts)
    start, goal = cells.xy[int(problem.world.start)], cells.xy[int(problem.world.goal)]
    fps, on = 30, 60.0  # the tracker has been running for a minute

    def step(frame, stamp, arrival, xy=start):
        return judge.judge({"frame": frame, "time_stamp": stamp, "x": float(xy[0]), "y": float(xy[1]), "wall": 1000.0 + arrival})

    assert [step(f, on + f / fps, f / fps) for f in range(1, 11)] == ["accept"] * 10
    assert step(11, on + 11 / fps, 11 / fps + 0.7) == "accept"
    assert judge.track.last["delay"] == pytest.approx(0.7, abs=1e-3)
    if after == "stall":  # frames 12..100 never sent: the track goes on over the gap
        last = 103
        assert [step(f, on + f / fps, f / fps) for f in range(101, last + 1)] == ["accept"] * 3
        assert counts["frames_lost"] == 89
    elif after == "jump":  # frames 12 and 13 lost, and the prey is across the arena: on the tracker's own clock
        last = 16
        assert [step(f, on + f / fps, f / fps, goal) for f in range(14, last + 1)] == ["rejected", "rejected", "resync"]
        assert counts["resyncs"] == 1 and counts["frames_lost"] == 2
    else:  # 3 s on, numbers and time stamps from 1 and 0 again
        last = 103
        assert [step(f - 100, (f - 100) / fps, f / fps) for f in range(101, last + 1)] == ["rejected", "rejected", "resync"]
        assert counts["tracker_restarts"] == 1 and counts["frames_lost"] == 0
    assert judge.track.last["delay"] == pytest.approx(0.0, abs=1e-3)
    assert judge.track.last["t"] == pytest.approx(on + last / fps, abs=1e-3)  # the episode's clock neither lost nor gained
