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
    emulator = RigEmulator(problem, "tcp/127.0.0.1:0", say=lambda line: None, key_file=str(arena_file.parent / "rig.key"))
    sent = []
    emulator._put = lambda which, payload: sent.append((which, proto.decode(payload)))  # no session: capture
    emulator.sent = sent
    return emulator


def start(rig, episode=0, seed=1, world=None, agent="a", nonce="n0", session=None):
    return proto.encode({"v": 2, "type": "start", "rig": "rig", "episode": episode, "seed": seed, "agent": agent,
                         "world": world or rig.problem.world.key, "nonce": nonce, "session": session})


def session(rig):
    return rig.episode.session if rig.episode is not None else "none"


def command(rig, step, cell, episode=0, kind="next", token=None):
    return proto.encode({"v": 2, "type": "command", "rig": "rig", "episode": episode, "step": step, "cell": cell,
                         "kind": kind, "agent": "a", "session": token or session(rig)})


def stop(rig, episode=0, token=None, agent="a"):
    return proto.encode({"v": 2, "type": "stop", "rig": "rig", "episode": episode, "agent": agent, "session": token or session(rig)})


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
    rig._handle(rig.keys.control, start(rig, world="0123456789abcdef"), now)  # another arena: refused, and told
    assert rig.counts["unexpected_in"] == 1 and rig.counts["rejected_in"] == 6 and rig.counts["refused_starts"] == 1
    assert rig.episode is None and [(m["type"], m["reason"]) for _, m in rig.sent] == [("refused", "world")]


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
    rig._handle(rig.keys.control, stop(rig), now)
    ended = [m for _, m in rig.sent if m["type"] == "ended"]
    assert len(ended) == 1 and ended[0]["outcome"] == "interrupted"
    assert rig.world.done


def test_loss_and_corruption_follow_their_probabilities(arena_file):
    problem = make_problem(load_arena(arena_file))
    rig = RigEmulator(problem, "tcp/127.0.0.1:0", faults=LinkFaults(loss=0.2, malformed=0.1), seed=4, say=lambda line: None,
                      key_file=str(arena_file.parent / "rig.key"))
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
    rig = RigEmulator(problem, "tcp/127.0.0.1:0", noise_m=0.3, seed=2, say=lambda line: None, key_file=str(arena_file.parent / "rig.key"))
    cells = {rig._position(int(problem.world.start))["cell"] for _ in range(200)}
    assert len(cells) > 1 and all(problem.world.free[c] for c in cells)
    assert np.isfinite([rig._position(5)["x"] for _ in range(10)]).all()


def test_one_agent_at_a_time_and_only_its_session_is_obeyed(rig):
    now = time.perf_counter()
    rig._handle(rig.keys.control, start(rig, nonce="n-a"), now)
    token = rig.episode.session
    assert rig.sent[0][1]["session"] == token and rig.sent[0][1]["nonce"] == "n-a"
    assert all(m["session"] == token for _, m in rig.sent if m["type"] == "tracking")
    # another agent, or a forger with no token, asks to start: refused, the running episode untouched
    rig._handle(rig.keys.control, start(rig, agent="b", nonce="n-b"), now)
    rig._handle(rig.keys.control, start(rig, episode=1, nonce="n-forged"), now)  # the same name, no session
    refused = [m for _, m in rig.sent if m["type"] == "refused"]
    assert [(m["agent"], m["reason"], m["serving"]) for m in refused] == [("b", "busy", "a"), ("a", "busy", "a")]
    assert rig.counts["refused_starts"] == 2 and rig.episode.session == token and not rig.world.done
    # stop and command without the token: counted, dropped, never acted on
    rig._handle(rig.keys.control, stop(rig, token="0" * 32), now)
    path = rig.problem.world.path(rig.problem.world.start, rig.problem.world.goal)
    rig._handle(rig.keys.command, command(rig, 0, path[1], token="f" * 32), now)
    assert rig.counts["forged_in"] == 2 and not rig.world.done and not rig.world.fresh
    # the agent it serves starts its next episode with its session: accepted, a new token
    rig._handle(rig.keys.control, start(rig, episode=1, nonce="n-a1", session=token), now)
    assert rig.episode.index == 1 and rig.episode.session != token
    # a late word of the previous episode is not a forgery, and not obeyed either
    rig._handle(rig.keys.command, command(rig, 0, path[1], token=token), now)
    assert rig.counts["forged_in"] == 2 and rig.counts["unexpected_in"] == 1
    # its stop frees the rig for anyone
    rig._handle(rig.keys.control, stop(rig, episode=1), now)
    rig._handle(rig.keys.control, start(rig, agent="b", nonce="n-b2"), now)
    assert rig.episode.agent == "b" and rig.counts["refused_starts"] == 2


def test_a_silent_agent_frees_the_rig(rig):
    now = time.perf_counter()
    rig._handle(rig.keys.control, start(rig, nonce="n-a"), now)
    later = now + rig.agent_timeout + 0.1
    rig._handle(rig.keys.control, start(rig, agent="b", nonce="n-b"), later)
    assert rig.episode.agent == "b"


def test_ended_reports_the_final_step_and_cells(rig):
    now = time.perf_counter()
    rig._handle(rig.keys.control, start(rig), now)
    world = rig.problem.world
    path = world.path(world.start, world.goal)
    for step, cell in enumerate(path[1:]):
        rig._handle(rig.keys.command, command(rig, step, cell), now)
        rig._advance(rig.episode.origin + (step + 1) * rig.world.period / rig.scale + 1e-6)
        if rig.world.done:
            break
    ended = [m for _, m in rig.sent if m["type"] == "ended"]
    last_tracking = [m for _, m in rig.sent if m["type"] == "tracking"][-1]
    assert len(ended) == 1 and ended[0]["steps"] == rig.world.step == last_tracking["step"]
    assert ended[0]["prey"]["cell"] == last_tracking["prey"]["cell"] and ended[0]["session"] == rig.episode.session
