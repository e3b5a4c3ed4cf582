"""A habitat for the fault-injection tests: the lab's Python tracking and experiment servers (PyPI) as
child processes, started once (:class:`LabServers`), and per test the fake habitat and the prey guard in
the test's own process, on free loopback ports, where the test can reach into each part to break it.

The lab's servers poll their sockets with 1 ms timeouts from several threads: in the test's process
they would take the interpreter lock from everything else, hence their own processes.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

from hexplan_plugins.habitat._wire import wait_for_port
from hexplan_plugins.habitat.bench import Child, free_ports
from hexplan_plugins.habitat.fake import FakeFaults, FakeHabitat
from hexplan_plugins.habitat.guard import PreyGuard


def lab_installed() -> bool:
    """The lab's Python servers can be imported (the ``dev`` or ``habitat-lab`` extra)."""
    try:
        import cellworld_experiment_service  # noqa: F401
        import cellworld_tracking  # noqa: F401
    except ImportError:
        return False
    return True


class LabServers:
    """``hexplan habitat lab tracking`` and ``... experiment`` as child processes on free ports."""

    def __init__(self, workdir: Path):
        self.tracking_port, self.experiment_port = free_ports(2)
        self.logs = Path(workdir) / "experiments"
        self.children = [Child("lab tracking server", ["habitat", "lab", "tracking", "--port", str(self.tracking_port)]),
                         Child("lab experiment server", ["habitat", "lab", "experiment", "--port", str(self.experiment_port),
                                                         "--logs", str(self.logs)])]
        try:
            for child in self.children:
                child.wait()
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        for child in self.children:
            child.stop(timeout=5.0)


class InProcessHabitat:
    """See the module docstring. ``options``: the ``habitat`` transport's options that reach it."""

    def __init__(self, problem: Any, lab: LabServers, workdir: Path, *, time_scale: float = 4.0, fps: float = 15.0, seed: int = 0,
                 faults: FakeFaults = FakeFaults(frame_loss=0.0), agent_timeout: float = 1.0, guard: bool = True):
        tracking, experiment = lab.tracking_port, lab.experiment_port
        guard_port, prey, predator = free_ports(3)
        self.ports = {"tracking": tracking, "experiment": experiment, "guard": guard_port, "prey": prey, "predator": predator}
        self.workdir = Path(workdir)
        self.said: list[str] = []
        self.fake = FakeHabitat(problem, tracking_port=tracking, experiment_port=experiment, prey_port=prey, predator_port=predator,
                                fps=fps, time_scale=time_scale, seed=seed, faults=faults, say=self.said.append)
        self.threads: list[threading.Thread] = []
        self.report: dict[str, Any] = {}
        self._run(lambda: self.report.update(self.fake.serve(connect_wait=10.0)), "fake")
        self.guard = None
        if guard:
            self.guard = PreyGuard(port=guard_port, prey_port=prey, experiment_port=experiment, agent_timeout=agent_timeout,
                                   request_timeout=0.5, log=self.workdir / "guard.jsonl", say=self.said.append)
            self._run(self.guard.serve, "guard")
        for port in (prey, predator) + ((guard_port,) if guard else ()):
            assert wait_for_port("127.0.0.1", port, 10.0), f"nothing listens on {port}"
        give_up = time.monotonic() + 10.0
        while self.fake.experiment is None and time.monotonic() < give_up:
            time.sleep(0.02)
        self.options = {"tracking_port": tracking, "experiment_port": experiment, "prey_port": guard_port if guard else prey,
                        "time_scale": time_scale, "throughput": fps, "request_timeout": 1.0}

    def _run(self, target: Any, name: str) -> None:
        thread = threading.Thread(target=target, name=f"test-{name}", daemon=True)
        thread.start()
        self.threads.append(thread)

    def close(self) -> None:
        self.fake.stop()
        if self.guard is not None:
            self.guard.stop()
        for thread in self.threads:
            thread.join(timeout=5.0)

    def __enter__(self) -> "InProcessHabitat":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
