"""Compiling the kernels before they are needed, and saying so: ``hexplan warmup`` and first-run notices.

hexplan's hot loops are numba kernels compiled on first use and cached on disk (numba's cache for each
plugin module, :func:`hexplan.kernels.cache_dir` for bound templates). The first run on a machine, or
after an upgrade, spends tens of seconds compiling; later runs load the machine code in about a
second. :func:`warm_up` compiles a chosen set of components once (for CI and installers);
:class:`CompileNotice` tells a user on stderr when (and what) numba compiles.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Iterable

from hexplan.components import Budget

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


def kernel_owner(module: str) -> str:
    """Who a compiled kernel belongs to, for a notice: ``hexplan_plugins.planners._tlppo_kernels`` -> itself;
    a bound template (``hexplan.kernels.bind``, a module of the kernels folder) -> the template it copies."""
    import sys

    bound = getattr(sys.modules.get(module), "__hexplan_binding__", None)
    template = getattr(bound, "template", None)
    return str(template) if template else module


class CompileNotice:
    """A context manager that says on stderr when numba compiles in its block, and what.

    ``with CompileNotice("the kernels of tlppo, particle and reactive", say): ...``: it listens to numba's
    own ``numba:compile`` events, which fire only when a kernel is compiled (a kernel loaded from the disk
    cache, a slow machine or a slow import fires none), so nothing is printed when everything came from
    the cache. At the first compile: one line naming the kernel; at the end, one line with the number of
    kernels compiled, their modules and the seconds. ``say`` prints a line (to stderr).
    """

    def __init__(self, what: str, say: Callable[[str], None]):
        self.what, self.say = what, say
        self.announced = False
        self.seconds = 0.0
        self.compiled: dict[str, int] = {}  # module (or bound template) -> kernels compiled

    def __enter__(self) -> "CompileNotice":
        from numba.core import event

        notice = self

        class _Listener(event.Listener):
            def on_start(self, ev) -> None:
                func = ev.data["dispatcher"].py_func
                owner = kernel_owner(func.__module__)
                notice.compiled[owner] = notice.compiled.get(owner, 0) + 1
                if not notice.announced:
                    notice.announced = True
                    notice.say(f"compiling {notice.what} (first {owner}.{func.__qualname__}): this happens once "
                               f"(first run on this machine, or after an upgrade); the compiled code is cached in "
                               f"{where_cached()}...")

            def on_end(self, ev) -> None:
                pass

        self._listener = _Listener()
        self._t0 = time.perf_counter()
        event.register("numba:compile", self._listener)
        return self

    def __exit__(self, kind: object, *exc: object) -> None:
        from numba.core import event

        event.unregister("numba:compile", self._listener)
        self.seconds = time.perf_counter() - self._t0
        if self.announced and kind is None:
            total = sum(self.compiled.values())
            where = ", ".join(f"{m} ({n})" for m, n in sorted(self.compiled.items(), key=lambda kv: -kv[1]))
            self.say(f"compiled {total} kernel{'s' if total != 1 else ''} in {self.seconds:.1f} s ({where}); "
                     "later runs load them from the cache")


@dataclass(frozen=True)
class Compiled:
    """One warmed pairing: a planner and a filter (with the arena's predator) and the seconds it took."""

    planner: str
    filter: str
    predator: str
    seconds: float


@dataclass(frozen=True)
class Skipped:
    """A component :func:`warm_up` could not build with its default parameters, and why (the error's text)."""

    kind: str
    name: str
    reason: str


@dataclass(frozen=True)
class WarmUp:
    """What :func:`warm_up` did: the pairings compiled and the components skipped."""

    compiled: list[Compiled]
    skipped: list[Skipped]


def warm_up(planners: Iterable[str] | None = None, filters: Iterable[str] | None = None, arena=None,
            on_start: Callable[[str, str], None] | None = None) -> WarmUp:
    """Compile the kernels of ``planners`` and ``filters`` with ``arena``'s predator (default a small arena).

    ``None`` means every installed planner (filter). The world is computed once without its cache (the
    world-building kernels), then every planner is run with the first filter and every other filter with
    the first planner: one decision, one belief update and one lockstep step each, which is what compiles
    (or loads) their kernels and the predator's. ``on_start(planner, filter)`` is called before each pairing.

    A component named explicitly must build (its errors propagate: exit status 2 for bad input). One
    taken by default that cannot be built with the arena's parameters (``policy`` needs
    ``plugins.policy.path``; a plugin whose optional dependency is missing) is skipped and listed in
    :attr:`WarmUp.skipped` with the error that stopped it: what can be warmed is warmed.
    """
    from hexplan.agent import Session, make_filter, make_planner
    from hexplan.components import Decision
    from hexplan.errors import HexplanError
    from hexplan.plugins import registry
    from hexplan.testing import make_problem
    from hexplan.world import compute_world

    reg = registry()
    chosen = {"planner": planners is not None, "filter": filters is not None}
    names = {"planner": list(planners) if planners is not None else reg.names("planner"),
             "filter": list(filters) if filters is not None else reg.names("filter")}
    for kind, listed in names.items():
        for name in listed:
            reg.get(kind, name)  # an unknown name is an input error, whether listed or not
    problem = make_problem(arena if arena is not None else WARM_UP_ARENA)
    skipped: list[Skipped] = []
    for kind, make in (("planner", make_planner), ("filter", make_filter)):
        if chosen[kind]:
            continue
        for name in list(names[kind]):
            try:
                make(name, problem)
            except (HexplanError, ImportError) as exc:
                skipped.append(Skipped(kind, name, str(exc).splitlines()[0] if str(exc) else type(exc).__name__))
                names[kind].remove(name)
    planners, filters = names["planner"], names["filter"]
    if not planners or not filters:
        return WarmUp([], skipped)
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
    return WarmUp(done, skipped)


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
