"""Progress that a log file can read: plain lines every few seconds when stderr is not a terminal."""

from __future__ import annotations

import time

from test_sweep_support import write_arena

import hexplan.cli.progress
from hexplan.cli.app import main
from hexplan.cli.progress import Heartbeat


def test_run_prints_progress_lines_when_stderr_is_not_a_terminal(tmp_path, monkeypatch, capsys):
    # rich draws nothing off a terminal until the end: a long run in CI or under nohup looked hung
    monkeypatch.setattr(hexplan.cli.progress, "EVERY_S", 0.0)
    assert main(["run", str(write_arena(tmp_path)), "-p", "shortest-path", "-n", "3"]) == 0
    err = capsys.readouterr().err
    done = [line.split(": ", 1)[1].split("/")[0] for line in err.splitlines() if line.startswith("shortest-path on ")]
    assert {"1", "2", "3"} <= set(done), err
    assert "\x1b[" not in err  # no terminal control codes in a log


def test_a_heartbeat_says_a_slow_step_is_still_running():
    said = []
    with Heartbeat("computing the world of big.yaml", said.append, every=0.05):
        time.sleep(0.3)
    assert said and all(s.startswith("... still computing the world of big.yaml (") for s in said)
    said.clear()
    with Heartbeat("computing", said.append, every=5.0):
        pass
    assert said == []


def test_sweep_prints_progress_lines_when_stderr_is_not_a_terminal(tmp_path, monkeypatch, capsys):
    # sweep drew a rich bar only, which off a terminal shows nothing until the end
    monkeypatch.setattr(hexplan.cli.progress, "EVERY_S", 0.0)
    out = tmp_path / "r.jsonl"
    assert main(["sweep", str(write_arena(tmp_path)), "-p", "shortest-path", "--budgets", "5", "-n", "3", "--chunk-size", "1",
                 "--workers", "1", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    done = [line.split(": ", 1)[1].split("/")[0] for line in err.splitlines() if line.startswith("sweep: ")]
    assert "3" in done, err
    assert "\x1b[" not in err
    assert main(["sweep", str(write_arena(tmp_path)), "-p", "shortest-path", "--budgets", "5", "-n", "4", "--chunk-size", "1",
                 "--workers", "1", "--out", str(out), "--no-progress"]) == 0
    assert "sweep: " not in capsys.readouterr().err  # --no-progress: no lines either
