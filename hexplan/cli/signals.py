"""How long-running servers (``hexplan rig``, ``hexplan habitat ...``) stop: cleanly, with Ctrl-C's exit status.

A server stops on SIGTERM or Ctrl-C the same way (its counters are printed, its sockets closed), but
a Ctrl-C still ends the command with status 130, as every other command does (docs/cli.md); a
SIGTERM, the ordinary way to stop a service, ends it with 0.
"""

from __future__ import annotations

import os
import signal
import threading
from typing import Any, Callable

#: Exit status after Ctrl-C (128 + SIGINT), the shells' convention.
INTERRUPTED = 130


class StopOnSignals:
    """Within ``with``, SIGINT and SIGTERM call ``stop`` (once each signal) instead of raising.

    ``stop`` runs on a thread of its own, not in the signal handler. A Python handler runs in the main
    thread wherever it was interrupted, which may be inside ``threading.Event.wait`` holding the
    event's lock; a ``stop`` that sets that event from the handler would wait for the lock forever.
    The handler only writes a byte to a pipe (it takes no lock), and the stopping thread, blocked on
    the pipe, calls ``stop``.

    ``interrupted`` tells afterwards whether it was a Ctrl-C; the previous handlers come back on exit.
    Outside the main thread (tests calling the command in a thread) signals cannot be caught: nothing
    is installed.
    """

    def __init__(self, stop: Callable[[], Any]):
        self._stop = stop
        self._previous: dict[int, Any] = {}
        self._pipe: tuple[int, int] | None = None
        self._stopper: threading.Thread | None = None
        self.interrupted = False

    def _on_signal(self, signum: int, frame: Any) -> None:
        if signum == signal.SIGINT:
            self.interrupted = True
        os.write(self._pipe[1], b"s")

    def _stopping(self, read_end: int) -> None:
        while os.read(read_end, 1):  # b"": the write end was closed on exit
            self._stop()

    def __enter__(self) -> "StopOnSignals":
        if threading.current_thread() is threading.main_thread():
            self._pipe = os.pipe()
            self._stopper = threading.Thread(target=self._stopping, args=(self._pipe[0],), name="stop-on-signals", daemon=True)
            self._stopper.start()
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._on_signal)
        return self

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()
        if self._pipe is not None:
            os.close(self._pipe[1])  # the stopping thread reads the bytes written before, then ends
            self._stopper.join(timeout=10.0)  # a stop that hangs is its server's fault: the command still ends
            os.close(self._pipe[0])
            self._pipe = self._stopper = None

    def exit_status(self) -> None:
        """Raise ``typer.Exit(130)`` if a Ctrl-C stopped the server (call after its report is printed)."""
        if self.interrupted:
            import typer

            raise typer.Exit(INTERRUPTED)
