"""The results file under hostile conditions: two sweeps on one file, a missing final newline, torn
and duplicated lines, and a ``kill -9`` of a sweep whose workers must not outlive it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_sweep_support import shortest_path_chunk, write_arena

from hexplan.components import Budget
from hexplan.sweep import ResultsLocked, ResultsWriter, SweepSpec, parse_results, read_results, record_key, run_sweep, summarize
from hexplan_plugins.executors.local import LocalExecutor


def spec_for(tmp_path, episodes=5):
    return SweepSpec(str(write_arena(tmp_path)), ("sp",), (Budget(1), Budget(100)), episodes, seed=2)


def sweep_into(tmp_path, out, episodes=5):
    return run_sweep(spec_for(tmp_path, episodes), LocalExecutor(workers=0), out, fn=shortest_path_chunk, chunk_size=2)


def keys(path):
    return [record_key(r) for r in read_results(path)[2]]


def test_a_complete_last_record_without_its_newline_still_counts(tmp_path):
    out = tmp_path / "r.jsonl"
    sweep_into(tmp_path, out)
    full = keys(out)
    assert len(full) == 10
    out.write_bytes(out.read_bytes().rstrip(b"\n"))  # the only damage: no final newline
    assert keys(out) == full  # the last record is read
    again = sweep_into(tmp_path, out)
    assert again.skipped == 10 and again.done == 0  # ...and not run again on resume
    assert out.read_bytes().endswith(b"\n") and keys(out) == full
    assert all(json.loads(line) for line in out.read_text().splitlines())  # the newline was put back, not a line merged


def test_a_torn_last_record_is_cut_and_run_again(tmp_path):
    out = tmp_path / "r.jsonl"
    sweep_into(tmp_path, out)
    data = out.read_bytes()
    out.write_bytes(data[: len(data) - 30])  # a crash in the middle of the last line
    got = parse_results(out.read_bytes(), str(out))
    assert got.torn and len(got.episodes) == 9
    again = sweep_into(tmp_path, out)
    assert again.done == 1 and len(keys(out)) == 10 and len(set(keys(out))) == 10


def test_duplicate_records_count_once(tmp_path):
    out = tmp_path / "r.jsonl"
    sweep_into(tmp_path, out)
    lines = out.read_text().splitlines()
    episodes = [line for line in lines if '"record":"episode"' in line]
    out.write_text("\n".join(lines + episodes[:4] + [episodes[0]]) + "\n")  # two sweeps' worth of the same units
    got = parse_results(out.read_bytes(), str(out))
    assert got.duplicates == 5 and len(got.episodes) == 10
    assert sum(row["episodes"] for row in summarize(read_results(out)[2])) == 10


def test_an_incomplete_record_inside_the_file_is_an_error_with_its_line(tmp_path):
    out = tmp_path / "r.jsonl"
    sweep_into(tmp_path, out)
    lines = out.read_text().splitlines()
    lines[3] = json.dumps({"record": "episode", "planner": "sp"})
    out.write_text("\n".join(lines) + "\n")
    with pytest.raises(Exception, match=r"r\.jsonl:4: an episode record without its unit key"):
        read_results(out)


def test_a_second_sweep_on_a_locked_file_refuses_and_writes_nothing(tmp_path):
    out = tmp_path / "r.jsonl"
    sweep_into(tmp_path, out, episodes=2)
    before = out.read_bytes()
    with ResultsWriter(out):  # a first sweep holds the file
        with pytest.raises(ResultsLocked, match="another sweep"):
            sweep_into(tmp_path, out, episodes=4)
    assert out.read_bytes() == before
    assert sweep_into(tmp_path, out, episodes=4).done == 4  # the lock goes with its holder


def test_two_sweep_commands_on_one_file_never_duplicate_a_unit(tmp_path):
    arena = write_arena(tmp_path)
    out = tmp_path / "r.jsonl"
    cmd = [sys.executable, "-m", "hexplan", "sweep", str(arena), "-p", "shortest-path", "--budgets", "5,40", "-n", "30",
           "--seed", "5", "--out", str(out), "--no-progress", "--workers", "0"]
    holder = ResultsWriter(out)
    try:  # while one sweep holds the file, another refuses with a message (exit 2)
        refused = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    finally:
        holder.close()
    assert refused.returncode == 2 and "being written by another sweep" in refused.stderr, refused.stderr
    assert "Traceback" not in refused.stderr
    # two at once: whichever comes second refuses or (if the first is done) resumes; no unit twice
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    codes = [p.wait(timeout=180) for p in procs]
    assert sorted(codes) in ([0, 0], [0, 2]), [p.stderr.read() for p in procs]
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    episode_keys = [record_key(r) for r in lines if r["record"] == "episode"]
    assert len(episode_keys) == len(set(episode_keys)) == 60


def _children(pid: int) -> set[int]:
    """Every live process descended from ``pid`` (from /proc)."""
    parents: dict[int, int] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2:].split()
            if fields[0] != "Z":
                parents[int(entry.name)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads the process tree from /proc (Linux)")
def test_kill_9_of_a_sweep_leaves_no_worker_behind(tmp_path):
    arena = write_arena(tmp_path)
    out = tmp_path / "r.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "hexplan", "sweep", str(arena), "-p", "shortest-path", "--budgets", "5..2000",
                             "-n", "2000", "--seed", "5", "--out", str(out), "--no-progress", "--workers", "2"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        workers: set[int] = set()
        while time.monotonic() < deadline and proc.poll() is None:
            workers = _children(proc.pid)
            if len(workers) >= 2 and out.exists() and b'"record":"episode"' in out.read_bytes():
                break  # the workers are busy with chunks
            time.sleep(0.2)
        assert proc.poll() is None and len(workers) >= 2, "the sweep's workers never started"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        deadline = time.monotonic() + 15
        alive = workers
        while alive and time.monotonic() < deadline:
            alive = {p for p in alive if Path(f"/proc/{p}").exists() and "Z" != (Path(f"/proc/{p}/stat").read_text().split(") ")[1][0])}
            time.sleep(0.2)
        assert not alive, f"orphans after kill -9: {sorted(alive)}"
    finally:
        if proc.poll() is None:
            proc.kill()


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs (POSIX)")
def test_results_files_must_be_regular_files(tmp_path):
    fifo = tmp_path / "fifo.jsonl"
    os.mkfifo(fifo)
    for path in (fifo, Path("/dev/null")):
        with pytest.raises(Exception, match="regular file"):
            ResultsWriter(path)
        with pytest.raises(Exception, match="regular file"):
            read_results(path)  # opened without blocking, refused on the open descriptor


def test_a_sweep_written_before_or_while_a_neutral_key_was_hashed_still_resumes(tmp_path):
    """``predator.pursue_after_random_turn`` was declared after long sweeps had been written; at its default
    it plays the game as before, so neither a file from before it (hashed without it) nor one from while
    it was hashed may be refused on resume. Another arena still is."""
    import hashlib

    from hexplan.arena.load import load_arena
    from hexplan.sweep import arena_fingerprint
    from hexplan.sweep.spec import SweepError
    from hexplan.sweep.results import arena_fingerprints

    arena = str(write_arena(tmp_path))
    full = load_arena(arena).to_dict()
    hashed_while = hashlib.sha256(json.dumps(full, sort_keys=True, default=list).encode()).hexdigest()[:16]
    del full["predator"]["pursue_after_random_turn"]
    hashed_before = hashlib.sha256(json.dumps(full, sort_keys=True, default=list).encode()).hexdigest()[:16]
    assert arena_fingerprint(arena) == hashed_before and arena_fingerprints(arena) == [hashed_before, hashed_while]

    def restamped(name, stamp):
        out = tmp_path / name
        sweep_into(tmp_path, out, episodes=3)
        lines = out.read_text().splitlines()
        out.write_text("\n".join([json.dumps({**json.loads(lines[0]), "arena_hash": stamp})] + lines[1:]) + "\n")
        return out

    for stamp in (hashed_before, hashed_while):
        out = restamped(f"{stamp}.jsonl", stamp)
        assert len(keys(out)) == 6
        sweep_into(tmp_path, out, episodes=5)  # resumes: the 6 kept, 4 more played
        assert len(keys(out)) == 10
    with pytest.raises(SweepError, match="hash 0123456789abcdef"):
        sweep_into(tmp_path, restamped("other.jsonl", "0123456789abcdef"), episodes=5)
