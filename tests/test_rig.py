"""The rig emulator's message handling, without a network: what it accepts, rejects and counts."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from hexplan.arena import load_arena
from hexplan.assemble import make_problem
from hexplan.cli import main
from hexplan_plugins.transports import _protocol as proto
from hexplan_plugins.transports._rig import LinkFaults, RigEmulator

ARENA = "name: small\nlayout: {radius: 5}\nobstacles: [12, 13, 14, 30, 31]\n"


@pytest.fixture(scope="module")
def arena_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("rig") / "small.yaml"
    path.write_text(ARENA)
    return path


@pytest.fixture()
def rig(arena_file):
    problem = make_problem(load_arena(arena_file))
    emulator = RigEmulator(problem, "tcp/127.0.0.1:0", say=lambda line: None)
    sent = []
    emulator._put = lambda which, payload: sent.append((which, proto.decode(payload)))  # no session: capture
    emulator.sent = sent
    return emulator


def start(rig, episode=0, seed=1, world=None):
    return proto.encode({"v": 1, "type": "start", "rig": "rig", "episode": episode, "seed": seed, "agent": "a",
                         "world": world or rig.problem.world.key})


def command(rig, step, cell, episode=0, kind="next"):
    return proto.encode({"v": 1, "type": "command", "rig": "rig", "episode": episode, "step": step, "cell": cell,
                         "kind": kind, "agent": "a"})


def test_start_answers_started_and_tracking(rig):
    now = time.perf_counter()
    rig._handle(rig.keys.control, start(rig), now)
    kinds = [m["type"] for _, m in rig.sent]
    assert kinds == ["started", "tracking"]
    started = rig.sent[0][1]
    assert started["world"] == rig.problem.world.key and started["period"] == pytest.approx(rig.world.period)
    track = rig.sent[1][1]
    assert track["step"] == 0 and track["prey"]["cell"] == rig.problem.world.start
    # a repeated start (the agent missed 'started') is answered again, not restarted
    rig._handle(rig.keys.control, start(rig), now + 0.01)
    assert [m["type"] for _, m in rig.sent][-1] == "started" and rig.counts["episodes"] == 1


def test_garbage_and_foreign_messages_are_counted_not_fatal(rig):
    now = time.perf_counter()
    for payload in (b"not json", b"\xff", b"{}", json.dumps({"v": 1, "type": "command"}).encode(),
                    b'{"v":1,"type":"shutdown","path":"/etc/passwd"}'):
        rig._handle(rig.keys.command, payload, now)
    assert rig.counts["rejected_in"] == 5
    rig._handle("hexplan/other/command", command(rig, 0, 1), now)
    rig._handle(rig.keys.command, start(rig), now)  # a start on the command key
    rig._handle(rig.keys.control, start(rig, world="0123456789abcdef"), now)  # another arena
    assert rig.counts["unexpected_in"] == 2 and rig.counts["rejected_in"] == 6
    assert rig.episode is None and rig.sent == []


def test_commands_move_the_prey_late_ones_are_dropped(rig):
    now = time.perf_counter()
    rig._handle(rig.keys.control, start(rig), now)
    path = rig.problem.world.path(rig.problem.world.start, rig.problem.world.goal)
    rig._handle(rig.keys.command, command(rig, 0, path[1]), now)
    rig._advance(rig.episode.origin + rig.world.period / rig.scale + 1e-6)
    assert rig.world.step == 1 and rig.world.prey == path[1]
    rig._handle(rig.keys.command, command(rig, 0, path[2]), now)  # for a step already past
    assert rig.counts["late_commands"] == 1
    rig._handle(rig.keys.command, command(rig, 1, path[3]), now)  # not a neighbour
    assert rig.counts["illegal_commands"] == 1
    rig._advance(rig.episode.origin + 2 * rig.world.period / rig.scale + 1e-6)
    assert rig.world.prey == path[1] and rig.counts["deadline_misses"] == 1  # no valid command: held


def test_stop_and_silence_end_the_episode_interrupted(rig):
    now = time.perf_counter()
    rig._handle(rig.keys.control, start(rig), now)
    rig._handle(rig.keys.control, proto.encode({"v": 1, "type": "stop", "rig": "rig", "episode": 0, "agent": "a"}), now)
    ended = [m for _, m in rig.sent if m["type"] == "ended"]
    assert len(ended) == 1 and ended[0]["outcome"] == "interrupted"
    assert rig.world.done


def test_loss_and_corruption_follow_their_probabilities(arena_file):
    problem = make_problem(load_arena(arena_file))
    rig = RigEmulator(problem, "tcp/127.0.0.1:0", faults=LinkFaults(loss=0.2, malformed=0.1), seed=4, say=lambda line: None)
    got = []
    rig._put = lambda which, payload: got.append(payload)
    for _ in range(2000):
        rig._heartbeat(time.perf_counter())
    bad = 0
    for payload in got:
        try:
            proto.decode(payload)
        except proto.ProtocolError:
            bad += 1
    assert 1450 < len(got) < 1750  # ~80% delivered
    assert 0.05 < bad / len(got) < 0.15
    assert rig.counts["dropped_out"] + len(got) == 2000


def test_rig_command_rejects_bad_flags(arena_file, capsys):
    assert main(["rig", str(arena_file), "--loss", "1.5"]) == 2
    assert main(["rig", str(arena_file), "--listen", "tcp/10.0.0.1:7447"]) == 2
    assert main(["rig", str(arena_file), "--listen", "bogus"]) == 2
    assert main(["rig", str(arena_file), "--disconnect-for", "2"]) == 2
    err = capsys.readouterr().err
    assert "loopback" in err and "Traceback" not in err


def test_position_noise_snaps_to_free_cells(arena_file):
    problem = make_problem(load_arena(arena_file))
    rig = RigEmulator(problem, "tcp/127.0.0.1:0", noise_m=0.3, seed=2, say=lambda line: None)
    cells = {rig._position(int(problem.world.start))["cell"] for _ in range(200)}
    assert len(cells) > 1 and all(problem.world.free[c] for c in cells)
    assert np.isfinite([rig._position(5)["x"] for _ in range(10)]).all()
