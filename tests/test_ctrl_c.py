"""Ctrl-C ends every kind of command with status 130 and no traceback (docs/cli.md, "Conventions").

Each command runs in its own process group and gets SIGINT as a terminal's Ctrl-C sends it: to the
whole group, worker processes included. (``sweep`` on the local executor: tests/test_sweep_cli.py.)
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from test_sweep_support import write_arena

from hexplan.sweep import read_results


STARTED: list[subprocess.Popen] = []


@pytest.fixture(autouse=True)
def _no_process_left():
    yield
    while STARTED:  # a test that failed half-way leaves no server behind
        proc = STARTED.pop()
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


class Command:
    """``hexplan ARGS`` in a new process group, SIGINT at its default (a background shell ignores it)."""

    def __init__(self, *args: str):
        self.proc = subprocess.Popen([sys.executable, "-m", "hexplan", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, start_new_session=True,
                                     preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        STARTED.append(self.proc)
        self.out: list[str] = []
        self.err: list[str] = []
        self._said = threading.Condition()
        self._readers = [threading.Thread(target=self._read, args=(stream, lines), daemon=True)
                         for stream, lines in ((self.proc.stdout, self.out), (self.proc.stderr, self.err))]
        for reader in self._readers:
            reader.start()

    def _read(self, stream, lines: list[str]) -> None:
        for line in stream:
            with self._said:
                lines.append(line)
                self._said.notify_all()

    def wait_for(self, ready, timeout: float = 120.0) -> None:
        deadline = time.monotonic() + timeout
        while not ready():
            assert self.proc.poll() is None, f"ended early ({self.proc.returncode}): {''.join(self.err)}"
            if time.monotonic() > deadline:
                os.killpg(self.proc.pid, signal.SIGKILL)
                raise AssertionError(f"never got ready: {''.join(self.err)}")
            with self._said:
                self._said.wait(0.1)

    def said(self, text: str) -> bool:
        return any(text in line for line in self.err)

    def ctrl_c(self, timeout: float = 60.0) -> tuple[int, str, str]:
        os.killpg(self.proc.pid, signal.SIGINT)
        try:
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            raise
        for reader in self._readers:  # the pipes close once every process of the group has gone
            reader.join(timeout=timeout)
        return self.proc.returncode, "".join(self.out), "".join(self.err)


def clean(err: str) -> bool:
    return not any(word in err for word in ("Traceback", "Exception ignored", "Errno", "WARNING", "KeyboardInterrupt"))


def test_run(tmp_path):
    arena, log = write_arena(tmp_path), tmp_path / "log.jsonl"
    cmd = Command("run", str(arena), "-p", "shortest-path", "-n", "100000", "-q", "--log", str(log))
    cmd.wait_for(lambda: log.exists() and log.read_text().count('"outcome"') >= 2)
    code, _, err = cmd.ctrl_c()
    assert code == 130 and clean(err), err
    assert "interrupted after" in err and f"the log {log} is complete up to here" in err


def test_a_command_with_no_handler_of_its_own_says_interrupted(tmp_path):
    arena = write_arena(tmp_path)
    cmd = Command("bench", "planners", "--arena", str(arena), "-p", "tlppo", "-b", "100", "--decisions", "1000000",
                  "--max-episodes", "1000000", "--no-pomdp-py")
    cmd.wait_for(lambda: cmd.said("at 100 branches"))
    code, _, err = cmd.ctrl_c()
    assert code == 130 and clean(err), err
    assert err.rstrip().endswith("interrupted"), err


def test_sweep_on_dask_prints_nothing_from_its_workers(tmp_path):
    pytest.importorskip("distributed", reason="the dask executor needs the [dask] extra")
    arena, out = write_arena(tmp_path), tmp_path / "r.jsonl"
    cmd = Command("sweep", str(arena), "-p", "shortest-path", "-b", "5,10", "-n", "2000", "--chunk-size", "1",
                  "-x", "dask", "-w", "1", "-o", str(out), "-q")
    cmd.wait_for(lambda: out.exists() and len(read_results(out)[2]) >= 3)
    code, _, err = cmd.ctrl_c()
    assert code == 130 and clean(err), err
    assert "rerun the same command to resume" in err


def test_rig(tmp_path):
    from hexplan_plugins.transports._rig_process import free_endpoint

    arena = write_arena(tmp_path)
    cmd = Command("rig", str(arena), "--listen", free_endpoint(), "--key", str(tmp_path / "rig.key"))
    cmd.wait_for(lambda: cmd.said("listening on"))
    code, out, err = cmd.ctrl_c()
    assert code == 130 and clean(err), err
    assert json.loads(out.strip().splitlines()[-1])["rig"] == "rig"  # the counters are still printed


def test_a_signal_while_the_server_holds_its_events_lock_still_stops_it():
    """The rig hung on Ctrl-C about once in 30: the handler ran in the main thread while it held
    the lock of the event it waits on (inside ``Event.wait``), and the emulator's ``stop`` set that
    event from the handler. Here the lock is held on purpose when the signal comes."""
    code = """
