"""A whole habitat on one machine, as child processes on free loopback ports: the lab's tracking and
experiment servers, the fake habitat and the prey guard. For ``hexplan habitat bench`` and the tests."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

from hexplan.errors import HexplanError
from hexplan.io import read_regular_file
from hexplan_plugins.habitat._wire import wait_for_port


MAX_FILE = 256 << 20  # bytes of a log or experiment file this module will read


def read_bounded(path: Path, cap: int = MAX_FILE) -> str:
    """The text of ``path``, a regular file of at most ``cap`` bytes (an input error otherwise)."""
    return read_regular_file(path, cap, "habitat file").decode("utf-8")


def free_ports(n: int) -> list[int]:
    """``n`` distinct loopback ports nobody listens on right now."""
    socks, ports = [], []
    try:
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.bind(("127.0.0.1", 0))
            socks.append(s)
            ports.append(s.getsockname()[1])
    finally:
        for s in socks:
            s.close()
    return ports


class Child:
    """``hexplan ARGS`` as a child process; :meth:`wait` returns once it prints ``ready_word`` on stderr."""

    def __init__(self, name: str, args: list[str], ready_word: str = "listening", env: dict[str, str] | None = None):
        self.name = name
        # -P: the current folder is not put first on sys.path (a stray file there cannot shadow a module)
        self.proc = subprocess.Popen([sys.executable, "-P", "-m", "hexplan", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, env=env)
        self.lines: list[str] = []
        self.up = threading.Event()
        self.ready = False  # the ready word was seen (not just the end of its output)

        def read() -> None:
            for line in self.proc.stderr:
                self.lines.append(line.rstrip())
                if ready_word in line:
                    self.ready = True
                    self.up.set()
            self.up.set()

        threading.Thread(target=read, daemon=True).start()

    def wait(self, timeout: float = 60.0) -> "Child":
        if not self.up.wait(timeout) or not self.ready or self.proc.poll() is not None:
            self.stop()
            raise HexplanError(f"{self.name} did not start: " + " / ".join(self.lines[-12:]))
        return self

    def stop(self, timeout: float = 20.0) -> dict[str, Any]:
        """Terminate it; its last JSON line on stdout ({} if none)."""
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            out, _ = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
        last = [line for line in (out or "").splitlines() if line.startswith("{")]
        return json.loads(last[-1]) if last else {}


class Habitat:
    """The lab's servers, the fake habitat and the guard for ``arena``; :attr:`options` are the
    ``habitat`` transport's options that reach them. ``fake_flags``: extra ``hexplan habitat fake`` flags."""

    def __init__(self, arena: str | Path, workdir: Path, *, time_scale: float = 1.0, seed: int = 0,
                 fake_flags: tuple[str, ...] = (), agent_timeout: float = 1.0, ports: dict[str, int] | None = None,
                 guard_prey_port: int | None = None):
        """``ports``: the five ports to use (default: free ones); ``guard_prey_port``: where the guard finds
        the prey controller (default: the fake's; the bench puts a relay there)."""
        tracking, experiment, guard, prey, predator = (ports[k] for k in ("tracking", "experiment", "guard", "prey", "predator")) \
            if ports else free_ports(5)
        self.ports = {"tracking": tracking, "experiment": experiment, "guard": guard, "prey": prey, "predator": predator}
        self.workdir = Path(workdir)
        self.children: list[Child] = []
        self.reports: dict[str, dict[str, Any]] = {}
        logs = str(self.workdir / "experiments")
        try:
            # all four side by side: the fake and the guard wait for the lab's servers to come up
            servers = [Child(f"lab {service} server", ["habitat", "lab", service, "--port", str(self.ports[service]), "--logs", logs])
                       for service in ("tracking", "experiment")]
            self.children.extend(servers)
            self.fake = Child("fake habitat", ["habitat", "fake", str(arena), "--tracking-port", str(tracking),
                                               "--experiment-port", str(experiment), "--prey-port", str(prey),
                                               "--predator-port", str(predator), "--time-scale", str(time_scale),
                                               "--seed", str(seed), *fake_flags])
            self.guard = Child("prey guard", ["habitat", "guard", "--port", str(guard), "--prey-port", str(guard_prey_port or prey),
                                              "--experiment-port", str(experiment), "--agent-timeout", str(agent_timeout),
                                              "--log", str(self.workdir / "guard.jsonl")])
            self.children.extend([self.fake, self.guard])
            for child in self.children:
                child.wait()
            for port in self.ports.values():
                if not wait_for_port("127.0.0.1", port, 10.0):
                    raise HexplanError(f"nothing listens on 127.0.0.1:{port}")
        except BaseException:
            self.stop()
            raise
        self.options = {"tracking_port": tracking, "experiment_port": experiment, "prey_port": guard, "time_scale": time_scale}

    def experiments(self) -> list[dict[str, Any]]:
        """The experiment files the experiment service wrote (parsed)."""
        out = []
        for path in sorted((self.workdir / "experiments").glob("*_experiment.json")):
            out.append(json.loads(read_bounded(path)))
        return out

    def stop(self) -> dict[str, dict[str, Any]]:
        """Stop every child (guard first, so that it stops the robot last of all); their JSON reports."""
        for child in reversed(self.children):
            self.reports[child.name] = child.stop()
        self.children = []
        return self.reports

    def __enter__(self) -> "Habitat":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
