"""Exit status 2 for input errors, 1 only for the machine's or a service's failures; result files read
a line at a time (issue 26, item 6)."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from hexplan.cli import main
from hexplan.sweep import ResultsWriter, SweepError, read_results
from hexplan.sweep.results import MAX_LINE_BYTES, ResultsWriteError

ARENA = str(Path(__file__).parents[1] / "arenas" / "open.yaml")


def status(capsys, *argv: str) -> tuple[int, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    assert "Traceback" not in err + out
    return rc, err


def test_lppo_plot_into_a_folder_is_an_input_error(tmp_path, capsys):
    rc, err = status(capsys, "lppo", ARENA, "--plot", str(tmp_path))
    assert rc == 2 and "--plot writes .png, .pdf or .svg files" in err


@pytest.mark.parametrize("executor, workers, message", [("dask", "0", "workers must be at least 1"),
                                                         ("local", "-1", "workers must be 0 or more")])
def test_sweep_workers_out_of_range_are_input_errors(tmp_path, capsys, executor, workers, message):
    if executor == "dask":
        pytest.importorskip("distributed")
    rc, err = status(capsys, "sweep", ARENA, "-p", "shortest-path", "-n", "1", "-x", executor, "-w", workers,
                     "-o", str(tmp_path / "out.jsonl"))
    assert rc == 2 and message in err


def test_a_results_file_in_proc_is_refused(capsys):
    rc, err = status(capsys, "sweep", ARENA, "-p", "shortest-path", "-n", "1", "-o", "/proc/self/mem")
    assert rc == 2 and "a results file must be a file on disk" in err


def test_a_results_file_that_takes_no_writes_is_a_machine_failure(tmp_path, monkeypatch):
    def full(fd, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    with ResultsWriter(tmp_path / "r.jsonl") as w:
        monkeypatch.setattr(os, "write", full)
        with pytest.raises(ResultsWriteError, match="cannot write results file .*No space left") as caught:
            w.write([{"record": "sweep"}])
    assert caught.value.exit_code == 1


def test_a_root_flag_without_its_value_is_an_input_error(capsys):
    rc, err = status(capsys, "--extends-from")
    assert rc == 2 and "--extends-from needs a value" in err


def test_results_are_read_a_line_at_a_time(tmp_path):
    """A huge line is refused by its line number without reading it whole; the rest as before."""
    path = tmp_path / "r.jsonl"
    with open(path, "wb") as f:
        f.write(b'{"record": "sweep"}\n')
        f.write(b" " * (MAX_LINE_BYTES + 10) + b"\n")
    with pytest.raises(SweepError, match=r"r.jsonl:2: a line longer than"):
        read_results(path)
    path.write_bytes(b'{"record": "sweep"}\n' + b"   \n" * 1000 + b'{"record": "episode", "planner')  # torn last line
    header, runs, episodes = read_results(path)
    assert header == {"record": "sweep"} and runs == [] and episodes == []


def test_an_agent_without_its_rig_key_says_so_at_once(tmp_path, monkeypatch, capsys):
    """A missing key file on the agent side is that, not "no rig answers" after the start timeout (exit 1)."""
    pytest.importorskip("zenoh")
    monkeypatch.setenv("HEXPLAN_RIG_KEYS", str(tmp_path / "keys"))
    rc, err = status(capsys, "run", ARENA, "--planner", "shortest-path", "--episodes", "1", "--transport", "zenoh",
                     "--connect", "tcp/127.0.0.1:9", "--quiet")
    assert rc == 2 and "no key file for this rig" in err and "answers" not in err
