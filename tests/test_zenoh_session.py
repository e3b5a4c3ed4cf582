"""One session per rig over Zenoh: forged messages are counted and dropped, a second agent is refused,
the link is authenticated by the rig's key file, and the agent's step counts are the rig's.

The rig runs faster than real time (``--time-scale``) so that episodes take a fraction of a second;
nothing asserts on timing.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from hexplan import Decision
from hexplan.arena import load_arena
from hexplan.assemble import make_problem
from hexplan_plugins.transports import _protocol as proto
from hexplan_plugins.transports._link import KEY_USER, default_key_file, rig_password, session_config
from hexplan_plugins.transports._rig_process import RigProcess
from hexplan_plugins.transports.zenoh import ZenohParams, ZenohTransport

ROOT = Path(__file__).resolve().parents[1]
ARENA = ROOT / "arenas" / "open.yaml"


@pytest.fixture(autouse=True)
def keys(tmp_path, monkeypatch):
    """Rig key files of this test only (the rig and agents started here inherit the variable)."""
    monkeypatch.setenv("HEXPLAN_RIG_KEYS", str(tmp_path / "keys"))
    return tmp_path / "keys"


def agent_cmd(endpoint: str, episodes: int, log: Path, agent: str, *extra: str) -> list[str]:
    return [sys.executable, "-m", "hexplan", "run", str(ARENA), "--planner", "shortest-path", "--episodes", str(episodes),
            "--seed", "3", "--transport", "zenoh", "--connect", endpoint, "--transport-opt", f"agent={agent}",
            "--json", "--quiet", "--log", str(log), *extra]


def ends(log: Path) -> list[dict]:
    return [json.loads(line) for line in log.read_text().splitlines() if '"type":"end"' in line]


def rig_steps(rig: RigProcess) -> list[tuple[str, int]]:
    out = []
    for line in rig.lines:
        m = re.match(r"episode \d+ \((\S+)\): (\w+) after (\d+) steps", line)
        if m:
            out.append((m.group(2), int(m.group(3))))
    return out


def test_forged_messages_from_another_local_process_are_counted_and_never_obeyed(tmp_path, keys):
    """A process of the same user (it has the key) floods forged stop, start, command, ended and tracking."""
    import zenoh

    rig = RigProcess(ARENA, "--time-scale", "5", start_timeout=60)
    log = tmp_path / "alice.jsonl"
    stop_forging = threading.Event()
    sent = {"n": 0}
    try:
        # a process without the rig's key cannot even join the link
        with pytest.raises(zenoh.ZError):
            zenoh.open(session_config("client", connect=[rig.endpoint]))
        # one with the key (the same user) can publish anything, but knows no session token
        password = rig_password(default_key_file("rig"))
        forger = zenoh.open(session_config("client", connect=[rig.endpoint], auth={"user": KEY_USER, "password": password}))
        keys_ = proto.Keys("rig")
        pubs = {k: forger.declare_publisher(getattr(keys_, k)) for k in ("control", "command", "episode", "tracking")}

        def forge() -> None:
            fake = "f" * 32
            while not stop_forging.is_set():
                for e in range(6):
                    for which, msg in (
                        ("control", {"type": "stop", "episode": e, "agent": "alice", "session": fake}),
                        ("control", {"type": "start", "episode": e, "seed": 1, "agent": "mallory", "world": "85f1dae365a31274",
                                     "nonce": "n", "session": None}),
                        ("control", {"type": "start", "episode": e + 1, "seed": 1, "agent": "alice", "world": "85f1dae365a31274",
                                     "nonce": "n", "session": fake}),
                        ("command", {"type": "command", "episode": e, "step": 0, "cell": 1, "kind": "next", "agent": "alice",
                                     "session": fake}),
                        ("episode", {"type": "ended", "episode": e, "seq": 0, "agent": "alice", "session": fake, "outcome": "capture",
                                     "steps": 1, "time": 0.1, "prey": {"cell": 0, "x": 0, "y": 0}, "predator": None,
                                     "faults": {"forged": 99}}),
                        ("tracking", {"type": "tracking", "episode": e, "session": fake, "seq": 10**6, "step": 99, "time": 1.0,
                                      "next_step_in": 0.1, "prey": {"cell": 0, "x": 0, "y": 0}, "predator": None,
                                      "outcome": "capture"}),
                    ):
                        pubs[which].put(proto.encode({"v": proto.VERSION, "rig": "rig", **msg}))
                        sent["n"] += 1
                stop_forging.wait(0.01)

        # once alice holds the rig (a forger that takes a free rig first is a refused run, not an interrupted one)
        proc = subprocess.Popen(agent_cmd(rig.endpoint, 6, log, "alice"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None and not (log.exists() and '"type":"step"' in log.read_text()):
            time.sleep(0.02)
        forging = threading.Thread(target=forge, daemon=True)
        forging.start()
        out, err = proc.communicate(timeout=240)
        done = SimpleNamespace(returncode=proc.returncode, stderr=err)
        stop_forging.set()
        forging.join(5)
        forger.close()
    finally:
        stop_forging.set()
        counts = rig.stop()["faults"]
    assert done.returncode == 0, done.stderr
    results = ends(log)
    assert len(results) == 6 and all(r["outcome"] in ("goal", "capture", "timeout") for r in results)  # none interrupted
    assert sent["n"] > 100
    assert counts["forged_in"] > 0 and counts["refused_starts"] > 0  # the rig saw them and dropped them
    assert sum(r["faults"]["forged"] for r in results) > 0  # so did the agent
    assert all(r["faults"].get("rig_forged", 0) != 99 for r in results)  # a forged 'ended' never became the counters
    assert [s for _, s in rig_steps(rig)] == [r["steps"] for r in results]  # and every step count is the rig's


def test_a_second_agent_is_refused_while_the_first_runs(tmp_path):
    rig = RigProcess(ARENA, "--time-scale", "2", start_timeout=60)
    first_log, second_log = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    try:
        first = subprocess.Popen(agent_cmd(rig.endpoint, 4, first_log, "agent-a"), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and first.poll() is None:
            if first_log.exists() and '"type":"step"' in first_log.read_text():
                break
            time.sleep(0.05)
        assert first.poll() is None, first.communicate()[1]
        second = subprocess.run(agent_cmd(rig.endpoint, 2, second_log, "agent-b"), capture_output=True, text=True, timeout=120)
        out, err = first.communicate(timeout=240)
        # once the first is done the rig is free again
        third = subprocess.run(agent_cmd(rig.endpoint, 1, tmp_path / "c.jsonl", "agent-c"), capture_output=True, text=True, timeout=120)
    finally:
        counts = rig.stop()["faults"]
    assert second.returncode != 0
    assert "serving another agent (agent-a)" in second.stderr and "Traceback" not in second.stderr, second.stderr
    assert first.returncode == 0, err
    assert [r["outcome"] for r in ends(first_log)].count("interrupted") == 0 and len(ends(first_log)) == 4
    assert third.returncode == 0, third.stderr
    assert counts["refused_starts"] >= 1 and counts["episodes"] == 5


def test_a_key_file_others_can_read_is_refused(tmp_path):
    key = tmp_path / "rig.key"
    key.write_text(f"{KEY_USER}:secret\n")
    key.chmod(0o644)
    with pytest.raises(Exception, match="chmod 600"):
        rig_password(key)
    key.chmod(0o600)
    assert rig_password(key) == "secret"
    made = rig_password(tmp_path / "new" / "rig.key", create=True)
    assert len(made) == 32 and (tmp_path / "new" / "rig.key").stat().st_mode & 0o777 == 0o600
    assert (tmp_path / "new").stat().st_mode & 0o077 == 0


# --- the agent's accounting, messages fed by hand (no network) --------------------------------------

class _Sample(SimpleNamespace):
    pass


def sample(key: str, msg: dict) -> _Sample:
    payload = proto.encode({"v": proto.VERSION, "rig": "rig", **msg})
    return _Sample(key_expr=key, payload=SimpleNamespace(to_bytes=lambda: payload))


@pytest.fixture()
def agent(monkeypatch):
    monkeypatch.setattr(ZenohTransport, "_connect", lambda self, initial=False: None)
    problem = make_problem(load_arena(ARENA))
    transport = ZenohTransport(problem, ZenohParams(agent="me"))
    yield transport
    transport.close()


def position(cell: int) -> dict:
    return {"cell": cell, "x": 0.0, "y": 0.0}


def tracking(episode: int, session: str, seq: int, step: int, prey: int, outcome=None) -> dict:
    return {"type": "tracking", "episode": episode, "session": session, "seq": seq, "step": step, "time": 0.144 * step,
            "next_step_in": 0.144, "prey": position(prey), "predator": position(300), "outcome": outcome}


def ended(episode: int, session: str, steps: int, prey: int, faults: dict) -> dict:
    return {"type": "ended", "episode": episode, "seq": 9, "agent": "me", "session": session, "outcome": "goal",
            "steps": steps, "time": 0.144 * steps, "prey": position(prey), "predator": position(300), "faults": faults}


def begin(agent, episode: int, session: str) -> None:
    k = agent.keys
    agent.episode, agent.nonce, agent.started, agent.ended, agent.tracking = episode, f"n{episode}", None, None, None
    agent._on_sample(sample(k.episode, {"type": "started", "episode": episode, "seq": 0, "agent": "me", "nonce": f"n{episode}",
                                        "session": session, "seed": 1, "world": agent.world_key, "period": 0.144, "time_scale": 1.0}))
    assert agent.session_token == session


def test_the_final_step_comes_from_ended_when_it_overtakes_the_last_tracking(agent):
    k, world = agent.keys, agent.problem.world
    begin(agent, 0, "s0")
    near_goal = int(world.path(world.start, world.goal)[-2])
    agent._on_sample(sample(k.tracking, tracking(0, "s0", 1, 20, near_goal)))
    agent.last = agent._observe(*agent.tracking)
    agent._on_sample(sample(k.episode, ended(0, "s0", 21, int(world.goal), {"late_commands": 0})))  # before step 21's tracking
    obs = agent.act(Decision(cell=int(world.goal)))
    assert obs.done and obs.step == 21 and obs.prey == int(world.goal) and obs.outcome == "goal"


def test_forged_and_late_messages_never_touch_the_current_episode(agent):
    k = agent.keys
    begin(agent, 0, "s0")
    agent._on_sample(sample(k.episode, ended(0, "s0", 5, 3, {"late_commands": 7})))
    begin(agent, 1, "s1")
    agent.rig_counts = {}
    agent._on_sample(sample(k.episode, ended(0, "s0", 5, 3, {"late_commands": 7})))  # episode 0's ended, repeated late
    agent._on_sample(sample(k.episode, ended(1, "forged", 1, 3, {"late_commands": 99})))  # this episode, no token
    agent._on_sample(sample(k.tracking, tracking(1, "forged", 50, 9, 3, outcome="capture")))
    assert agent.ended is None and agent.rig_counts == {} and agent.tracking is None
    assert agent.counts["stray"] == 1 and agent.counts["forged"] == 2
    # a 'started' for our name and episode that answers no request of ours
    agent._on_sample(sample(k.episode, {"type": "started", "episode": 1, "seq": 1, "agent": "me", "nonce": "other",
                                        "session": "evil", "seed": 1, "world": agent.world_key, "period": 0.144, "time_scale": 1.0}))
    assert agent.session_token == "s1" and agent.counts["forged"] == 3
    agent._on_sample(sample(k.episode, ended(1, "s1", 4, 3, {"late_commands": 1})))
    assert agent.ended is not None and agent.rig_counts == {"late_commands": 1}


def _openssl(*args: str, cwd: Path) -> None:
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=60)


@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl command to make test certificates")
def test_a_configuration_file_with_a_tls_endpoint_listens_on_tls(tmp_path):
    from hexplan_plugins.transports._rig_process import free_endpoint

    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.pem", "-days", "2",
             "-subj", "/CN=hexplan-test-ca", "-addext", "basicConstraints=critical,CA:TRUE", "-addext", "keyUsage=critical,keyCertSign",
             cwd=tmp_path)
    _openssl("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "rig.key", "-out", "rig.csr", "-subj", "/CN=localhost", cwd=tmp_path)
    (tmp_path / "ext.cnf").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=CA:FALSE\nextendedKeyUsage=serverAuth\n")
    _openssl("x509", "-req", "-in", "rig.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial", "-out", "rig.pem",
             "-days", "2", "-extfile", "ext.cnf", cwd=tmp_path)
    port = free_endpoint().rsplit(":", 1)[1]
    (tmp_path / "rig.json5").write_text(f'{{ mode: "peer", listen: {{ endpoints: ["tls/localhost:{port}"] }}, transport: {{ link: {{ tls: '
                                        f'{{ listen_private_key: "{tmp_path}/rig.key", listen_certificate: "{tmp_path}/rig.pem" }} }} }} }}')
    (tmp_path / "agent.json5").write_text(f'{{ mode: "client", connect: {{ endpoints: ["tls/localhost:{port}"] }}, transport: {{ link: '
                                          f'{{ tls: {{ root_ca_certificate: "{tmp_path}/ca.pem" }} }} }} }}')
    # no --listen: the file's TLS endpoint is the one, not the tcp/127.0.0.1:7447 default
    rig = subprocess.Popen([sys.executable, "-m", "hexplan", "rig", str(ARENA), "--zenoh-config", str(tmp_path / "rig.json5"),
                            "--time-scale", "10"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = rig.stderr.readline()
        assert f"listening on tls/localhost:{port}" in first, first + rig.stderr.read()
        log = tmp_path / "run.jsonl"
        done = subprocess.run([sys.executable, "-m", "hexplan", "run", str(ARENA), "--planner", "shortest-path", "--episodes", "2",
                               "--transport", "zenoh", "--transport-opt", f"zenoh_config={tmp_path / 'agent.json5'}",
                               "--json", "--quiet", "--log", str(log)], capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        assert [r["outcome"] != "interrupted" for r in ends(log)] == [True, True]
        # and a plain (non-TLS) session finds no rig there
        import zenoh

        with pytest.raises(zenoh.ZError):
            zenoh.open(session_config("client", connect=[f"tcp/127.0.0.1:{port}"])).close()
    finally:
        rig.terminate()
        rig.communicate(timeout=20)
