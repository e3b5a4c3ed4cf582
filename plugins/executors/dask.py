"""The ``dask`` executor: chunks of episodes on a dask.distributed cluster (optional extra ``hexplan[dask]``).

By default it starts a ``LocalCluster`` of single-threaded worker processes on this machine; with a
``scheduler`` address (``--scheduler tcp://host:8786``) it joins a running cluster instead, e.g. one
started by dask-jobqueue on SLURM (see docs/sweeps.md). Workers must be able to import hexplan and
its plugins and read the arena file at the same path (a shared file system).
"""

from __future__ import annotations

import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from itertools import islice
from typing import Any, Callable, Iterator

from hexplan import hookimpl
from hexplan.errors import HexplanError, InputError


@dataclass(frozen=True)
class DaskParams:
    """``workers``: processes of the local cluster (None: one per core). ``threads_per_worker``: keep 1,
    episodes are CPU-bound numba code. ``scheduler``: address of a running scheduler (no local cluster).
    ``memory_limit``: per worker, dask's syntax (``"2GiB"``, ``"auto"``). ``dashboard``: serve dask's
    dashboard on this address; a bare port (``":8787"``) or none at all (a free port) means 127.0.0.1,
    and only an explicit host (``"0.0.0.0:8787"``) binds elsewhere: the dashboard has no authentication
    and shows logs. ``max_pending``: chunks queued per worker.
    ``connect_timeout``: how long to try reaching ``scheduler``."""

    workers: int | None = None
    threads_per_worker: int = 1
    scheduler: str | None = None
    memory_limit: str = "auto"
    dashboard: str | None = None
    max_pending: int = 4
    connect_timeout: str = "20s"


def dashboard_address(dashboard: str | None) -> str:
    """Where the local cluster's dashboard listens: loopback unless ``dashboard`` names a host."""
    if not dashboard:
        return "127.0.0.1:0"
    text = dashboard.strip()
    if text.startswith(":"):
        return "127.0.0.1" + text
    if text.isdigit():
        return f"127.0.0.1:{text}"
    return text


def _quiet_worker_logs() -> None:
    """On a worker of our local cluster that is about to be stopped: only errors from dask from now on."""
    import logging

    logging.getLogger("distributed").setLevel(logging.ERROR)