import signal, threading
from hexplan.cli.signals import StopOnSignals
for sig in (signal.SIGTERM, signal.SIGINT):
    event, before = threading.Event(), signal.getsignal(sig)
    with StopOnSignals(event.set) as signals:
        with event._cond:  # where Event.wait holds it, between taking the lock and waiting
            signal.raise_signal(sig)  # the handler runs here, in this thread
        assert event.wait(10), "stop was never called"
    assert signals.interrupted == (sig == signal.SIGINT)
    assert signal.getsignal(sig) is before  # the previous handler is back
print("stopped")
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    assert done.returncode == 0 and done.stdout.strip() == "stopped", done.stderr


def _lab_installed() -> bool:
    try:
        import cellworld_experiment_service  # noqa: F401
        import cellworld_tracking  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.skipif(not _lab_installed(), reason="the lab's servers are not installed: pip install -e '.[dev]'")
def test_habitat_servers(tmp_path):
    from hexplan_plugins.habitat.bench import free_ports

    arena = write_arena(tmp_path)
    tracking, experiment, prey, predator, guard = free_ports(5)
    lab = [Command("habitat", "lab", service, "--port", str(port), "--logs", str(tmp_path / "experiments"))
           for service, port in (("tracking", tracking), ("experiment", experiment))]
    for server in lab:
        server.wait_for(lambda: server.said("server listening"))
    fake = Command("habitat", "fake", str(arena), "--tracking-port", str(tracking), "--experiment-port", str(experiment),
                   "--prey-port", str(prey), "--predator-port", str(predator))
    fake.wait_for(lambda: fake.said("fake habitat listening"))
    prey_guard = Command("habitat", "guard", "--port", str(guard), "--prey-port", str(prey), "--experiment-port", str(experiment))
    prey_guard.wait_for(lambda: prey_guard.said("guard listening"))
    for name, server in (("guard", prey_guard), ("fake", fake), ("lab", lab[0]), ("lab", lab[1])):
        code, out, err = server.ctrl_c()
        assert code == 130 and clean(err), (name, err)
        if name != "lab":
            assert out.strip().splitlines()[-1].startswith("{"), (name, out)  # its counters are still printed


def test_sigterm_still_stops_a_server_with_status_0(tmp_path):
    from hexplan_plugins.transports._rig_process import RigProcess

    rig = RigProcess(write_arena(tmp_path), "--key", str(tmp_path / "rig.key"))
    report = rig.stop()  # SIGTERM
    assert rig.proc.returncode == 0 and report["rig"] == "rig"


def test_a_ctrl_c_that_another_library_turns_into_an_error_still_says_interrupted(tmp_path, monkeypatch, capsys):
    # numba, interrupted while it compiled, raised a RuntimeError: a traceback and status 1
    from hexplan.agent import Session
    from hexplan.cli.app import main

    def compile_interrupted(self):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
        except KeyboardInterrupt:
            raise RuntimeError("compiler failure") from None

    monkeypatch.setattr(Session, "warm_up", compile_interrupted)
    assert main(["run", str(write_arena(tmp_path)), "-p", "shortest-path", "-n", "1", "-q"]) == 130
    assert capsys.readouterr().err.strip().endswith("interrupted")


def test_run_json_after_ctrl_c_counts_the_episode_it_cut(tmp_path, monkeypatch, capsys):
    import hexplan.agent
    from hexplan.cli.app import main

    seen = []

    class Interrupting(hexplan.agent.Waiting):
        def see(self, obs):
            seen.append(obs)
            if len(seen) == 30:  # a few episodes in, in the middle of one
                raise KeyboardInterrupt
            return super().see(obs)

    monkeypatch.setattr(hexplan.agent, "Waiting", Interrupting)
    assert main(["run", str(write_arena(tmp_path)), "-p", "shortest-path", "-n", "200", "-q", "--json"]) == 130
    report = json.loads(capsys.readouterr().out)
    assert report["interrupted"] == 1 and report["stopped_by_ctrl_c"] is True
    assert report["results"][-1]["outcome"] == "interrupted"
    assert report["episodes"] + report["not_played"] == 200 and report["not_played"] > 150
