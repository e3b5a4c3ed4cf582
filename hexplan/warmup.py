"""Compiling the kernels before they are needed, and saying so: ``hexplan warmup`` and first-run notices.

hexplan's hot loops are numba kernels compiled on first use and cached on disk (numba's cache for each
plugin module, :func:`hexplan.kernels.cache_dir` for bound templates). The first run on a machine, or
after an upgrade, spends tens of seconds compiling; later runs load the machine code in about a
second. :func:`warm_up` compiles a chosen set of components once (for CI and installers);
:class:`CompileNotice` tells a user on stderr when a step is slow because it compiles.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Callable, Iterable

from hexplan.components import Budget

#: Seconds a step may take before :class:`CompileNotice` says it is compiling.
NOTICE_AFTER_S = 1.0

#: The arena :func:`warm_up` compiles on when none is given: small (a fast world), with obstacles (every
#: branch of visibility and of the predator's wandering). Kernels do not depend on the arena's size.
WARM_UP_ARENA = {"name": "warmup", "layout": {"radius": 5}, "obstacles": [20, 21, 30, 31, 32, 45, 46, 58, 59, 60, 70]}


def where_cached() -> str:
    """Where compiled code is kept, in words (for notices)."""
    import os

    from hexplan.kernels import cache_dir

    folder = cache_dir()
    numba = os.environ.get("NUMBA_CACHE_DIR")
    parts = [f"{folder}" if folder is not None else "memory only (HEXPLAN_KERNELS=off)",
             f"numba's cache ({numba})" if numba else "numba's __pycache__ folders"]
    return " and ".join(parts)


class CompileNotice:
    """A context manager that prints, once a block has run ``after`` seconds, that it is compiling.

    ``with CompileNotice("the kernels of tlppo, particle and reactive", say): ...``: nothing is printed
    when the block is quick (the kernels came from the cache); otherwise one line when it turns slow
    and one with its duration at the end. ``say`` prints a line (to stderr).
    """

    def __init__(self, what: str, say: Callable[[str], None], after: float = NOTICE_AFTER_S):
        self.what, self.say, self.after = what, say, after
        self.announced = False
        self.seconds = 0.0
        self._lock = threading.Lock()

    def _announce(self) -> None:
        with self._lock:
            if self._done:
                return
            self.announced = True
        self.say(f"compiling {self.what}: this happens once (first run on this machine, or after an upgrade); "
                 f"the compiled code is cached in {where_cached()}...")

    def __enter__(self) -> "CompileNotice":
        self._done = False
        self._t0 = time.perf_counter()
        self._timer = threading.Timer(self.after, self._announce)
        self._timer.daemon = True
        self._timer.start()
        return self

    def __exit__(self, kind: object, *exc: object) -> None:
        with self._lock:
            self._done = True
        self._timer.cancel()
        self.seconds = time.perf_counter() - self._t0
        if self.announced and kind is None:
            self.say(f"compiled in {self.seconds:.1f} s; later runs load it from the cache")


@dataclass(frozen=True)
class Compiled:
    """One warmed pairing: a planner and a filter (with the arena's predator) and the seconds it took."""

    planner: str
    filter: str
    predator: str
    seconds: float


def warm_up(planners: Iterable[str], filters: Iterable[str], arena=None,
            on_start: Callable[[str, str], None] | None = None) -> list[Compiled]:
    """Compile the kernels of ``planners`` and ``filters`` with ``arena``'s predator (default a small arena).

    The world is computed once without its cache (the world-building kernels), then every planner is
    run with the first filter and every other filter with the first planner: one decision, one belief
    update and one lockstep step each, which is what compiles (or loads) their kernels and the predator's. ``on_start(planner, filter)`` is called before each pairing.
    """
    from hexplan.agent import Session
    from hexplan.components import Decision
    from hexplan.testing import make_problem

    from hexplan.world import compute_world

    planners, filters = list(planners), list(filters)
    if not planners or not filters:
        return []
    problem = make_problem(arena if arena is not None else WARM_UP_ARENA)
    compute_world(problem.arena)  # the world's own kernels (paths, visibility, LPPO), which a cached world skips
    pairs = [(p, filters[0]) for p in planners] + [(planners[0], f) for f in filters[1:]]
    done = []
    for planner, belief in pairs:
        if on_start is not None:
            on_start(planner, belief)
        t0 = time.perf_counter()
        with Session(problem.arena, planner, Budget(branches=8), filter=belief, transport="sim") as session:
            session.warm_up()
            obs = session.transport.start_episode(0, 0)
            if not obs.done:
                session.transport.act(Decision(cell=int(obs.prey)))
        done.append(Compiled(planner, belief, problem.arena.predator.plugin, time.perf_counter() - t0))
    return done


class CompileCount:
    """A context manager counting numba's compiles in this process: ``with CompileCount() as c: ...``.

    ``c.names`` maps each compiled function (``module.qualname``) to how many times it was compiled
    (a kernel compiled for a second set of argument types counts twice; a kernel loaded from the disk
    cache does not count); ``c.total`` is their sum. Nested compiles (a kernel's callees) count too.
    ``c.seconds`` maps each to the process CPU seconds its compiles took, its callees' own compiles
    left out (what ``hexplan bench startup --breakdown`` prints).
    """

    def __init__(self) -> None:
        from collections import Counter

        self.names: Counter[str] = Counter()
        self.seconds: Counter[str] = Counter()

    @property
    def total(self) -> int:
        return sum(self.names.values())

    def __enter__(self) -> "CompileCount":
        from numba.core import event

        names, seconds = self.names, self.seconds
        open_compiles: list[list] = []  # [name, start, callees' seconds] of the compiles under way

        class _Listener(event.Listener):
            def on_start(self, ev) -> None:
                func = ev.data["dispatcher"].py_func
                name = f"{func.__module__}.{func.__qualname__}"
                names[name] += 1
                open_compiles.append([name, time.process_time(), 0.0])

            def on_end(self, ev) -> None:
                if not open_compiles:
                    return
                name, start, inner = open_compiles.pop()
                took = time.process_time() - start
                seconds[name] += took - inner
                if open_compiles:
                    open_compiles[-1][2] += took

        self._listener = _Listener()
        event.register("numba:compile", self._listener)
        return self

    def __exit__(self, *exc: object) -> None:
        from numba.core import event

        event.unregister("numba:compile", self._listener)


def signatures(prefixes: tuple[str, ...] = ("hexplan", "hexplan_plugins")) -> dict[str, list[str]]:
    """Every compiled kernel of the loaded modules named under ``prefixes`` (bound copies included) and
    the argument types it was compiled for: ``{"module.name": ["(int64, ...)", ...]}``.

    A kernel should have one: a second is a compile that uniform argument types would have saved.
    """
    import sys

    from numba.core.dispatcher import Dispatcher

    found: dict[str, list[str]] = {}
    for name, module in list(sys.modules.items()):
        if module is None or not name.split(".")[0] in prefixes:
            continue
        for attr, value in list(vars(module).items()):
            if isinstance(value, Dispatcher) and value.py_func.__module__ == name and value.signatures:
                found[f"{name}.{attr}"] = [str(s) for s in value.signatures]
    return found
