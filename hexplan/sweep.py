"""Sweeps: episodes over a grid of planners × budgets × variants, run by an executor, streamed to disk.

A sweep is planned as one :class:`~hexplan.components.EpisodeTask` per *unit* ``(planner, budget,
variant, episode index)``. Each unit's seed is derived from the sweep seed and the unit's key alone
(:func:`episode_seed`), so its result does not depend on the executor, the number of workers, the chunk
sizes or the order in which chunks finish. Tasks go to the executor in chunks of one
``(planner, budget, variant)`` point (a worker builds the problem and planner once per chunk).

The results file is JSON lines, appended as chunks finish and fsynced, so a crash or Ctrl-C loses at
most the chunks in flight:

- the first line is the sweep's header (``record: "sweep"``: seed, arena, its content hash, the
  ``--set`` overrides) and fixes what the file is about: a rerun with another seed or arena is refused;
- each run of the sweep command adds a ``record: "run"`` line (planners, budgets, variants, executor);
- every episode is one ``record: "episode"`` line: the unit key, its seed and the runner's result
  (``outcome``, ``steps``, ``decision_ms``...).

Rerunning with the same file resumes: units already present are skipped, and a torn last line (a
crash mid-write) is cut off. :func:`summarize` turns the episode lines into survival rates with Wilson
intervals and decision-time percentiles per point.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Sequence

import numpy as np

from hexplan.components import Budget, EpisodeTask, Executor
from hexplan.errors import HexplanError

FORMAT_VERSION = 1
MICE_SURVIVAL = 0.86  # the mice's survival in the paper's arena (its Fig. 3a)
DEADLINE_MS = 150.0  # one cell at the mouse's 0.76 m/s: the real-time limit per decision (Fig. 3b)

ChunkFn = Callable[[list[EpisodeTask]], list[dict[str, Any]]]
UnitKey = tuple[str, str, str, int]


class SweepError(HexplanError):
    """A sweep that cannot start: a bad grid, budget or variant, a results file of another sweep (exit 2)."""

    exit_code = 2


class SweepFailed(SweepError):
    """A chunk of episodes failed while the sweep ran (exit 1); what finished before stays in the file."""

    exit_code = 1


# --- the grid -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Variant:
    """A named set of overrides (``key.path``, YAML value text), applied after the sweep's own.

    Every key is an arena key (``lppo.k``, ``rules``, ``plugins.tlppo.horizon``...), except ``filter``,
    which chooses the belief filter plugin of the variant's episodes.
    """

    name: str
    overrides: tuple[tuple[str, str], ...] = ()

    @property
    def arena_overrides(self) -> tuple[tuple[str, str], ...]:
        return tuple((k, v) for k, v in self.overrides if k != "filter")

    @property
    def filter(self) -> str | None:
        chosen = [v for k, v in self.overrides if k == "filter"]
        return chosen[-1] if chosen else None


@dataclass(frozen=True)
class SweepSpec:
    """What to run: every planner × budget × variant, ``episodes`` each, seeded by ``seed``.

    ``overrides`` (``--set``) apply to every variant; ``variants`` default to one unnamed variant;
    ``filter`` is the belief filter of every variant that does not choose its own.
    """

    arena_path: str
    planners: tuple[str, ...]
    budgets: tuple[Budget, ...]
    episodes: int
    seed: int = 0
    variants: tuple[Variant, ...] = (Variant(""),)
    overrides: tuple[tuple[str, str], ...] = ()
    filter: str = "particle"

    def __post_init__(self) -> None:
        problems = []
        if not self.planners:
            problems.append("no planner given")
        if len(set(self.planners)) != len(self.planners):
            problems.append(f"a planner is given twice: {', '.join(self.planners)}")
        if not self.budgets:
            problems.append("no budget given")
        labels = [budget_label(b) for b in self.budgets]
        if len(set(labels)) != len(labels):
            problems.append(f"a budget is given twice: {', '.join(labels)}")
        if self.episodes < 1:
            problems.append(f"--episodes must be at least 1, not {self.episodes}")
        if self.seed < 0:
            problems.append(f"--seed must be non-negative, not {self.seed}")
        names = [v.name for v in self.variants]
        if not names or len(set(names)) != len(names):
            problems.append(f"variant names must be unique: {', '.join(names) or '(none)'}")
        if problems:
            raise SweepError("; ".join(problems))

    @property
    def points(self) -> list[tuple[str, Budget, Variant]]:
        """Every (planner, budget, variant), budgets ascending within a planner and variant."""
        order = sorted(self.budgets, key=_budget_cost)
        return [(p, b, v) for p in self.planners for v in self.variants for b in order]


def budget_label(budget: Budget) -> str:
    """The budget as the sweep writes it: ``"100"`` (branches), ``"150ms"``, or ``"1000/150ms"`` (both)."""
    if budget.ms is None:
        return str(budget.branches)
    ms = f"{budget.ms:g}ms"
    return ms if budget.branches is None else f"{budget.branches}/{ms}"


def _budget_cost(budget: Budget) -> float:
    return float(budget.branches) if budget.branches is not None else 1e12 + float(budget.ms or 0)


_SERIES = (1, 2, 5)


def _series_between(lo: int, hi: int) -> list[int]:
    """The 1-2-5 series strictly between ``lo`` and ``hi``."""
    out = []
    decade = 1
    while decade <= hi:
        for m in _SERIES:
            v = m * decade
            if lo < v < hi:
                out.append(v)
        decade *= 10
    return out


_INT = re.compile(r"^(\d+(?:\.\d+)?)([kKmM]?)$")


def _parse_count(text: str) -> int | None:
    m = _INT.match(text)
    if not m:
        return None
    value = float(m.group(1)) * {"": 1, "k": 1_000, "m": 1_000_000}[m.group(2).lower()]
    return int(value) if value == int(value) and value >= 1 else None


def parse_budgets(text: str) -> tuple[Budget, ...]:
    """Budgets from ``--budgets``: comma-separated items, in any order.

    An item is a branch count (``100``, ``20k``, ``1.5m``), a time (``150ms``), both (``1000/150ms``,
    whichever ends first), ``A..B`` (the 1-2-5 series from A to B: ``5..200`` = 5,10,20,50,100,200), or
    ``...`` between two counts, which fills in the 1-2-5 series between them (``5,10,...,200000``).
    """
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise SweepError("--budgets is empty")
    budgets: list[Budget] = []
    pending_fill = False
    for item in items:
        if item in ("...", "…"):
            if not budgets or budgets[-1].branches is None or budgets[-1].ms is not None:
                raise SweepError(f"--budgets {text!r}: '...' must follow a branch count")
            pending_fill = True
            continue
        if ".." in item:
            a, _, b = item.partition("..")
            lo, hi = _parse_count(a), _parse_count(b)
            if lo is None or hi is None or lo > hi:
                raise SweepError(f"--budgets: {item!r} is not a range A..B of branch counts with A <= B")
            new = [Budget(branches=lo)] + [Budget(branches=v) for v in _series_between(lo, hi)] + ([Budget(branches=hi)] if hi > lo else [])
        else:
            new = [_parse_budget_item(item)]
        if pending_fill:
            prev, nxt = budgets[-1].branches, new[0].branches
            if nxt is None or new[0].ms is not None or nxt <= prev:  # type: ignore[operator]
                raise SweepError(f"--budgets {text!r}: '...' must stand between two increasing branch counts")
            budgets.extend(Budget(branches=v) for v in _series_between(prev, nxt))  # type: ignore[arg-type]
            pending_fill = False
        budgets.extend(new)
    if pending_fill:
        raise SweepError(f"--budgets {text!r}: '...' needs a branch count after it")
    seen: dict[str, Budget] = {}
    for b in budgets:
        seen.setdefault(budget_label(b), b)
    return tuple(seen.values())


def _parse_budget_item(item: str) -> Budget:
    branches_text, sep, ms_text = item.partition("/")
    if not sep and item.lower().endswith("ms"):
        branches_text, ms_text = "", item
    branches = _parse_count(branches_text) if branches_text else None
    ms = None
    if ms_text:
        try:
            ms = float(ms_text[:-2]) if ms_text.lower().endswith("ms") else None
        except ValueError:
            ms = None
        if ms is None or not ms > 0:
            raise SweepError(f"--budgets: {item!r}: a time is written like 150ms")
    if branches_text and branches is None:
        raise SweepError(f"--budgets: {item!r} is not a positive whole number of branches (or 150ms, or A..B)")
    return Budget(branches=branches, ms=ms)


_VARIANT_NAME = re.compile(r"^[A-Za-z0-9_.+-]+$")
_OVERRIDE_SPLIT = re.compile(r",(?=\s*[A-Za-z_][\w.\-]*\s*=)")


def parse_variant(text: str) -> Variant:
    """A ``--variant``: ``NAME`` or ``NAME:key=value,key=value`` (values are YAML and may hold commas)."""
    name, _, rest = text.partition(":")
    name = name.strip()
    if not _VARIANT_NAME.match(name):
        raise SweepError(f"--variant {text!r}: a variant needs a name of letters, digits and _.+- (NAME:key=value,...)")
    overrides = []
    for pair in _OVERRIDE_SPLIT.split(rest) if rest.strip() else []:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise SweepError(f"--variant {text!r}: {pair!r} is not key=value")
        overrides.append((key.strip(), value.strip()))
    return Variant(name, tuple(overrides))


def parse_sets(pairs: Iterable[str]) -> tuple[tuple[str, str], ...]:
    """``--set key=value`` strings as (key, value text) pairs."""
    out = []
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            raise SweepError(f"--set {pair!r}: expected key=value")
        out.append((key.strip(), value.strip()))
    return tuple(out)


def _key_int(text: str) -> int:
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")


def point_seed(seed: int, planner: str, budget: str, variant: str) -> int:
    """The run seed of one point ``(planner, budget, variant)``, from the sweep seed (a numpy SeedSequence).

    Episode ``i`` of the point is then episode ``i`` of a run with this seed
    (:func:`hexplan.agent.episode_seed`), so a unit's randomness depends on ``(sweep seed, planner,
    budget, variant, index)`` only, and ``hexplan run ARENA --planner P --budget B --seed <point seed>``
    replays a point's episodes. Strings enter the spawn key through a hash that is the same in every
    process (never Python's salted ``hash``).
    """
    ss = np.random.SeedSequence(entropy=seed, spawn_key=(_key_int(planner), _key_int(budget), _key_int(variant)))
    return int(ss.generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def episode_seed(seed: int, planner: str, budget: str, variant: str, index: int) -> int:
    """The seed the episode engine gives unit ``(planner, budget, variant, index)`` of a sweep seeded ``seed``."""
    from hexplan.agent import episode_seed as run_episode_seed

    return run_episode_seed(point_seed(seed, planner, budget, variant), index)


def plan(spec: SweepSpec) -> list[EpisodeTask]:
    """Every unit of the sweep as a task, grouped by point, budgets ascending."""
    arena_path = str(Path(spec.arena_path).resolve())
    tasks = []
    for planner, budget, variant in spec.points:
        seed = point_seed(spec.seed, planner, budget_label(budget), variant.name)
        overrides = spec.overrides + variant.arena_overrides
        for i in range(spec.episodes):
            tasks.append(EpisodeTask(arena_path, planner, budget, seed, i, overrides, variant.name, variant.filter or spec.filter))
    return tasks


def unit_key(task: EpisodeTask) -> UnitKey:
    return (task.planner, budget_label(task.budget), task.variant, task.index)


def record_key(record: dict[str, Any]) -> UnitKey:
    return (record["planner"], str(record["budget"]), record.get("variant", ""), int(record["index"]))


def chunk_size_for(budget: Budget, chunk_branches: int = 50_000, most: int = 50) -> int:
    """Episodes per chunk so that a chunk costs roughly the same whatever the budget.

    Cheap points go in big chunks (less overhead), costly ones in small chunks (less lost on a crash,
    better balance across workers at the end of a sweep).
    """
    if budget.branches is not None:
        return max(1, min(most, chunk_branches // max(1, budget.branches)))
    return max(1, min(most, int(2_000 // max(1.0, budget.ms or 1.0))))


def make_chunks(tasks: Sequence[EpisodeTask], chunk_size: int | None = None) -> list[list[EpisodeTask]]:
    """Tasks cut into chunks of one point each (``chunk_size`` episodes, or :func:`chunk_size_for`)."""
    by_point: dict[tuple[str, str, str], list[EpisodeTask]] = {}
    for t in tasks:
        by_point.setdefault((t.planner, budget_label(t.budget), t.variant), []).append(t)
    chunks = []
    for group in by_point.values():
        size = chunk_size or chunk_size_for(group[0].budget)
        chunks.extend(group[i : i + size] for i in range(0, len(group), size))
    return chunks


# --- the results file -----------------------------------------------------------------------------


def arena_fingerprint(arena_path: str, overrides: Sequence[tuple[str, str]] = ()) -> str:
    """A hash of the resolved arena (file, ``extends`` and presets applied, then ``overrides``).

    Loading it also validates the arena and the overrides, so a typo fails before any worker starts.
    """
    from hexplan.arena.load import load_arena, parse_overrides

    arena = load_arena(arena_path, parse_overrides(f"{k}={v}" for k, v in overrides))
    blob = json.dumps(arena.to_dict(), sort_keys=True, default=list).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def read_results(path: str | Path) -> tuple[dict[str, Any] | None, list[dict[str, Any]], list[dict[str, Any]]]:
    """``(header, runs, episodes)`` of a results file; a torn last line is ignored.

    Several files (e.g. from different machines) can be summarised together by concatenating the
    episodes of each.
    """
    header: dict[str, Any] | None = None
    runs: list[dict[str, Any]] = []
    episodes: list[dict[str, Any]] = []
    path = Path(path)
    try:
        if path.suffix == ".gz":  # an archived results file (docs/results keeps one)
            import gzip

            lines = gzip.decompress(path.read_bytes()).decode().split("\n")
        else:
            lines = path.read_text().split("\n")
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise SweepError(f"cannot read results file {path}: {getattr(exc, 'strerror', None) or exc}") from None
    torn_tail = lines and lines[-1] != ""
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            if torn_tail and n == len(lines):
                break  # written half way when the process died
            raise SweepError(f"{path}:{n}: not a JSON line of a sweep results file") from None
        kind = rec.get("record") if isinstance(rec, dict) else None
        if kind == "sweep" and header is None:
            header = rec
        elif kind == "run":
            runs.append(rec)
        elif kind == "episode":
            episodes.append(rec)
        else:
            raise SweepError(f"{path}:{n}: unexpected line (record {kind!r}); is this a sweep results file?")
    if (runs or episodes) and header is None:
        raise SweepError(f"{path}: no sweep header line")
    return header, runs, episodes


class ResultsWriter:
    """Appends JSON lines to a results file, each batch flushed and fsynced before returning."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._cut_torn_tail()
        self._file = open(self.path, "a", encoding="utf-8")

    def _cut_torn_tail(self) -> None:
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            with open(self.path, "r+b") as f:
                f.truncate(data.rfind(b"\n") + 1)

    def write(self, records: Iterable[dict[str, Any]]) -> None:
        text = "".join(json.dumps(r, separators=(",", ":")) + "\n" for r in records)
        self._file.write(text)
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


@dataclass(frozen=True)
class TaggedChunk:
    """The function an executor runs: ``fn(tasks)`` with each result tagged by its unit key and seed."""

    fn: ChunkFn

    def __call__(self, tasks: list[EpisodeTask]) -> list[dict[str, Any]]:
        results = self.fn(tasks)
        if len(results) != len(tasks):
            raise SweepFailed(f"the episode runner returned {len(results)} results for {len(tasks)} episodes")
        out = []
        for t, r in zip(tasks, results):
            # the unit key is the sweep's, whatever the runner names its own fields
            out.append({"record": "episode", **r, "planner": t.planner, "budget": budget_label(t.budget), "branches": t.budget.branches,
                        "ms": t.budget.ms, "variant": t.variant, "index": t.index, "point_seed": t.seed})
        return out


@dataclass
class SweepRun:
    """What :func:`run_sweep` did: units planned, skipped (already in the file) and run now."""

    planned: int
    skipped: int
    done: int = 0
    elapsed_s: float = 0.0
    episodes: list[dict[str, Any]] = field(default_factory=list)


def _check_resume(out: Path, header: dict[str, Any], runs: list[dict[str, Any]], spec: SweepSpec, fingerprint: str) -> None:
    problems = []
    if header.get("version") != FORMAT_VERSION:
        problems.append(f"format version {header.get('version')} (this hexplan writes {FORMAT_VERSION})")
    if header.get("seed") != spec.seed:
        problems.append(f"seed {header.get('seed')} (now {spec.seed})")
    if header.get("arena_hash") != fingerprint:
        problems.append(f"arena {header.get('arena')} with hash {header.get('arena_hash')} (now {spec.arena_path}, hash {fingerprint})")
    if header.get("filter", "particle") != spec.filter:
        problems.append(f"--filter {header.get('filter')} (now {spec.filter})")
    if [list(p) for p in header.get("overrides", [])] != [list(p) for p in spec.overrides]:
        problems.append(f"--set {header.get('overrides')} (now {[list(p) for p in spec.overrides]})")
    known: dict[str, list[list[str]]] = {}
    for run in runs:
        for name, ov in run.get("variants", {}).items():
            known.setdefault(name, ov)
    for v in spec.variants:
        if v.name in known and known[v.name] != [list(p) for p in v.overrides]:
            problems.append(f"variant {v.name!r} defined as {known[v.name]} (now {[list(p) for p in v.overrides]})")
    if problems:
        raise SweepError(f"{out} holds another sweep: " + "; ".join(problems) + ". Use another --out, or delete the file to start over.")


def run_sweep(
    spec: SweepSpec,
    executor: Executor,
    out: str | Path,
    fn: ChunkFn | None = None,
    chunk_size: int | None = None,
    on_chunk: Callable[[list[dict[str, Any]]], None] | None = None,
    on_start: Callable[[int, int], None] | None = None,
    run_info: dict[str, Any] | None = None,
) -> SweepRun:
    """Run the units of ``spec`` not yet in ``out`` through ``executor``, appending results as chunks finish.

    Parameters
    ----------
    fn
        Runs a chunk of tasks (all of one point) and returns one result dict per task, in order;
        default :func:`run_chunk` (the episode engine). It must be picklable for process executors.
    chunk_size
        Episodes per chunk; default :func:`chunk_size_for` the budget.
    on_start, on_chunk
        Progress callbacks: ``on_start(planned, to_run)``, then ``on_chunk(records)`` per finished chunk.

    Raises
    ------
    SweepError
        ``out`` belongs to another sweep (seed, arena, overrides, filter or a variant differ).
    SweepFailed
        A chunk failed (the results written so far stay; rerunning resumes).
    """
    out = Path(out)
    fingerprint = arena_fingerprint(spec.arena_path, spec.overrides)
    for v in spec.variants:
        if v.arena_overrides:
            arena_fingerprint(spec.arena_path, spec.overrides + v.arena_overrides)
    header = runs = None
    episodes: list[dict[str, Any]] = []
    if out.exists() and out.stat().st_size > 0:
        header, runs, episodes = read_results(out)
    if header is not None:
        _check_resume(out, header, runs or [], spec, fingerprint)
    done_keys = {record_key(r) for r in episodes}
    tasks = plan(spec)
    todo = [t for t in tasks if unit_key(t) not in done_keys]
    result = SweepRun(planned=len(tasks), skipped=len(tasks) - len(todo))
    if on_start:
        on_start(len(tasks), len(todo))
    t0 = time.perf_counter()
    with ResultsWriter(out) as writer:
        if header is None:
            writer.write([{"record": "sweep", "version": FORMAT_VERSION, "arena": str(Path(spec.arena_path)), "arena_hash": fingerprint,
                           "seed": spec.seed, "overrides": [list(p) for p in spec.overrides], "filter": spec.filter}])
        writer.write([{"record": "run", "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "planners": list(spec.planners),
                       "budgets": [budget_label(b) for b in spec.budgets], "episodes": spec.episodes,
                       "variants": {v.name: [list(p) for p in v.overrides] for v in spec.variants}, "to_run": len(todo), **(run_info or {})}])
        if not todo:
            return result
        tagged = TaggedChunk(fn or run_chunk)
        chunks = make_chunks(todo, chunk_size)
        try:
            for records in executor.map(tagged, chunks):
                writer.write(records)
                result.done += len(records)
                result.episodes.extend(records)
                if on_chunk:
                    on_chunk(records)
        except (HexplanError, KeyboardInterrupt):
            raise
        except Exception as exc:
            raise SweepFailed(f"a chunk failed: {type(exc).__name__}: {exc}\n{result.done} episodes of this run were saved to {out}; rerun the same command to resume") from exc
        finally:
            result.elapsed_s = time.perf_counter() - t0
    return result


def make_executor(name: str, options: dict[str, Any] | None = None, raw_params: dict[str, Any] | None = None) -> Executor:
    """Build executor ``name`` from its plugin: ``factory(params, options)``.

    ``raw_params`` fill the executor's parameter dataclass (from the arena's ``plugins.<name>`` section
    and ``--set plugins.<name>.<key>=...``); ``options`` are the command line's (``workers``, ``scheduler``).
    """
    from hexplan.arena.params import build_params
    from hexplan.plugins import registry

    component = registry().get("executor", name)
    params = build_params(component.params_type, raw_params, f"plugins.{name}")
    return component.factory(params, dict(options or {}))


# --- the episode runner on a worker ---------------------------------------------------------------

def run_chunk(tasks: list[EpisodeTask]) -> list[dict[str, Any]]:
    """Play each task's episode with the episode engine (:func:`hexplan.agent.run_tasks`), one result per task.

    A chunk is one point, so its components (problem, planner, filter, transport) are built once.
    """
    from hexplan.agent import run_tasks

    return run_tasks(tasks)


# --- the summary ----------------------------------------------------------------------------------


def wilson(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a proportion (:func:`hexplan.stats.wilson_interval`); ``(0, 1)`` when ``n`` is 0."""
    from hexplan.stats import wilson_interval

    return wilson_interval(successes, n, confidence)


def _decision_times(record: dict[str, Any]) -> list[float]:
    times = record.get("decision_ms")
    return [float(t) for t in times] if isinstance(times, list) else []


def _branches_used(record: dict[str, Any]) -> float | None:
    mean, decisions = record.get("branches_mean"), record.get("decisions")
    if isinstance(mean, (int, float)) and isinstance(decisions, int):
        return float(mean) * decisions
    return None


def summarize(episodes: Iterable[dict[str, Any]], planners: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """One row per (planner, variant, budget): survival with its Wilson interval, outcomes, decision times.

    Survival counts ``goal`` outcomes only (timeouts and interruptions are failures). ``decision_p50_ms``
    and ``decision_p99_ms`` are over all decisions of the point; ``us_per_branch`` is total decision time
    over total branches where the runner reports branches used, else the budget.
    """
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in episodes:
        groups[(r["planner"], r.get("variant", ""), str(r["budget"]))].append(r)
    rows = []
    for (planner, variant, budget), recs in groups.items():
        outcomes = defaultdict(int)
        for r in recs:
            outcomes[r.get("outcome", "?")] += 1
        n = len(recs)
        goal = outcomes.get("goal", 0)
        lo, hi = wilson(goal, n)
        times = np.array([t for r in recs for t in _decision_times(r)], dtype=np.float64)
        branches = recs[0].get("branches")
        used = [_branches_used(r) for r in recs]
        total_branches = sum(u for u in used if u is not None) if all(u is not None for u in used) else (branches or 0) * len(times)
        rows.append({
            "planner": planner, "variant": variant, "budget": budget, "branches": branches, "ms": recs[0].get("ms"),
            "episodes": n, "goal": goal, "capture": outcomes.get("capture", 0), "timeout": outcomes.get("timeout", 0),
            "other": n - goal - outcomes.get("capture", 0) - outcomes.get("timeout", 0),
            "survival": goal / n, "ci_low": lo, "ci_high": hi,
            "steps_mean": float(np.mean([r.get("steps", 0) for r in recs])),
            "decisions": int(times.size),
            "decision_p50_ms": float(np.percentile(times, 50)) if times.size else None,
            "decision_p99_ms": float(np.percentile(times, 99)) if times.size else None,
            "decision_mean_ms": float(times.mean()) if times.size else None,
            "us_per_branch": float(times.sum() * 1000.0 / total_branches) if times.size and total_branches else None,
        })
    order = {p: i for i, p in enumerate(planners or [])}
    rows.sort(key=lambda r: (order.get(r["planner"], len(order)), r["planner"], r["variant"],
                             r["branches"] if r["branches"] is not None else math.inf, r["ms"] or 0.0))
    return rows


def curves(rows: Sequence[dict[str, Any]]) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """Rows with a branch budget and no time cap, grouped by (planner, variant), branches ascending."""
    out: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        if r["branches"] is not None and r["ms"] is None:
            out[(r["planner"], r["variant"])].append(r)
    for v in out.values():
        v.sort(key=lambda r: r["branches"])
    return dict(out)


def branches_to_reach(curve: Sequence[dict[str, Any]], level: float = MICE_SURVIVAL) -> dict[str, Any]:
    """Where a survival curve first reaches ``level``.

    ``first``: the smallest budget whose survival is at least ``level``; ``interpolated``: the crossing
    on a log-branches axis between it and the budget before; ``significant``: the smallest budget whose
    whole 95% interval lies at or above ``level``. Each is None when the curve never gets there.
    """
    first = interpolated = significant = None
    prev = None
    for r in curve:
        if first is None and r["survival"] >= level:
            first = r["branches"]
            if prev is None or prev["survival"] >= level:
                interpolated = float(first)
            else:
                a, b = math.log(prev["branches"]), math.log(r["branches"])
                f = (level - prev["survival"]) / (r["survival"] - prev["survival"])
                interpolated = float(math.exp(a + f * (b - a)))
        if significant is None and r["ci_low"] >= level:
            significant = r["branches"]
        prev = r
    best = max(curve, key=lambda r: r["survival"], default=None)
    return {"level": level, "first": first, "interpolated": interpolated, "significant": significant,
            "best_survival": best["survival"] if best else None, "best_branches": best["branches"] if best else None}


def real_time(curve: Sequence[dict[str, Any]], deadline_ms: float = DEADLINE_MS) -> dict[str, Any] | None:
    """The largest budget of a curve whose p99 decision time fits in ``deadline_ms``, or None."""
    fitting = [r for r in curve if r["decision_p99_ms"] is not None and r["decision_p99_ms"] <= deadline_ms]
    return max(fitting, key=lambda r: r["branches"]) if fitting else None


def report(rows: Sequence[dict[str, Any]], level: float = MICE_SURVIVAL, deadline_ms: float = DEADLINE_MS) -> dict[str, Any]:
    """The machine-readable summary: rows, and per (planner, variant) the crossing and real-time point."""
    per = []
    for (planner, variant), curve in curves(rows).items():
        rt = real_time(curve, deadline_ms)
        us = [r["us_per_branch"] for r in curve if r["us_per_branch"] is not None and (r["branches"] or 0) >= 100]
        per.append({"planner": planner, "variant": variant, "reach": branches_to_reach(curve, level),
                    "real_time": None if rt is None else {k: rt[k] for k in ("budget", "branches", "survival", "ci_low", "ci_high", "decision_p99_ms")},
                    "us_per_branch_median": float(np.median(us)) if us else None})
    return {"level": level, "deadline_ms": deadline_ms, "rows": list(rows), "curves": per}


def iter_progress_description(records: Sequence[dict[str, Any]]) -> str:
    """A short label of a finished chunk for the progress bar."""
    r = records[0]
    variant = f" {r['variant']}" if r.get("variant") else ""
    return f"{r['planner']}{variant} @ {r['budget']}"


def estimate(spec: SweepSpec, us_per_branch: dict[str, float], steps: float = 30.0, workers: int = 1) -> float:
    """A rough wall time in seconds: episodes × steps × branches × µs per branch, over ``workers``."""
    total = 0.0
    for planner, budget, _ in spec.points:
        per_branch = us_per_branch.get(planner, 50.0)
        branches = budget.branches if budget.branches is not None else (budget.ms or 0) * 1000 / per_branch
        total += spec.episodes * steps * branches * per_branch * 1e-6
    return total / max(1, workers)


def iter_records(paths: Iterable[str | Path]) -> Iterator[dict[str, Any]]:
    """Episode records of several results files (their points merge in a summary)."""
    for p in paths:
        yield from read_results(p)[2]
