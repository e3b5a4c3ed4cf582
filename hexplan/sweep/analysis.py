"""The summary of a sweep: survival with Wilson intervals per point, curves, crossings, and survival in real time.

Two kinds of point: *lockstep* ones (transport ``sim``: the world waits for every decision), which make
the curves of survival and decision time against branches, and *real-time* ones (any other transport:
``sim-realtime``, a rig over Zenoh, the habitat), played on a clock where a late decision costs a move.
Only the latter say what survives in real time (the paper's Fig. 4); from lockstep points alone the
summary can only say which budget *would* fit the deadline (:func:`fits_deadline`).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from hexplan.paper import DEADLINE_MS, MICE_SURVIVAL  # noqa: F401  (re-exported by hexplan.sweep)
from hexplan.sweep.spec import SweepSpec


def wilson(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a proportion (:func:`hexplan.stats.wilson_interval`); ``(0, 1)`` when ``n`` is 0."""
    from hexplan.stats import wilson_interval

    return wilson_interval(successes, n, confidence)


def _decision_times(record: dict[str, Any]) -> list[float]:
    times = record.get("decision_ms")
    return [float(t) for t in times] if isinstance(times, list) else []


#: The transport whose world waits for the planner; every other one runs on a clock.
LOCKSTEP_TRANSPORTS = ("sim",)


def record_transport(record: dict[str, Any]) -> str:
    """The transport an episode record was played with (records older than the field: ``sim``)."""
    return str(record.get("transport") or "sim")


def _fault(record: dict[str, Any], name: str) -> int:
    faults = record.get("faults")
    count = faults.get(name, 0) if isinstance(faults, dict) else 0
    return int(count) if isinstance(count, (int, float)) else 0


def _branches_used(record: dict[str, Any]) -> float | None:
    mean, decisions = record.get("branches_mean"), record.get("decisions")
    if isinstance(mean, (int, float)) and isinstance(decisions, int):
        return float(mean) * decisions
    return None


