"""Two processes over Zenoh on 127.0.0.1: ``hexplan rig`` (the emulator) and ``hexplan run --transport zenoh``.

Nothing here asserts on timing: the rig runs faster than real time (``--time-scale``) so that the
episodes take seconds, and what is checked is that every episode ends with an outcome, that the log is
complete and that faults are counted.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import pytest

from hexplan.components import OUTCOMES
from hexplan_plugins.transports._rig_process import RigProcess

ROOT = Path(__file__).resolve().parents[1]
ARENA = ROOT / "arenas" / "open.yaml"


@pytest.fixture(autouse=True)
def keys(tmp_path, monkeypatch):
    """Rig key files of this test only (the rig and the agents started here inherit the variable)."""
    monkeypatch.setenv("HEXPLAN_RIG_KEYS", str(tmp_path / "keys"))


def Rig(*flags: str) -> RigProcess:
    """``hexplan rig`` on the test arena in a subprocess, up once it says it listens."""
    return RigProcess(ARENA, *flags, start_timeout=60)


def run_agent(endpoint: str, episodes: int, log: Path, *extra: str, status: int = 0) -> dict:
    cmd = [sys.executable, "-m", "hexplan", "run", str(ARENA), "--planner", "tlppo", "--budget", "100", "--episodes", str(episodes),
           "--seed", "7", "--transport", "zenoh", "--connect", endpoint, "--json", "--quiet", "--log", str(log), *extra]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert done.returncode == status, done.stderr
    return json.loads(done.stdout)


def check_log(log: Path, episodes: int) -> list[dict]:
    """Every line parses; a header; for each episode, its steps then exactly one end record with an outcome."""
    records = [json.loads(line) for line in log.read_text().splitlines()]
    assert records[0]["type"] == "run" and records[0]["transport"] == "zenoh"
    steps: dict[int, list[dict]] = defaultdict(list)
    ends: dict[int, list[dict]] = defaultdict(list)
    for r in records[1:]:
        (steps if r["type"] == "step" else ends)[r["episode"]].append(r)
    assert sorted(ends) == list(range(episodes))
    for e in range(episodes):
        assert len(ends[e]) == 1
        end = ends[e][0]
        assert end["outcome"] in OUTCOMES
        assert end["decisions"] == len(steps[e])  # no step record lost
        held = [s for s in steps[e] if s.get("stale")]
        assert all(s["decision"] == s["prey"] for s in held)  # stale tracking: the agent held
    return [ends[e][0] for e in range(episodes)]


@pytest.mark.slow
def test_twenty_tlppo_episodes_against_the_rig_emulator(tmp_path):
    rig = Rig("--time-scale", "10")
    try:
        report = run_agent(rig.endpoint, 20, tmp_path / "run.jsonl")
    finally:
        counts = rig.stop()
    assert report["episodes"] == 20 and report["planner"] == "tlppo"
    ends = check_log(tmp_path / "run.jsonl", 20)
    assert all(e["outcome"] in ("goal", "capture", "timeout") for e in ends)  # a clean link interrupts nothing
    assert report["survived"] + report["captures"] + report["timeouts"] == 20
    assert counts["faults"]["episodes"] == 20
    finished = [line for line in rig.lines if line.startswith("episode ")]
    assert len(finished) == 20
    # the rig and the agent agree on every outcome and every step count (none one short)
    assert [line.split(": ")[1].split()[0] for line in finished] == [e["outcome"] for e in ends]
    assert [int(line.split(" after ")[1].split()[0]) for line in finished] == [e["steps"] for e in ends]


@pytest.mark.slow
def test_loss_jitter_and_a_disconnect_leave_every_episode_with_an_outcome(tmp_path):
    rig = Rig("--time-scale", "4", "--loss", "0.05", "--jitter", "50", "--malformed", "0.02",
              "--disconnect-at", "2", "--disconnect-for", "4", "--seed", "3")
    try:
        # an interrupted episode makes the run exit 3 (docs/cli.md), with the log and summary complete
        report = run_agent(rig.endpoint, 5, tmp_path / "faults.jsonl", status=3)
    finally:
        counts = rig.stop()
    ends = check_log(tmp_path / "faults.jsonl", 5)
    assert report["episodes"] == 5
    outcomes = [e["outcome"] for e in ends]
    assert "interrupted" in outcomes  # the disconnect happened mid-episode and was noticed
    assert outcomes.index("interrupted") < 4  # ...and the agent went on with the next episodes
    faults = report["faults"]
    print("agent-side fault counts:", json.dumps(faults, sort_keys=True))
    print("rig-side fault counts:", json.dumps(counts["faults"], sort_keys=True))
    assert counts["faults"]["disconnects"] == 1
    assert counts["faults"]["dropped_out"] > 0 and counts["faults"]["malformed_out"] > 0
    assert faults["malformed"] > 0  # corrupted messages were seen, rejected and counted
    assert faults["reconnects"] >= 1
