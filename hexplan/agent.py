"""The agent loop: observe, update the belief, plan, act, through a :class:`hexplan.Transport` only.

One episode::

    obs = transport.start_episode(index, seed)        # the prey at the start
    belief.reset(obs); planner.reset()
    while not obs.done:
        decision = planner.decide(obs, belief, budget)  # timed here
        transport.send(decision)                         # real-time transports: the command first
        log(step record)                                 # flushed at once, off the frame -> command path
        obs = transport.act(decision)
        belief.update(obs)
    log(end record)

The loop knows neither the planner's nor the transport's kind: any :class:`hexplan.Planner`,
:class:`hexplan.BeliefFilter` and :class:`hexplan.Transport` will do. Every episode's randomness
derives from ``(seed, index)`` alone (:func:`episode_seed`), so any subset of a run's episodes
replays on its own, in any process and any order. See docs/episodes.md for the log format.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import IO, Any, Callable, Iterable, Sequence

import numpy as np

from hexplan.arena import Arena, load_arena, parse_overrides
from hexplan.components import NO_CELL, BeliefFilter, Budget, Decision, EpisodeTask, Observation, Planner, Problem, Transport
from hexplan.errors import HexplanError, PluginError
from hexplan.io import open_for_writing
from hexplan.stats import percentile, wilson_interval
from hexplan.waiting import Waiting

#: Keys whose values are wall-clock measurements: the only fields that differ between two runs with
#: the same seed (see :func:`strip_timing`).
TIMING_FIELDS = frozenset({"ms", "update_ms", "elapsed_s", "started", "time", "planner_ms", "decision_ms",
                           "ms_p50", "ms_p99", "ms_max", "ms_mean", "episodes_per_s"})

#: The budget of :meth:`Agent.warm_up`'s throwaway decision (capped: it only has to run the code once).
WARM_UP_BRANCHES = 8
WARM_UP_MS = 20.0

#: How many of the belief's most probable cells a step record keeps (for heat maps in ``render``).
BELIEF_TOP = 24

#: The alphabet of a step record's quantised belief (``belief.heat``, :func:`belief_heat`): the
#: character at index ``k`` is level ``k`` of :data:`HEAT_LEVELS`; URL-safe base64's order.
HEAT_ALPHABET = "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz-_"
HEAT_LEVELS = len(HEAT_ALPHABET) - 1
_HEAT_CODES = np.frombuffer(HEAT_ALPHABET.encode("ascii"), dtype=np.uint8)

#: How many of the planner's root options a step record keeps (``options``; see ``Decision.options``).
LOG_OPTIONS = 8

LOG_VERSION = 1


# -- seeds -------------------------------------------------------------------------------------------

def episode_seed(seed: int, index: int) -> int:
    """The seed of episode ``index`` of a run seeded ``seed`` (63 bits, from ``numpy.random.SeedSequence``).

    Derived from the pair alone, so episode 17 of seed 3 is the same episode whether it runs alone, as
    part of a thousand, or on another machine.
    """
    words = np.random.SeedSequence(int(seed), spawn_key=(int(index),)).generate_state(2, np.uint32)
    return int((int(words[0]) << 31) ^ int(words[1])) & ((1 << 63) - 1)


def component_rng(ep_seed: int, stream: int) -> np.random.Generator:
    """The Generator of one consumer of an episode's randomness (1: planner, 2: belief filter).

    The transport seeds its world from ``SeedSequence(ep_seed)`` itself; the spawn keys keep the three
    streams independent.
    """
    return np.random.default_rng(np.random.SeedSequence(int(ep_seed), spawn_key=(int(stream),)))


# -- building components -------------------------------------------------------------------------------

def make_transport(name: str, problem: Problem, options: dict[str, Any] | None = None) -> Transport:
    """Transport ``name`` for ``problem``: ``factory(problem, params, options)``."""
    from hexplan.assemble import make_component

    return make_component("transport", name, problem.arena, problem, dict(options or {}))


def make_planner(name: str, problem: Problem) -> Planner:
    from hexplan.assemble import make_component

    return make_component("planner", name, problem.arena, problem)


def make_filter(name: str, problem: Problem) -> BeliefFilter:
    from hexplan.assemble import make_component

    return make_component("filter", name, problem.arena, problem)


# -- the log ------------------------------------------------------------------------------------------

class LogWriteError(HexplanError):
    """The episode log cannot be written (a full disk, ``/dev/full``): the run stops (exit status 2);
    every record written before is in the file, flushed."""

    exit_code = 2


class EpisodeLog:
    """A JSON-lines episode log, each record written and flushed at once (Ctrl-C loses nothing).

    ``target`` None writes no file: the records go to ``listeners`` only (a live view without
    ``--log``). Each listener is called with every record after it is written, in the agent's
    thread, so it must be quick (:class:`hexplan.view.LiveView` queues the record and returns).
    """

    def __init__(self, target: str | Path | IO[str] | None, listeners: Sequence[Callable[[dict[str, Any]], None]] = ()):
        self.name = str(target) if isinstance(target, (str, Path)) else getattr(target, "name", "the log")
        self.listeners = list(listeners)
        self._file: IO[str] | None
        if isinstance(target, (str, Path)):
            self._file = open_for_writing(target)
            self._owned = True
        else:
            self._file = target
            self._owned = False

    def write(self, record: dict[str, Any]) -> None:
        if self._file is not None:
            try:
                self._file.write(json.dumps(record, separators=(",", ":"), default=_jsonable) + "\n")
                self._file.flush()
            except OSError as exc:
                raise LogWriteError(f"{self.name}: cannot write the log: {exc.strerror or exc}") from None
        for listener in self.listeners:
            listener(record)

    def close(self) -> None:
        if self._owned and self._file is not None:
            try:
                self._file.close()
            except OSError:  # the failed write already said so; what was flushed stays
                pass

    def __enter__(self) -> "EpisodeLog":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (set, frozenset, tuple)):
        return list(value)
    return str(value)


def strip_timing(record: Any) -> Any:
    """``record`` without its wall-clock fields (:data:`TIMING_FIELDS`), recursively."""
    if isinstance(record, dict):
        return {k: strip_timing(v) for k, v in record.items() if k not in TIMING_FIELDS}
    if isinstance(record, list):
        return [strip_timing(v) for v in record]
    return record


def belief_top(probabilities: np.ndarray, k: int = BELIEF_TOP) -> list[list[float]]:
    """The ``k`` most probable cells as ``[[cell, p], ...]`` (p rounded to 1e-4, zeros left out)."""
    p = np.asarray(probabilities, dtype=np.float64)
    k = min(k, p.size)
    idx = np.argpartition(-p, k - 1)[:k]
    idx = idx[np.lexsort((idx, -p[idx]))]
    return [[int(c), round(float(p[c]), 4)] for c in idx if p[c] > 0]


def belief_heat(probabilities: np.ndarray) -> dict[str, Any]:
    """The whole belief over cells, quantised for a log: ``{"max": p_max, "levels": "..."}``.

    ``levels`` has one character per cell id (:data:`HEAT_ALPHABET`; trailing zeros dropped, so its
    length may be below the cell count): cell ``i``'s probability is about ``max * level / 63``, with
    levels rounded up so that a cell with any mass is never level 0. One byte a cell: 331 for the
    lab's arena, where the 24 ``top`` cells alone leave most of a spread belief out.
    """
    p = np.asarray(probabilities, dtype=np.float64)
    peak = float(p.max()) if p.size else 0.0
    if not peak > 0:
        return {"max": 0.0, "levels": ""}
    levels = np.clip(np.ceil(p * (HEAT_LEVELS / peak)), 0, HEAT_LEVELS).astype(np.intp)  # peak * (63 / peak) may round above 63
    nonzero = np.flatnonzero(levels)
    return {"max": round(peak, 6), "levels": _HEAT_CODES[levels[: nonzero[-1] + 1]].tobytes().decode("ascii")}


def belief_record(belief: BeliefFilter) -> dict[str, Any]:
    """A step record's ``belief``: the filter's summary, its ``top`` cells and the whole belief quantised (``heat``)."""
    p = belief.probabilities()
    return {**belief.summary(), "top": belief_top(p), "heat": belief_heat(p)}


def decode_heat(heat: dict[str, Any], cells: int) -> np.ndarray:
    """``(cells,)`` float64 probabilities back from :func:`belief_heat`'s form (to within a level)."""
    out = np.zeros(cells)
    levels = str(heat.get("levels", ""))[:cells]
    codes = np.frombuffer(levels.encode("ascii", "replace"), dtype=np.uint8)
    lookup = np.zeros(256, np.float64)
    lookup[_HEAT_CODES] = np.arange(len(_HEAT_CODES))
    out[: len(codes)] = lookup[codes] * (float(heat.get("max", 0.0)) / HEAT_LEVELS)
    return out


