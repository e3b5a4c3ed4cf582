"""The habitat on one machine, as separate processes on 127.0.0.1: the lab's own tracking and experiment
servers (PyPI), the fake habitat and the prey guard, with hexplan's agent on the ``habitat`` transport.

Nothing asserts on timing. The fake habitat runs faster than real time, and its camera at 20-30 frames
per habitat second (120 steps a wall second), because the lab's Python tracking server relays about 360 steps per wall second on this
machine before it falls behind (docs/habitat.md); the bench runs 90 frames/s in real time.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hexplan.agent import Session

ROOT = Path(__file__).resolve().parents[1]
ARENA = ROOT / "arenas" / "cellworld-2022.yaml"


def lab_installed() -> bool:
    try:
        import cellworld_experiment_service  # noqa: F401
        import cellworld_tracking  # noqa: F401
    except ImportError:
        return False
    return True


needs_lab = pytest.mark.skipif(not lab_installed(), reason="the lab's servers are not installed: pip install -e '.[dev]'")


def read_log(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def episodes_of(records: list[dict]) -> dict[int, dict]:
    out: dict[int, dict] = {}
    for r in records:
        if r["type"] in ("step", "end"):
            ep = out.setdefault(r["episode"], {"steps": [], "end": None})
            if r["type"] == "step":
                assert ep["end"] is None, "a step after its episode's end"
                ep["steps"].append(r)
            else:
                assert ep["end"] is None, "two end records"
                ep["end"] = r
    return out


@needs_lab
def test_twenty_tlppo_episodes_in_the_fake_habitat(tmp_path):
    from hexplan_plugins.habitat.bench import Habitat
    from hexplan_plugins.habitat.preflight import preflight

    episodes = 20
    with Habitat(ARENA, tmp_path, time_scale=3.0, seed=3, fake_flags=("--fps", "20")) as habitat:
        # the pre-flight check sees every service and the tracking, and does not arm the guard
        ports = habitat.ports
        check = preflight("127.0.0.1", {"tracking": ports["tracking"], "experiment": ports["experiment"], "prey": ports["guard"],
                                        "predator": ports["predator"]}, 0.3, 2.0)
        assert check["ok"], check
        assert check["tracking"]["prey"]["steps"] > 0 and check["tracking"]["predator"]["steps"] > 0
        # generous limits: a loaded machine may stall a process for a while, and that is not what this tests
        options = {**habitat.options, "stop_after": 5.0, "tracking_timeout": 10.0, "max_delay_ms": 20000.0, "controller_timeout": 5.0}
        with Session(ARENA, "tlppo", 100, transport="habitat", transport_options=options) as session:
            results = session.play(5, range(episodes), log=tmp_path / "run.jsonl")
        reports = habitat.stop()
        experiments = habitat.experiments()

    assert [r["outcome"] for r in results if r["outcome"] not in ("goal", "capture", "timeout")] == []
    # the experiment service recorded every episode's start and finish, and the captures it was told of
    assert len(experiments) == 1
    recorded = experiments[0]["episodes"]
    assert len(recorded) == episodes
    assert all(ep["start_time"] and ep["end_time"] and ep["end_time"] >= ep["start_time"] for ep in recorded)
    captured = [i for i, r in enumerate(results) if r["outcome"] == "capture"]
    assert [i for i, ep in enumerate(recorded) if ep["captures"]] == captured
    fake = reports["fake habitat"]
    assert fake["counts"]["captures_reported"] == len(captured)
    assert fake["counts"]["episodes_started"] == fake["counts"]["episodes_finished"] == episodes
    assert fake["counts"]["frames_lost"] > 0  # the camera loses frames, and the agent counts them
    assert sum(r["faults"]["frames_lost"] for r in results) > 0
    # the log is complete: a header, every step with its tracking, one end per episode
    records = read_log(tmp_path / "run.jsonl")
    assert records[0]["type"] == "run" and records[0]["transport"] == "habitat"
    eps = episodes_of(records)
    assert sorted(eps) == list(range(episodes))
    for index, ep in eps.items():
        assert ep["end"] is not None and ep["end"]["outcome"] == results[index]["outcome"]
        assert [s["step"] for s in ep["steps"]] == list(range(len(ep["steps"])))
        frames = [s["tracking"]["frame"] for s in ep["steps"]]
        assert frames == sorted(frames) and all("time_stamp" in s["tracking"] and "heading" in s["tracking"] for s in ep["steps"])
        stamps = [s["tracking"]["time_stamp"] for s in ep["steps"]]
        assert stamps == sorted(stamps)
    goals = [ep for ep in eps.values() if ep["end"]["outcome"] == "goal"]
    assert goals and all(ep["end"]["prey"] == records[0]["arena"]["goal"] for ep in goals)
    # destinations went out, within the lab's 5 s expiry
    assert fake["counts"]["destinations"] > 0 and fake["counts"]["destinations_expired"] == 0
    assert reports["prey guard"]["guard"]["trips"] <= 1  # at most the agent leaving at the end, never the check


@needs_lab
def test_faults_tracker_stall_prey_restart_and_agent_killed(tmp_path):
    """Episode 0: the tracker stalls for 2 s. Episode 1: the prey controller restarts. Episode 2: the
    agent is killed; the guard stops the prey robot and finishes the episode."""
    from hexplan_plugins.habitat.bench import Habitat

    # the stall 1 s into the episode: an earlier one can fall before the agent's first frame, which its
    # start waits for (the stall is then a slow start, with no stale step)
    flags = ("--fps", "30", "--stall-episode", "0", "--stall-at", "1.0", "--stall-for", "2.0",
             "--prey-restart-episode", "1", "--prey-restart-at", "0.3", "--prey-restart-for", "1.0")
    log = tmp_path / "run.jsonl"
    # twice real time: 180 steps a wall second, well within what the lab's tracking server relays without
    # a backlog (a backlog would hide part of the stall from the agent)
    with Habitat(ARENA, tmp_path, time_scale=2.0, seed=1, fake_flags=flags, agent_timeout=1.0) as habitat:
        # the 2 s stall must stay a stall, not a lost tracker (tracking_timeout is habitat seconds)
        opts = [f"-o{k}={v}" for k, v in {**habitat.options, "stop_after": 5.0, "tracking_timeout": 8.0, "max_delay_ms": 20000.0,
                                          "controller_timeout": 5.0}.items()]
        agent = subprocess.Popen([sys.executable, "-m", "hexplan", "run", str(ARENA), "-p", "tlppo", "-b", "100", "-n", "3",
                                  "--seed", "2", "-t", "habitat", *opts, "--log", str(log), "--quiet"],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            give_up = time.monotonic() + 120
            while time.monotonic() < give_up:
                if log.exists():
                    steps = [r for r in read_log_partial(log) if r["type"] == "step" and r["episode"] == 2]
                    if len(steps) >= 3:
                        break
                assert agent.poll() is None, agent.stderr.read()
                time.sleep(0.05)
            else:
                pytest.fail("the agent never reached episode 2")
            os.kill(agent.pid, signal.SIGKILL)
            agent.wait(timeout=10)
            killed_at = len(read_log_partial(log))
            time.sleep(1.5)  # the guard acts on the closed connection at once; give the stop time to land
        finally:
            if agent.poll() is None:
                agent.kill()
                agent.wait()
        reports = habitat.stop()
        experiments = habitat.experiments()

    records = read_log(log)
    assert len(records) == killed_at  # every record was flushed as it went; nothing was lost or cut
    eps = episodes_of(records)
    assert eps[0]["end"] is not None and eps[1]["end"] is not None and eps[2]["end"] is None
    stall = eps[0]["end"]
    # the stall: stale steps counted, the agent held, the episode went on to an outcome
    assert stall["outcome"] in ("goal", "capture", "timeout")
    assert stall["faults"]["stale"] >= 5 and stall["stale_steps"] >= 5
    assert stall["faults"]["frames_lost"] >= reports["fake habitat"]["counts"]["frames_stalled"] > 0  # every stalled frame counted
    assert all(s["decision"] == s["prey"] for s in eps[0]["steps"] if s.get("stale"))
    # the restart: counted by the fake, the guard reconnected; a destination the guard answered "fail" means
    # the robot did not play the episode: interrupted with its reason, never scored (issue 25)
    assert eps[1]["end"]["outcome"] == "interrupted" and eps[1]["end"]["reason"] == "prey controller unreachable"
    fake = reports["fake habitat"]
    guard = reports["prey guard"]["guard"]
    assert fake["counts"]["prey_restarts"] == 1 and guard["upstream_reconnects"] >= 1
    # destinations sent while it was down were answered "fail" by the guard and counted on both sides
    assert guard["unanswered"] >= 1 and eps[1]["end"]["faults"]["prey_refused"] >= 1
    assert fake["counts"]["frames_stalled"] > 0
    # the kill: the prey robot was told to stop during episode 2, and the guard closed the episode
    stops = [e for e in fake["events"] if e["event"] == "prey_stop" and e["episode"] == 2 and e["running"]]
    assert stops, fake["events"]
    assert guard["trips"] >= 1 and guard["stops_sent"] >= 1 and guard["episodes_finished"] == 1
    events = [json.loads(line) for line in (tmp_path / "guard.jsonl").read_text().splitlines()]
    assert any(e["event"] == "interrupted" and e["prey_stopped"] and e["episode_finished"] for e in events)
    recorded = experiments[0]["episodes"]
    assert len(recorded) == 3 and all(ep["end_time"] for ep in recorded)


def read_log_partial(path: Path) -> list[dict]:
    """The complete lines of a log still being written."""
    text = path.read_text()
    lines = text.split("\n")[:-1]  # a last line without its newline is still being written
    return [json.loads(line) for line in lines if line]
