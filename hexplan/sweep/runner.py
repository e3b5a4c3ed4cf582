"""Running a sweep: the units not yet in the results file, through an executor, appended as chunks finish."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hexplan.components import EpisodeTask, Executor
from hexplan.errors import HexplanError
from hexplan.sweep.results import (
    FORMAT_VERSION,
    ResultsWriter,
    arena_fingerprint,
    arena_fingerprints,
    record_key,
)
from hexplan.sweep.spec import (
    CONFIRM_STREAM,
    ChunkFn,
    SweepError,
    SweepFailed,
    SweepSpec,
    budget_label,
    make_chunks,
    plan,
    unit_key,
)


@dataclass(frozen=True)
class TaggedChunk:
    """The function an executor runs: ``fn(tasks)`` with each result tagged by its unit key and seed."""

    fn: ChunkFn
    seeds: str = ""  # the seed stream of the episodes: "" (tuning) or CONFIRM_STREAM, recorded on each

    def __call__(self, tasks: list[EpisodeTask]) -> list[dict[str, Any]]:
        results = self.fn(tasks)
        if len(results) != len(tasks):
            raise SweepFailed(f"the episode runner returned {len(results)} results for {len(tasks)} episodes")
        out = []
        for t, r in zip(tasks, results):
            # the unit key is the sweep's, whatever the runner names its own fields
            out.append({"record": "episode", **r, "planner": t.planner, "budget": budget_label(t.budget), "branches": t.budget.branches,
                        "ms": t.budget.ms, "variant": t.variant, "index": t.index, "point_seed": t.seed,
                        **({"seeds": self.seeds} if self.seeds else {})})
        return out


@dataclass
class SweepRun:
    """What :func:`run_sweep` did: units planned, skipped (already in the file) and run now."""

    planned: int
    skipped: int
    done: int = 0
    elapsed_s: float = 0.0
    episodes: list[dict[str, Any]] = field(default_factory=list)


def _check_resume(out: Path, header: dict[str, Any], runs: list[dict[str, Any]], spec: SweepSpec, fingerprints: list[str]) -> None:
    problems = []
    if header.get("version") != FORMAT_VERSION:
        problems.append(f"format version {header.get('version')} (this hexplan writes {FORMAT_VERSION})")
    if header.get("seed") != spec.seed:
        problems.append(f"seed {header.get('seed')} (now {spec.seed})")
    if header.get("arena_hash") not in fingerprints:
        problems.append(f"arena {header.get('arena')} with hash {header.get('arena_hash')} (now {spec.arena_path}, hash {fingerprints[0]})")
    if header.get("filter", "particle") != spec.filter:
        problems.append(f"--filter {header.get('filter')} (now {spec.filter})")
    if bool(header.get("common_seeds", False)) != spec.common_seeds:
        problems.append(f"--common-seeds {'on' if header.get('common_seeds') else 'off'} (now {'on' if spec.common_seeds else 'off'})")
    if header.get("seeds", "") != seeds_of(spec):
        problems.append(f"seeds {header.get('seeds') or 'tuning'} (now {seeds_of(spec) or 'tuning'}: "
                        "confirmation episodes go to a results file of their own)")
    if header.get("transport", "sim") != spec.transport:
        problems.append(f"--transport {header.get('transport', 'sim')} (now {spec.transport})")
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
    fingerprints = arena_fingerprints(spec.arena_path, spec.overrides)
    fingerprint = fingerprints[0]
    for v in spec.variants:
        if v.arena_overrides:
            arena_fingerprint(spec.arena_path, spec.overrides + v.arena_overrides)
    with ResultsWriter(out) as writer:
        # read under the lock: a second sweep on this file refuses before it reads or plans anything
        existing = writer.read()
        header = existing.header
        if header is not None:
            _check_resume(out, header, existing.runs, spec, fingerprints)
        writer.mend(existing)
        done_keys = {record_key(r) for r in existing.episodes}
        tasks = plan(spec)
        todo = [t for t in tasks if unit_key(t) not in done_keys]
        result = SweepRun(planned=len(tasks), skipped=len(tasks) - len(todo))
        if on_start:
            on_start(len(tasks), len(todo))
        from hexplan.reproduce import stamp  # the code and game these results come from

        t0 = time.perf_counter()
        if header is None:
            writer.write([{"record": "sweep", "version": FORMAT_VERSION, "arena": str(Path(spec.arena_path)), "arena_hash": fingerprint,
                           "seed": spec.seed, "overrides": [list(p) for p in spec.overrides], "filter": spec.filter,
                           "transport": spec.transport, "common_seeds": spec.common_seeds,
                           **({"seeds": seeds_of(spec)} if spec.confirm else {})}])
        writer.write([{"record": "run", "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "planners": list(spec.planners),
                       "budgets": [budget_label(b) for b in spec.budgets], "episodes": spec.episodes,
                       "variants": {v.name: [list(p) for p in v.overrides] for v in spec.variants}, "to_run": len(todo), **(run_info or {}),
                       "stamp": stamp(spec)}])
        if not todo:
            return result
        tagged = TaggedChunk(fn or run_chunk, seeds_of(spec))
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


def seeds_of(spec: SweepSpec) -> str:
    """The seed stream a sweep plays: "" (tuning, every sweep's default) or :data:`CONFIRM_STREAM`."""
    return CONFIRM_STREAM if spec.confirm else ""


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
