"""The ``local`` executor: chunks of episodes on a pool of worker processes on this machine (the default).

Workers are started with ``spawn`` by default: a fresh interpreter per worker, so nothing of the parent
(threads of the progress bar, a dask client, numba's state) leaks into them. ``workers: 0`` runs every
chunk in this process, in order (for debugging and profiling). Workers die with the process that
started them, even when it is killed with SIGKILL (:func:`_die_with`): a killed sweep leaves no orphans.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from typing import Any, Callable, Iterator

from hexplan import hookimpl
from hexplan.errors import InputError


@dataclass(frozen=True)
class LocalParams:
    """``workers``: processes (None: one per core; 0: run in this process). ``start_method``: how
    workers start (``spawn``, ``forkserver`` or ``fork``). ``max_pending``: chunks queued per worker
    beyond those running (keeps memory flat on huge sweeps)."""

    workers: int | None = None
    start_method: str = "spawn"
    max_pending: int = 4


def _die_with(parent: int) -> None:
    """End this worker when ``parent`` dies, however it dies (``kill -9`` included): no orphans.

    On Linux the kernel sends SIGKILL at the parent's death (``PR_SET_PDEATHSIG``); elsewhere a
    daemon thread polls the parent's pid. Either way, a parent already gone ends the worker now.
    """
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            if libc.prctl(1, signal.SIGKILL, 0, 0, 0) == 0:  # PR_SET_PDEATHSIG = 1
                if os.getppid() != parent:  # died before the prctl took effect
                    os._exit(1)
                return
        except (OSError, AttributeError):
            pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="hexplan-parent-watch", daemon=True).start()


def _worker_init(parent: int) -> None:
    _die_with(parent)
    # Ctrl-C reaches the whole process group: let the parent decide, and workers die quietly with the pool
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class LocalExecutor:
    """A process pool; :meth:`map` yields each chunk's results as soon as it finishes."""

    def __init__(self, workers: int | None = None, start_method: str = "spawn", max_pending: int = 4):
        if workers is not None and workers < 0:
            raise InputError(f"executor local: workers must be 0 or more, not {workers}")
        if start_method not in multiprocessing.get_all_start_methods():
            raise InputError(f"executor local: start method {start_method!r} is not available here; choose one of {', '.join(multiprocessing.get_all_start_methods())}")
        self.workers = (os.cpu_count() or 1) if workers is None else workers
        self.start_method = start_method
        self.max_pending = max(1, max_pending)
        self._pool: ProcessPoolExecutor | None = None
        self._running: set[Future] = set()

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            ctx = multiprocessing.get_context(self.start_method)
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx, initializer=_worker_init,
                                             initargs=(os.getpid(),))
        return self._pool

    def map(self, fn: Callable[[list[Any]], list[dict[str, Any]]], chunks: list[list[Any]]) -> Iterator[list[dict[str, Any]]]:
        if self.workers == 0:
            for chunk in chunks:
                yield fn(chunk)
            return
        pool = self._get_pool()
        queue = iter(chunks)
        running = self._running
        limit = self.workers * (1 + self.max_pending)
        try:
            while True:
                for chunk in queue:
                    running.add(pool.submit(fn, chunk))
                    if len(running) >= limit:
                        break
                if not running:
                    return
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in finished:
                    running.discard(future)
                    yield future.result()
        finally:
            for future in running:
                future.cancel()

    def close(self) -> None:
        """Stop the workers; chunks still running (an interrupted sweep) are abandoned, not awaited."""
        if self._pool is None:
            return
        abandoned = any(not f.done() for f in self._running)
        processes = list(getattr(self._pool, "_processes", {}).values()) if abandoned else []
        manager = getattr(self._pool, "_executor_manager_thread", None)
        self._pool.shutdown(wait=not abandoned, cancel_futures=True)
        for p in processes:
            if p.is_alive():
                p.terminate()
        for p in processes:
            p.join(timeout=5)
        # The pool's manager thread closes its wake-up pipe once it sees the workers gone; at exit,
        # concurrent.futures writes to that pipe without a lock (Python 3.11), and a write racing the
        # close printed "OSError: [Errno 9] Bad file descriptor" after a Ctrl-C. Once the thread has
        # ended, the pipe is marked closed and never written to.
        if manager is not None and manager.is_alive():
            manager.join(timeout=10)
        self._running.clear()
        self._pool = None


def build(params: LocalParams, options: dict[str, Any]) -> LocalExecutor:
    """The local executor; ``options['workers']`` (``--workers``) overrides ``params.workers``."""
    workers = options.get("workers")
    return LocalExecutor(params.workers if workers is None else workers, params.start_method, params.max_pending)


@hookimpl
def register_executors(register):
    register("local", build, params=LocalParams, help="A process pool on this machine, episodes in chunks (the default).")
