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


from hexplan.sweep.analysis import (
    DEADLINE_MS,
    MICE_SURVIVAL,
    branches_to_reach,
    curves,
    estimate,
    iter_progress_description,
    fits_deadline,
    is_real_time,
    paired_difference,
    record_transport,
    report,
    summarize,
    wilson,
)
from hexplan.sweep.results import (
    FORMAT_VERSION,
    MAX_RESULTS_BYTES,
    Results,
    ResultsLocked,
    ResultsWriter,
    arena_fingerprint,
    iter_records,
    parse_results,
    read_results,
    record_key,
)
from hexplan.sweep.runner import (
    SweepRun,
    TaggedChunk,
    make_executor,
    run_chunk,
    run_sweep,
    seeds_of,
)
from hexplan.sweep.spec import (
    CONFIRM_STREAM,
    ChunkFn,
    SweepError,
    SweepFailed,
    SweepSpec,
    UnitKey,
    Variant,
    budget_label,
    chunk_size_for,
    episode_seed,
    make_chunks,
    parse_budgets,
    parse_sets,
    parse_variant,
    sweep_spec,
    plan,
    point_seed,
    unit_key,
)

__all__ = [
    "CONFIRM_STREAM", "DEADLINE_MS", "FORMAT_VERSION", "MAX_RESULTS_BYTES", "MICE_SURVIVAL", "ChunkFn", "Results", "ResultsLocked", "ResultsWriter", "SweepError", "SweepFailed", "SweepRun",
    "SweepSpec", "TaggedChunk", "UnitKey", "Variant", "arena_fingerprint", "branches_to_reach", "budget_label",
    "chunk_size_for", "curves", "episode_seed", "estimate", "iter_progress_description", "iter_records", "make_chunks",
    "make_executor", "parse_budgets", "parse_results", "parse_sets", "parse_variant", "plan", "sweep_spec", "point_seed", "read_results", "fits_deadline", "is_real_time", "paired_difference", "record_transport",
    "record_key", "report", "run_chunk", "run_sweep", "seeds_of", "summarize", "unit_key", "wilson",
]