def summarize(episodes: Iterable[dict[str, Any]], planners: Sequence[str] | None = None) -> list[dict[str, Any]]:
    """One row per (planner, variant, budget): survival with its Wilson interval, outcomes, decision times.

    Survival counts ``goal`` outcomes only (timeouts and interruptions are failures). ``decision_p50_ms``
    and ``decision_p99_ms`` are over all decisions of the point; ``us_per_branch`` is total decision time
    over total branches where the runner reports branches used, else the budget. A point played on a
    clock (``transport`` other than ``sim``) also counts its ``late`` decisions (those that came after
    their deadline, every clocked transport's ``late_decisions``) and ``late_share`` of all decisions.
    """
    groups: dict[tuple[str, str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in episodes:
        groups[(r["planner"], r.get("variant", ""), str(r["budget"]), record_transport(r))].append(r)
    rows = []
    for (planner, variant, budget, transport), recs in groups.items():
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
        late = sum(_fault(r, "late_decisions") for r in recs)
        rows.append({
            "planner": planner, "variant": variant, "budget": budget, "branches": branches, "ms": recs[0].get("ms"), "transport": transport,
            "episodes": n, "goal": goal, "capture": outcomes.get("capture", 0), "timeout": outcomes.get("timeout", 0),
            "other": n - goal - outcomes.get("capture", 0) - outcomes.get("timeout", 0),
            "survival": goal / n, "ci_low": lo, "ci_high": hi,
            "steps_mean": float(np.mean([r.get("steps", 0) for r in recs])),
            "decisions": int(times.size),
            "decision_p50_ms": float(np.percentile(times, 50)) if times.size else None,
            "decision_p99_ms": float(np.percentile(times, 99)) if times.size else None,
            "decision_mean_ms": float(times.mean()) if times.size else None,
            "us_per_branch": float(times.sum() * 1000.0 / total_branches) if times.size and total_branches else None,
            "late": late, "late_share": late / times.size if times.size else 0.0,
        })
    order = {p: i for i, p in enumerate(planners or [])}
    rows.sort(key=lambda r: (order.get(r["planner"], len(order)), r["planner"], r["variant"],
                             r["branches"] if r["branches"] is not None else math.inf, r["ms"] or 0.0, r["transport"]))
    return rows


def is_real_time(row: dict[str, Any]) -> bool:
    """Whether a summary row was played on a clock (not in lockstep)."""
    return row.get("transport", "sim") not in LOCKSTEP_TRANSPORTS


def paired_difference(before: Iterable[dict[str, Any]], after: Iterable[dict[str, Any]], confidence: float = 0.95) -> dict[str, Any] | None:
    """Survival of ``after`` minus ``before`` over the episodes both played with the same seed.

    With common random numbers (``hexplan sweep --common-seeds``) two variants' episode ``i`` start
    from the same seed, so their outcomes are compared episode by episode
    (:func:`hexplan.stats.paired_proportions`): ``difference``, its interval ``low``, ``high``
    (Newcombe's method 10 for paired proportions), ``p`` (McNemar's exact two-sided test on the
    episodes only one of the two survived), ``only_before``, ``only_after`` and ``pairs``. None when
    no episode pairs up.
    """
    from hexplan.stats import paired_proportions

    first = {(r.get("index"), r.get("seed")): r.get("outcome") == "goal" for r in before}
    pairs = [(first[key], r.get("outcome") == "goal") for r in after if (key := (r.get("index"), r.get("seed"))) in first]
    if not pairs:
        return None
    got = paired_proportions([a for a, _ in pairs], [b for _, b in pairs], confidence)
    return {"difference": got["difference"], "low": got["low"], "high": got["high"], "pairs": got["pairs"], "p": got["p"],
            "only_before": got["only_first"], "only_after": got["only_second"]}


def curves(rows: Sequence[dict[str, Any]]) -> dict[tuple[str, str], list[dict[str, Any]]]:
    """Lockstep rows with a branch budget and no time cap, grouped by (planner, variant), branches ascending."""
    out: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        if r["branches"] is not None and r["ms"] is None and not is_real_time(r):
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


def fits_deadline(curve: Sequence[dict[str, Any]], deadline_ms: float = DEADLINE_MS) -> dict[str, Any] | None:
    """The largest budget of a lockstep curve whose p99 decision time fits in ``deadline_ms``, or None.

    An estimate of what could run in real time, not a real-time result: the episodes were played with
    a world that waited (see :func:`is_real_time` for the points that were not).
    """
    fitting = [r for r in curve if r["decision_p99_ms"] is not None and r["decision_p99_ms"] <= deadline_ms]
    return max(fitting, key=lambda r: r["branches"]) if fitting else None


def report(rows: Sequence[dict[str, Any]], level: float = MICE_SURVIVAL, deadline_ms: float = DEADLINE_MS) -> dict[str, Any]:
    """The machine-readable summary: rows; per lockstep (planner, variant) the crossing and the budget
    that fits the deadline (``fits_deadline``); and ``real_time``, the rows played on a clock."""
    per = []
    for (planner, variant), curve in curves(rows).items():
        fit = fits_deadline(curve, deadline_ms)
        us = [r["us_per_branch"] for r in curve if r["us_per_branch"] is not None and (r["branches"] or 0) >= 100]
        per.append({"planner": planner, "variant": variant, "reach": branches_to_reach(curve, level),
                    "fits_deadline": None if fit is None else {k: fit[k] for k in ("budget", "branches", "survival", "ci_low", "ci_high", "decision_p99_ms")},
                    "us_per_branch_median": float(np.median(us)) if us else None})
    return {"level": level, "deadline_ms": deadline_ms, "rows": list(rows), "curves": per,
            "real_time": [r for r in rows if is_real_time(r)]}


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
