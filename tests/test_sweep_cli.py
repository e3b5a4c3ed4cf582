"""``hexplan sweep`` end to end with the real episode engine: executors agree, Ctrl-C keeps the results."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from test_sweep_support import write_arena

from hexplan.agent import strip_timing
from hexplan.cli import main
from hexplan.sweep import read_results


def sweep(capsys, arena, out, *extra):
    # shortest-path: tlppo's kernels compile afresh in every worker process (~15 s each), too slow here;
    # the randomness that executors could disturb is the predator's and the belief filter's
    code = main(["sweep", str(arena), "-p", "shortest-path", "--budgets", "5,40", "-n", "10", "--seed", "5",
                 "--variant", "base", "--variant", "same-cell:capture.rule=same-cell,predator.speed=0.6,filter=occupancy",
                 "--out", str(out), "--no-progress", "--json", *extra])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_the_engine_gives_the_same_results_through_local_and_dask(tmp_path, capsys):
    arena = write_arena(tmp_path)
    runs = {}
    for name, workers in (("local", "1"), ("dask", "2")):
        out = tmp_path / f"{name}.jsonl"
        code, stdout, err = sweep(capsys, arena, out, "--executor", name, "--workers", workers)
        assert code == 0, err
        summary = json.loads(stdout)
        assert len(summary["rows"]) == 2 * 2 and all(r["episodes"] == 10 for r in summary["rows"])
        episodes = sorted(read_results(out)[2], key=lambda r: (r["planner"], r["variant"], r["budget"], r["index"]))
        assert len(episodes) == 2 * 2 * 10
        assert {r["filter"] for r in episodes if r["variant"] == "same-cell"} == {"occupancy"}
        runs[name] = [strip_timing(r) for r in episodes]
        assert read_results(out)[1][0]["executor"] == name
    assert runs["local"] == runs["dask"]
    assert len({r["seed"] for r in runs["local"]}) == len(runs["local"])
    # the point's seed replays it through `hexplan run`
    assert {r["outcome"] for r in runs["local"]} >= {"goal", "capture"}
    point = next(r for r in runs["local"] if r["variant"] == "base" and r["budget"] == "40")
    code = main(["run", str(arena), "--planner", "shortest-path", "--budget", "40", "--seed", str(point["point_seed"]), "--episodes", "10", "--json"])
    replay = json.loads(capsys.readouterr().out)
    assert code == 0
    assert replay["survived"] == sum(r["outcome"] == "goal" for r in runs["local"]
                                     if (r["variant"], r["budget"]) == ("base", "40"))


@pytest.mark.parametrize("args, message", [
    (["-p", "tlpo"], "unknown planner 'tlpo' (did you mean 'tlppo'?)"),
    (["-p", "tlppo", "--budgets", "5,x"], "not a positive whole number"),
    (["-p", "tlppo", "--variant", "a b:x=1"], "a variant needs a name"),
    (["-p", "tlppo", "--set", "lppo.kk=3"], "lppo.kk"),
    (["-p", "tlppo", "--executor", "dsak"], "did you mean 'dask'"),
    (["-p", "tlppo", "--filter", "partcle"], "did you mean 'particle'"),
])
def test_bad_input_is_one_message_and_exit_2(tmp_path, capsys, args, message):
    arena = write_arena(tmp_path)
    code = main(["sweep", str(arena), *args, "--out", str(tmp_path / "r.jsonl"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "r.jsonl").exists()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_ctrl_c_stops_quickly_keeps_every_finished_episode_and_resumes(tmp_path, sig):
    arena = write_arena(tmp_path)
    out = tmp_path / "r.jsonl"
    cmd = [sys.executable, "-m", "hexplan", "sweep", str(arena), "-p", "shortest-path", "--budgets", "5,10", "-n", "2000",
           "--chunk-size", "1", "--workers", "1", "--out", str(out), "--no-progress"]
    # SIGINT restored to its default: a shell that started us in the background may have ignored it
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if out.exists() and len(read_results(out)[2]) >= 3:
            break
        time.sleep(0.1)
    assert proc.poll() is None, proc.communicate()
    # SIGINT as a terminal's Ctrl-C: the whole process group; SIGTERM as a batch system: the sweep's process
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)
    else:
        os.kill(proc.pid, sig)
    try:
        _, err = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    assert proc.returncode == 130, err
    assert "rerun the same command to resume" in err and "Traceback" not in err
    # concurrent.futures' exit hook once wrote to a pipe its manager thread was closing (Python 3.11)
    assert "Exception ignored" not in err and "Bad file descriptor" not in err, err
    saved = read_results(out)[2]
    assert 3 <= len(saved) < 4000
    assert out.read_text().endswith("\n")
    # resume a smaller grid: the first 300 episodes of budget 5
    done_cheap = sum(r["budget"] == "5" and r["index"] < 300 for r in saved)
    # (a repeated --budgets adds to the list: the rerun names its budgets once)
    smaller = [a for a in cmd[:-3] if a != "5,10"]
    smaller.remove("--budgets")
    rerun = subprocess.run(smaller + ["--out", str(out), "--no-progress", "--budgets", "5", "-n", "300", "--json"],
                           capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{300 - done_cheap} episodes run" in rerun.stderr and f"{done_cheap} already in" in rerun.stderr
    assert json.loads(rerun.stdout)["rows"][0]["episodes"] == 300
