"""The lab's own Python tracking and experiment servers (PyPI ``cellworld-tracking`` and
``cellworld-experiment-service``), started with the workarounds docs/habitat.md lists.

- Both bind 0.0.0.0 in their constructors' defaults; the host is set before ``start`` binds, so they
  listen on loopback unless told otherwise.
- ``ExperimentService.start()`` takes its port from the environment only; the port is passed directly.
- Its experiment files go to ``ExperimentService.logs_folder``, a class attribute naming a prefix (the
  current directory by default); it is set to the folder given.
- Its tracking consumer (``set_tracking_service_ip``) would wait forever on ``register_consumer`` and
  records nothing usable, so it is never turned on: hexplan's own episode log holds the trajectories.
- ``cellworld`` reads world files over the network unless ``CELLWORLD_CACHE`` points at a copy; the
  servers here never ask for a world, so nothing is fetched.

Only this module imports the lab's packages (the ``habitat-lab`` extra); nothing else in hexplan needs them.
"""

from __future__ import annotations

import os
import sys
import threading
from pathlib import Path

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
        cls.logs_folder = str(folder.resolve()) + os.sep
    server = cls()
    server.ip = host  # read by MessageServer.start when it binds
    try:
        started = server.start(port) if service == "tracking" else type(server).__mro__[1].start(server, port)
    except OSError as exc:
        raise HexplanError(f"the lab's {service} server cannot listen on {host}:{port}: {exc.strerror or exc}") from None
    if started is False:
        raise HexplanError(f"the lab's {service} server cannot listen on {host}:{port}")
    return server


def serve_lab(service: str, host: str, port: int, logs: Path | None, done: threading.Event) -> None:
    """Run the lab's server until ``done`` is set (by SIGTERM or Ctrl-C in ``hexplan habitat lab``)."""
    server = start_lab_server(service, host, port, logs)
    print(f"lab {service} server listening on {host}:{port}", file=sys.stderr, flush=True)
    done.wait()
    server.running = False  # its accept loop polls this flag; stop() would wait on the lab's thread