def run_header(problem: Problem, planner: str, budget: Budget, filter: str, transport: str, seed: int,
               overrides: Sequence[tuple[str, Any]] = (), setup: dict[str, Any] | None = None,
               model: Problem | None = None) -> dict[str, Any]:
    """The first record of a log: enough of the arena to draw it, and the run's settings.

    ``problem`` is the world's (the predator that played); ``model``, the planners' when it differs
    (then the header's ``model`` holds its predator and what differs from the world's). ``setup`` is
    what the planner says of its own set-up (:func:`planner_setup`), e.g. the options it added to keep
    a way forward.
    """
    arena, world = problem.arena, problem.world
    header = {
        "type": "run", "version": LOG_VERSION,
        "arena": {"name": arena.name, "source": arena.source, "rules": arena.rules, "radius": arena.radius,
                  "spacing": arena.spacing, "obstacles": list(arena.obstacles), "start": int(world.start),
                  "goal": int(world.goal), "lppo": [int(c) for c in world.lppo], "world_key": world.key,
                  "forward_options": world.forward_options.tolist(),
                  "capture": {"rule": arena.capture.rule, "radius": arena.capture.radius, "line_of_sight": arena.capture.line_of_sight},
                  "predator": {"plugin": arena.predator.plugin, "destinations": arena.predator.destinations,
                               "speed": arena.predator.speed, "randomness": arena.predator.randomness},
                  "max_steps": problem.max_steps},
        "planner": planner, "budget": {"branches": budget.branches, "ms": budget.ms}, "filter": filter,
        "transport": transport, "seed": int(seed), "overrides": [[k, v] for k, v in overrides],
        "planner_setup": setup or {},
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    if arena.model_differs:
        header["model"] = model_record(arena)
    return header


def model_record(arena: Arena) -> dict[str, Any]:
    """The planners' model of the predator where it differs from the world's: ``{"predator": {...},
    "differs": {"predator.key": [world, model]}}`` (logs, ``--json`` and sweep records)."""
    assert arena.model is not None
    return {"predator": dataclasses.asdict(arena.model.predator),
            "differs": {k: list(v) for k, v in arena.model_differences().items()}}


def planner_setup(planner: Any) -> dict[str, Any]:
    """The planner's ``setup()`` (optional in :class:`hexplan.Planner`), or ``{}``."""
    describe = getattr(planner, "setup", None)
    return dict(describe()) if callable(describe) else {}


# -- one episode ----------------------------------------------------------------------------------------

def without_truth(observation: Observation) -> Observation:
    """``observation`` as planners and filters receive it: the true predator cell removed (:data:`NO_CELL`).

    Only the log keeps the truth; a plugin that tried to read it would see -1, so what a planner decides
    depends on what the prey sees alone (the replay test in tests/test_replay.py holds the agent to it).
    """
    return observation if observation.truth == NO_CELL else replace(observation, truth=NO_CELL)


def plugin_of(component: Any, kind: str, name: str | None = None) -> str:
    """``planner 'greedy' of plugin 'greedy' (package hexplan-greedy 0.2.0)`` for messages about a component;
    without a registered name, its class and the package its module comes from."""
    from hexplan.plugins import registry

    if name is not None and name in registry().components.get(kind, {}):
        return registry().describe(kind, name)
    cls = type(component)
    top = cls.__module__.split(".")[0]
    try:
        from importlib.metadata import packages_distributions

        dists = packages_distributions().get(top, [])
    except Exception:  # metadata of a broken environment: the module's name alone still says where to look
        dists = []
    return f"{kind} {cls.__module__}.{cls.__qualname__}" + (f" (package {', '.join(dists)})" if dists else "")


def handed_over(decision: Any, planner: Any, name: str | None = None) -> Decision:
    """``decision`` if it is a :class:`Decision` with an integer cell: what a planner hands the core is checked
    where it hands it over, so a mistake names the plugin rather than surfacing as a core traceback."""
    if not isinstance(decision, Decision):
        raise PluginError(f"{plugin_of(planner, 'planner', name)}: decide() returned {type(decision).__name__} "
                          f"{_short(decision)}, not a hexplan.Decision (return Decision(cell=...))")
    if isinstance(decision.cell, bool) or not isinstance(decision.cell, (int, np.integer)):
        raise PluginError(f"{plugin_of(planner, 'planner', name)}: decide() returned a Decision whose cell is "
                          f"{type(decision.cell).__name__} {_short(decision.cell)}, not an int cell id")
    return decision


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


@dataclass
class Agent:
    """A planner and a belief filter acting in a transport's world (see the module docstring)."""

    problem: Problem
    planner: Planner
    belief: BeliefFilter
    transport: Transport
    budget: Budget
    log: EpisodeLog | None = None
    on_step: Callable[[int, int], None] | None = None
    labels: dict[str, Any] = field(default_factory=dict)

    def run_episode(self, index: int, seed: int) -> dict[str, Any]:
        """Play episode ``index`` of a run seeded ``seed``; its result dict (see :func:`run_episodes`)."""
        ep_seed = episode_seed(seed, index)
        planner_rng, belief_rng = component_rng(ep_seed, 1), component_rng(ep_seed, 2)
        started = time.perf_counter()
        decision_ms: list[float] = []
        branches: list[int] = []
        stale = 0
        obs: Observation | None = None
        progress = Waiting(self.problem.world)
        report = getattr(self.planner, "report_options", None)
        if report is not None:  # the root's options only when something records them (Decision.options)
            report(LOG_OPTIONS if self.log is not None else 0)
        send = getattr(self.transport, "send", None)  # optional: see Transport.send
        try:
            obs = self.transport.start_episode(index, ep_seed)
            progress.see(obs)
            self._last_update_ms = 0.0
            self.belief.reset(without_truth(obs), belief_rng)
            self.planner.reset(planner_rng)
            while not obs.done:
                budget = self._budget()
                t0 = time.perf_counter()
                if obs.stale:
                    # tracking missing or old (real-time transports): hold instead of planning on a stale world
                    decision = Decision(cell=obs.prey, info={"hold": "stale"})
                else:
                    decision = handed_over(self.planner.decide(without_truth(obs), self.belief, budget, planner_rng),
                                           self.planner, self.labels.get("planner"))
                ms = (time.perf_counter() - t0) * 1000.0
                decision_ms.append(ms)
                branches.append(int(decision.branches))
                stale += bool(obs.stale)
                if send is not None:
                    send(decision)
                if self.log is not None:
                    self.log.write(self._step_record(index, obs, decision, ms))
                obs = self.transport.act(decision)
                if not obs.done and not obs.stale:
                    t1 = time.perf_counter()
                    self.belief.update(without_truth(obs), belief_rng)
                    self._last_update_ms = (time.perf_counter() - t1) * 1000.0
                progress.see(obs)
                if self.on_step is not None:
                    self.on_step(index, obs.step)
        except KeyboardInterrupt as stop:
            result = self._result(index, ep_seed, obs, "interrupted", decision_ms, branches, stale, started, progress)
            stop.episode_result = result  # Session.play counts the episode the Ctrl-C cut short
            if self.log is not None:
                self.log.write({"type": "end", **result})
            raise
        result = self._result(index, ep_seed, obs, obs.outcome or "interrupted", decision_ms, branches, stale, started, progress)
        end = getattr(self.belief, "end_episode", None)  # optional: see BeliefFilter.end_episode
        if end is not None and obs.done:
            result["belief"] = end(without_truth(obs))
        if self.log is not None:
            self.log.write({"type": "end", **result})
        return result

    def warm_up(self) -> None:
        """One throwaway decision and belief update (own seed, nothing logged) before any episode.

        Without it the first decision of a run would pay for compiling (or loading from numba's cache)
        the planner's and filter's kernels: seconds counted as decision time, and on a real-time
        transport's clock (which starts at :meth:`Transport.start_episode`) missed deadlines. Every
        transport, lockstep included, gets it. The budget is cut to a few branches or milliseconds: the
        code compiled is the same. Episodes reset both components, so decisions do not change.
        """
        rng = np.random.default_rng(0)
        start = int(self.problem.world.start)
        b = self.budget
        budget = Budget(branches=None if b.branches is None else min(b.branches, WARM_UP_BRANCHES),
                        ms=None if b.ms is None else min(b.ms, WARM_UP_MS))
        self.belief.reset(Observation(step=0, prey=start), rng)
        self.planner.reset(rng)
        decision = handed_over(self.planner.decide(Observation(step=0, prey=start), self.belief, budget, rng),
                               self.planner, self.labels.get("planner"))
        self.belief.update(Observation(step=1, prey=int(decision.cell)), rng)

    _last_update_ms = 0.0  # the belief update that led to the observation being decided on

    def _budget(self) -> Budget:
        deadline = self.transport.deadline_ms()
        if deadline is None:
            return self.budget
        ms = deadline if self.budget.ms is None else min(self.budget.ms, deadline)
        return Budget(branches=self.budget.branches, ms=max(ms, 0.0))

    def _step_record(self, index: int, obs: Observation, decision: Any, ms: float) -> dict[str, Any]:
        record = {
            "type": "step", "episode": index, "step": obs.step, "prey": obs.prey, "predator": obs.truth,
            "seen": obs.predator, "decision": int(decision.cell), "ms": round(ms, 3),
            "update_ms": round(self._last_update_ms, 3), "branches": int(decision.branches),
            "belief": belief_record(self.belief),
        }
        if decision.options:
            record["options"] = [[o.target, o.cell, o.visits, round(o.value, 4)] for o in decision.options]
        if obs.stale:
            record["stale"] = True
        if obs.time:
            record["time"] = round(obs.time, 4)
        if decision.info:
            record["info"] = decision.info
        if obs.meta:
            record["tracking"] = obs.meta
        return record

    def _result(self, index: int, ep_seed: int, obs: Observation | None, outcome: str, decision_ms: list[float],
                branches: list[int], stale: int, started: float, progress: Waiting) -> dict[str, Any]:
        steps = obs.step if obs is not None else 0
        extra: dict[str, Any] = {}
        if outcome == "interrupted":
            extra["reason"] = (obs.meta or {}).get("reason") if obs is not None else None
        health = getattr(self.transport, "health", None)  # optional: see Transport.health
        if health is not None:
            extra["health"] = health()
        return {
            "episode": index, "seed": ep_seed, **self.labels, "outcome": outcome, "survived": outcome == "goal",
            "steps": steps, "prey": obs.prey if obs is not None else -1, "predator": obs.truth if obs is not None else -1,
            "decisions": len(decision_ms), "branches_mean": round(float(np.mean(branches)), 2) if branches else 0.0,
            "stale_steps": stale, "longest_wait": progress.longest, "decision_ms": [round(x, 4) for x in decision_ms],
            "ms_p50": _round(percentile(decision_ms, 50)), "ms_p99": _round(percentile(decision_ms, 99)),
            "faults": dict(self.transport.faults()), "elapsed_s": round(time.perf_counter() - started, 4), **extra,
        }


def _round(x: float | None, digits: int = 4) -> float | None:
    return None if x is None else round(x, digits)


# -- many episodes --------------------------------------------------------------------------------------

class Session:
    """Components built once for many episodes: problem, planner, belief filter and transport.

    Building is where user errors surface (unknown names, bad parameters, endpoints), so a caller can
    build a session before it starts a progress bar. :meth:`play` runs episodes; :meth:`close`
    releases the transport.
    """

    def __init__(self, arena: Arena | str | Path, planner: str, budget: Budget | int, *, filter: str = "particle",
                 transport: str = "sim", transport_options: dict[str, Any] | None = None,
                 overrides: Sequence[tuple[str, Any]] = (), labels: dict[str, Any] | None = None):
        from hexplan.assemble import make_problem

        if not isinstance(arena, Arena):
            arena = load_arena(arena, overrides)
        self.budget = Budget(branches=budget) if isinstance(budget, int) else budget
        self.overrides = list(overrides)
        self.names = {"planner": planner, "filter": filter, "transport": transport}
        # the budget travels with the problem: a filter may size itself by it (Problem.budget)
        self.problem = dataclasses.replace(make_problem(arena), budget=self.budget)
        # the world plays its own predator; planners and filters know only the model (Arena.model)
        self.world_problem = dataclasses.replace(make_problem(arena, side="world"), budget=self.budget) \
            if arena.model_differs else self.problem
        self.planner = make_planner(planner, self.problem)
        self.belief = make_filter(filter, self.problem)
        self.transport = make_transport(transport, self.world_problem, transport_options)
        self.labels = {"planner": planner, "budget_branches": self.budget.branches, "budget_ms": self.budget.ms,
                       "filter": filter, "transport": transport, **(labels or {})}
        self.warm_s: float | None = None  # how long warm_up() took, once it has run

    def warm_up(self) -> float:
        """Run the planner and filter once before any episode (see :meth:`Agent.warm_up`); its seconds.

        :meth:`play` calls it first; a caller may call it earlier (``hexplan run`` does, to announce a
        first compilation before its progress bar starts). Only the first call does anything.
        """
        if self.warm_s is None:
            t0 = time.perf_counter()
            Agent(self.problem, self.planner, self.belief, self.transport, self.budget, labels=self.labels).warm_up()
            self.warm_s = time.perf_counter() - t0
        return self.warm_s

    def play(self, seed: int, indices: Iterable[int], log: str | Path | IO[str] | EpisodeLog | None = None,
             on_step: Callable[[int, int], None] | None = None,
             on_episode: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
        """Play episodes ``indices`` of a run seeded ``seed``; their result dicts (see :func:`run_episodes`)."""
        owned = None
        if log is not None and not isinstance(log, EpisodeLog):
            log = owned = EpisodeLog(log)
        agent = Agent(self.problem, self.planner, self.belief, self.transport, self.budget, log, on_step, self.labels)
        results: list[dict[str, Any]] = []
        try:
            if log is not None:
                n = self.names
                log.write(run_header(self.world_problem, n["planner"], self.budget, n["filter"], n["transport"], seed,
                                     self.overrides, planner_setup(self.planner), model=self.problem))
            self.warm_up()  # compile time is not decision time, in any transport
            for index in indices:
                try:
                    result = agent.run_episode(int(index), seed)
                except KeyboardInterrupt as stop:
                    # the episode under way ends as "interrupted", in the results as in the log
                    cut = getattr(stop, "episode_result", None)
                    if cut is not None:
                        results.append(cut)
                        if on_episode is not None:
                            on_episode(cut)
                    raise
                results.append(result)
                if on_episode is not None:
                    on_episode(result)
        finally:
            if owned is not None:
                owned.close()
        return results

    def close(self) -> None:
        self.transport.close()

    def __enter__(self) -> "Session":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def run_episodes(
    arena: Arena | str | Path,
    planner: str,
    budget: Budget | int,
    seed: int = 0,
    episodes: int | None = None,
    indices: Iterable[int] | None = None,
    *,
    filter: str = "particle",
    transport: str = "sim",
    transport_options: dict[str, Any] | None = None,
    overrides: Sequence[tuple[str, Any]] = (),
    log: str | Path | IO[str] | EpisodeLog | None = None,
    on_step: Callable[[int, int], None] | None = None,
    on_episode: Callable[[dict[str, Any]], None] | None = None,
    labels: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Play episodes of ``planner`` on ``arena``; one result dict per episode, in order of ``indices``.

    Parameters
    ----------
    arena : an :class:`Arena`, or a path loaded with ``overrides`` (``(key.path, value)`` pairs).
    planner, filter, transport : component names (see ``hexplan plugins``).
    budget : a :class:`Budget`, or an int number of branches.
    seed, episodes, indices : episode ``i`` is seeded by :func:`episode_seed` ``(seed, i)``; ``indices``
        (default ``range(episodes)``, one episode if neither is given) says which to play.
    transport_options : passed to the transport's factory (endpoints and the like).
    log : a path, an open text file or an :class:`EpisodeLog` for the JSON-lines log (header first).
    on_step, on_episode : progress callbacks ``(episode, step)`` and ``(result)``.
    labels : extra keys copied into every result (a sweep's variant name, say).

    Returns
    -------
    list of dict
        ``episode``, ``seed`` (the episode's own), ``outcome`` (``goal``, ``capture``, ``timeout`` or
        ``interrupted``), ``survived``, ``steps``, final ``prey``/``predator`` cells, ``decisions``,
        ``branches_mean``, ``stale_steps``, ``decision_ms`` (every decision's time), ``ms_p50``,
        ``ms_p99``, ``faults`` (the transport's counters), ``elapsed_s``, plus ``planner``, ``budget_branches``,
        ``budget_ms``, ``filter``, ``transport`` and ``labels``.
    """
    if indices is None:
        indices = range(1 if episodes is None else int(episodes))
    with Session(arena, planner, budget, filter=filter, transport=transport, transport_options=transport_options,
                 overrides=overrides, labels=labels) as session:
        return session.play(seed, indices, log, on_step, on_episode)


def run_tasks(tasks: Sequence[EpisodeTask], filter: str = "particle", transport: str = "sim") -> list[dict[str, Any]]:
    """Results of sweep tasks (the function executors map over chunks), in the order of ``tasks``.

    Consecutive tasks of the same arena, overrides, planner, budget and seed share one set of built
    components. Each result also carries ``index`` (the task's) and ``variant``.
    """
    out: list[dict[str, Any]] = []
    i = 0
    while i < len(tasks):
        t = tasks[i]
        j = i
        while j < len(tasks) and _same_run(tasks[j], t):
            j += 1
        overrides = parse_overrides(f"{k}={v}" for k, v in t.overrides)
        out.extend(run_episodes(t.arena_path, t.planner, t.budget, t.seed, indices=[x.index for x in tasks[i:j]],
                                filter=t.filter or filter, transport=t.transport or transport, overrides=overrides,
                                labels={"variant": t.variant}))
        for task, result in zip(tasks[i:j], out[len(out) - (j - i):]):
            result["index"] = task.index
        i = j
    return out


def _same_run(a: EpisodeTask, b: EpisodeTask) -> bool:
    return (a.arena_path, a.overrides, a.planner, a.budget, a.seed, a.variant, a.filter, a.transport) == \
           (b.arena_path, b.overrides, b.planner, b.budget, b.seed, b.variant, b.filter, b.transport)


# -- summaries ------------------------------------------------------------------------------------------

def summarize(results: Sequence[dict[str, Any]], confidence: float = 0.95) -> dict[str, Any]:
    """Survival with its Wilson interval, outcome counts and decision-time percentiles of ``results``."""
    n = len(results)
    counts = {o: 0 for o in ("goal", "capture", "timeout", "interrupted")}
    for r in results:
        counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
    lo, hi = wilson_interval(counts["goal"], n, confidence)
    times = [t for r in results for t in r.get("decision_ms", ())]
    steps = [r["steps"] for r in results]
    return {
        "episodes": n, "survived": counts["goal"], "survival": counts["goal"] / n if n else math.nan,
        "interval": [lo, hi], "confidence": confidence, "captures": counts["capture"], "timeouts": counts["timeout"],
        "interrupted": counts["interrupted"], "decisions": len(times), "steps_mean": float(np.mean(steps)) if steps else 0.0,
        "ms_p50": _round(percentile(times, 50)), "ms_p99": _round(percentile(times, 99)),
        "ms_max": _round(max(times) if times else None),
    }
