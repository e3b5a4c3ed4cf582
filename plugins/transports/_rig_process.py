"""``hexplan rig`` in a child process on a free loopback port: for benchmarks and tests of the link."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
from pathlib import Path
from typing import Any

from hexplan.errors import HexplanError


def free_endpoint() -> str:
    """A Zenoh endpoint on a loopback port nobody listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


class RigProcess:
    """The rig emulator for ``arena`` with ``flags``, up once it says it listens.

    ``lines`` collects its stderr as it comes; :meth:`stop` ends it and returns its final JSON report.
    """

    def __init__(self, arena: str | Path, *flags: str, start_timeout: float = 120.0):
        self.endpoint = free_endpoint()
        self.proc = subprocess.Popen([sys.executable, "-m", "hexplan", "rig", str(arena), "--listen", self.endpoint, *flags],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.lines: list[str] = []
        up = threading.Event()

        def read() -> None:
            try:
                for line in self.proc.stderr:
                    self.lines.append(line.rstrip())
                    if "listening on" in line:
                        up.set()
            except ValueError:  # stop()'s communicate() closed the pipe under this loop: the rig is done
                pass
            up.set()  # it exited: let the constructor see that instead of waiting out the timeout

        threading.Thread(target=read, daemon=True).start()
        if not up.wait(start_timeout) or self.proc.poll() is not None:
            self.stop()
            raise HexplanError("the rig emulator did not start: " + " / ".join(self.lines[-5:]))

    def stop(self) -> dict[str, Any]:
        """Terminate the rig; its last JSON report on stdout ({} if it printed none)."""
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            out, _ = self.proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, _ = self.proc.communicate()
        last = [line for line in (out or "").splitlines() if line.startswith("{")]
        return json.loads(last[-1]) if last else {}