@contextmanager
def _children_ignore_ctrl_c() -> Iterator[None]:
    """Worker processes started inside inherit an ignored SIGINT.

    Ctrl-C reaches the whole process group: dask's workers would each print a KeyboardInterrupt
    traceback and cancellation warnings while the sweep is already stopping them. As with the local
    executor's workers, the parent alone decides; a Ctrl-C during the cluster's start-up waits for it.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        if previous is not None:  # None: a handler installed outside Python, left as it is
            signal.signal(signal.SIGINT, previous)


#: How often a sweep waiting for its chunks looks for a Ctrl-C or SIGTERM.
_POLL_S = 0.05


class _StopRequests:
    """Within ``with``, Ctrl-C and SIGTERM are noted, and :meth:`check` raises ``KeyboardInterrupt``.

    A KeyboardInterrupt raised by the signal itself lands wherever the main thread is, often inside
    distributed's ``sync()``, whose clean-up can then fail on the event loop's thread and print a
    traceback (distributed 2026.11: ``cancel`` reads a future not yet assigned). Raised from
    :meth:`check`, it comes from hexplan's own loop, between dask calls. Outside the main thread
    nothing is installed and signals behave as before.
    """

    def __init__(self) -> None:
        # a plain flag, not a threading.Event: the handler runs in the main thread wherever it was,
        # possibly inside Event.wait holding the event's lock, and setting that event would deadlock
        self._requested = False
        self._previous: dict[int, Any] = {}

    def _note(self, signum: int, frame: Any) -> None:
        self._requested = True

    def check(self, timeout: float = 0.0) -> None:
        if timeout and not self._requested:
            time.sleep(timeout)  # a signal runs the handler and the sleep goes on: at most ``timeout`` late
        if self._requested:
            raise KeyboardInterrupt

    def __enter__(self) -> "_StopRequests":
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._note)
        return self

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self._previous.items():
            if handler is not None:
                signal.signal(sig, handler)
        self._previous.clear()


class DaskExecutor:
    """Submits chunks to a dask cluster; :meth:`map` yields each chunk's results as it finishes."""

    def __init__(self, params: DaskParams):
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise HexplanError("executor dask needs dask.distributed: pip install 'hexplan[dask]'") from None
        self._cluster = None
        try:
            if params.scheduler:
                self._client = Client(params.scheduler, timeout=params.connect_timeout)
            else:
                if params.workers is not None and params.workers < 1:
                    raise InputError(f"executor dask: workers must be at least 1, not {params.workers}")
                with _children_ignore_ctrl_c():
                    self._cluster = LocalCluster(n_workers=params.workers, threads_per_worker=params.threads_per_worker, processes=True,
                                                 memory_limit=params.memory_limit,
                                                 # dask's HTTP server binds even without a dashboard: a free loopback port,
                                                 # never a clash and never reachable from the network unless asked
                                                 dashboard_address=dashboard_address(params.dashboard))
                self._client = Client(self._cluster)
        except OSError as exc:
            self._close_cluster()
            raise HexplanError(f"executor dask: cannot reach the scheduler {params.scheduler or '(local cluster)'}: {exc}") from None
        self.max_pending = max(1, params.max_pending)
        self._futures: list[Any] = []

    @property
    def workers(self) -> int:
        return len(self._client.scheduler_info().get("workers", {}))

    def map(self, fn: Callable[[list[Any]], list[dict[str, Any]]], chunks: list[list[Any]]) -> Iterator[list[dict[str, Any]]]:
        from distributed import as_completed

        limit = max(1, self.workers) * (1 + self.max_pending)
        queue = iter(chunks)
        with _StopRequests() as stop:
            try:
                # pure=False: two chunks that look alike are still two pieces of work
                first = [self._client.submit(fn, c, pure=False) for c in islice(queue, limit)]
                self._futures = list(first)
                pending = as_completed(first)
                while not pending.is_empty():
                    # waiting here, not inside dask: see _StopRequests
                    while not pending.has_ready():
                        stop.check(timeout=_POLL_S)
                    for future in pending.next_batch(block=False):
                        stop.check()
                        result = future.result()
                        self._futures.remove(future)
                        future.release()
                        nxt = next(queue, None)
                        if nxt is not None:
                            f = self._client.submit(fn, nxt, pure=False)
                            self._futures.append(f)
                            pending.add(f)
                        yield result
                stop.check()  # a Ctrl-C while the last chunk was being written still ends as interrupted
            finally:
                self._cancel_pending()

    def _cancel_pending(self) -> None:
        """Cancel the chunks still queued or running (an interrupted sweep)."""
        if not self._futures:
            return
        if self._cluster is not None:
            # our own workers log a warning per cancelled chunk; a Ctrl-C has already said what stopped.
            # A shared cluster's workers (--scheduler) are not ours to reconfigure.
            try:
                self._client.run(_quiet_worker_logs)
            except Exception:  # noqa: BLE001  (a worker gone already: nothing left to quieten)
                pass
        self._client.cancel(self._futures)
        self._futures = []

    def _close_cluster(self) -> None:
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    def close(self) -> None:
        self._cancel_pending()
        self._client.close()
        self._close_cluster()


def build(params: DaskParams, options: dict[str, Any]) -> DaskExecutor:
    """The dask executor; ``options`` (``--workers``, ``--scheduler``) override ``params``."""
    from dataclasses import replace

    chosen = {k: options[k] for k in ("workers", "scheduler") if options.get(k) is not None}
    return DaskExecutor(replace(params, **chosen))


@hookimpl
def register_executors(register):
    register("dask", build, params=DaskParams, help="dask.distributed: a local cluster, or --scheduler ADDRESS (e.g. SLURM via dask-jobqueue).")
