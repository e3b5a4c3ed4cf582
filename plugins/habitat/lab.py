"""The lab's own Python tracking and experiment servers (PyPI ``cellworld-tracking`` and
``cellworld-experiment-service``), started with the workarounds docs/habitat.md lists.

- Both bind 0.0.0.0 in their constructors' defaults; the host is set before ``start`` binds, so they
  listen on loopback unless told otherwise.
- ``ExperimentService.start()`` takes its port from the environment only; the port is passed directly.
- Its experiment files go to ``ExperimentService.logs_folder``, a class attribute naming a prefix (the
  current directory by default); it is set to the folder given.
- Its tracking consumer (``set_tracking_service_ip``) would wait forever on ``register_consumer`` and
  records nothing usable, so it is never turned on: hexplan's own episode log holds the trajectories.
- Their listening socket is made without ``SO_REUSEADDR``, so a server restarted after a crash cannot
  bind its port while the old connections linger in TIME_WAIT (up to a minute); it is set here before
  ``start`` binds, so a server restarts in place.
- Its experiment file has no place for an episode's outcome (the lab's loader refuses any key its
  ``Episode`` does not have), so what the agent sends with ``finish_episode`` (``{"outcome", "reason",
  "health"}``; the lab's server ignores the body) is appended, one JSON line per episode, to
  ``<experiment>_outcomes.jsonl`` beside it: an ``interrupted`` episode is said so in the lab's folder.
- ``cellworld`` reads world files over the network unless ``CELLWORLD_CACHE`` points at a copy; the
  servers here never ask for a world, so nothing is fetched.

Only this module imports the lab's packages (the ``habitat-lab`` extra); nothing else in hexplan needs them.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import threading
from pathlib import Path
from typing import Any

from hexplan.errors import HexplanError

SERVICES = ("tracking", "experiment")


def _lab_modules(service: str):
    try:
        if service == "tracking":
            from cellworld_tracking import TrackingService
            return TrackingService
        import cellworld_tracking  # noqa: F401  (the experiment service needs it without declaring it)
        from cellworld_experiment_service import ExperimentService
        return ExperimentService
    except ImportError as exc:
        raise HexplanError(f"the lab's {service} server is not installed ({exc}): "
                           "pip install 'hexplan[habitat-lab]' (cellworld-tracking, cellworld-experiment-service)") from None


def start_lab_server(service: str, host: str, port: int, logs: Path | None = None):
    """Start the lab's ``service`` server on ``host:port``; returns the running server object."""
    if service not in SERVICES:
        raise HexplanError(f"unknown lab service {service!r}: expected one of {', '.join(SERVICES)}")
    cls = _lab_modules(service)
    if service == "experiment":
        folder = Path(logs or ".")
        folder.mkdir(parents=True, exist_ok=True)
        cls.logs_folder = str(folder.resolve()) + os.sep  # read from the lab's class itself
        cls = _recording(cls)
    server = cls()
    server.ip = host  # read by MessageServer.start when it binds
    server.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # restart in place after a crash
    try:
        from tcp_messages import MessageServer  # ExperimentService.start() takes no port: its base's does

        started = MessageServer.start(server, port)
    except OSError as exc:
        raise HexplanError(f"the lab's {service} server cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    if started is False:
        raise HexplanError(f"the lab's {service} server cannot listen on {host}:{port}")
    return server


MAX_NOTE = 1 << 16  # characters of a finish_episode body that are recorded


def _recording(service_class: type) -> type:
    """The lab's experiment service, also recording each finished episode's outcome beside its file."""

    class RecordingExperimentService(service_class):
        def finish_episode(self, m: Any) -> bool:
            name = self.active_experiment
            finished = service_class.finish_episode(self, m)
            if finished and name:
                body = getattr(m, "body", "") or ""
                try:
                    note = json.loads(body) if 0 < len(body) <= MAX_NOTE else {}
                except (ValueError, RecursionError):
                    note = {}
                if not isinstance(note, dict):
                    note = {}
                record = {"experiment": name, **{k: note[k] for k in ("outcome", "reason", "health") if k in note}}
                path = Path(service_class.get_experiment_file(name).replace("_experiment.json", "_outcomes.jsonl"))
                try:
                    with path.open("a", encoding="utf-8") as out:
                        out.write(json.dumps(record, default=str) + "\n")
                except OSError as exc:
                    print(f"lab experiment server: cannot record the outcome in {path}: {exc}", file=sys.stderr, flush=True)
            return finished

    return RecordingExperimentService


def serve_lab(service: str, host: str, port: int, logs: Path | None, done: threading.Event) -> None:
    """Run the lab's server until ``done`` is set (by SIGTERM or Ctrl-C in ``hexplan habitat lab``)."""
    server = start_lab_server(service, host, port, logs)
    print(f"lab {service} server listening on {host}:{port}", file=sys.stderr, flush=True)
    done.wait()
    server.running = False  # its accept loop polls this flag; stop() would wait on the lab's thread
