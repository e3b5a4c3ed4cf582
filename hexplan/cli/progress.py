"""Progress on stderr that a log file can read too: a rich bar on a terminal, plain lines elsewhere.

rich draws nothing until the end when stderr is not a terminal (CI, ``nohup``, ``2> file``), so a long
command looked hung there. :class:`Progress` prints, off a terminal, one literal line every
``every`` seconds (and a last one at the end); :class:`Heartbeat` says that a slow step is still
running, on a terminal or not.
"""

from __future__ import annotations

import threading
import time
from typing import Callable

from rich.console import Console

#: Seconds between two progress lines when stderr is not a terminal.
EVERY_S = 5.0


class Progress:
    """``done`` of ``total`` with a status text: ``update(advance=1, status="goal 3 capture 1")``."""

    def __init__(self, console: Console, description: str, total: int, every: float | None = None):
        self.console, self.description, self.total = console, description, total
        self.every = EVERY_S if every is None else every
        self.done, self.status = 0, ""
        self._bar = None
        self._t0 = self._last = 0.0
        if console.is_terminal:
            from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
            from rich.progress import Progress as Bar

            self._bar = Bar(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[status]}"),
                            TimeElapsedColumn(), TimeRemainingColumn(), console=console, transient=False)
            self._task = self._bar.add_task(description, total=total, status="")

    def start(self) -> None:
        self._t0 = self._last = time.monotonic()
        if self._bar is not None:
            self._bar.start()

    def update(self, advance: int = 0, status: str | None = None) -> None:
        self.done += advance
        if status is not None:
            self.status = status
        if self._bar is not None:
            self._bar.update(self._task, advance=advance, status=self.status)
        elif self._t0 and time.monotonic() - self._last >= self.every:  # not started (quiet): nothing
            self._line()

    def stop(self) -> None:
        if self._bar is not None:
            self._bar.stop()
        elif self._t0:
            self._line()
            self._t0 = 0.0

    def _line(self) -> None:
        self._last = time.monotonic()
        elapsed = self._last - self._t0
        self.console.print(f"{self.description}: {self.done}/{self.total}" + (f", {self.status}" if self.status else "")
                           + f" ({elapsed:.0f} s)", markup=False, highlight=False, soft_wrap=True)


class Heartbeat:
    """``with Heartbeat("computing the world of large.yaml", say): ...``: after ``every`` seconds, and
    every ``every`` seconds after, one line ``... still computing the world of large.yaml (10 s)``."""

    def __init__(self, what: str, say: Callable[[str], None], every: float | None = None):
        self.what, self.say = what, say
        self.every = EVERY_S if every is None else every
        self._stop = threading.Event()

    def _beat(self) -> None:
        t0 = time.monotonic()
        while not self._stop.wait(self.every):
            self.say(f"... still {self.what} ({time.monotonic() - t0:.0f} s)")

    def __enter__(self) -> "Heartbeat":
        self._thread = threading.Thread(target=self._beat, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()
