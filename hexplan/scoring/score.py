"""How well a planner explains a recorded trajectory, decision by decision.

For every prey step of a :class:`hexplan.fitting.Track`, the planner is asked what it would have done
given what the prey had seen, and the move actually taken is scored under the answer:

1. **The belief.** The prey's observations are replayed through a belief filter built as ``hexplan run``
   builds it (:class:`hexplan.agent.Session`: the planners' side of the arena's ``model:``, the budget on
   the problem): ``reset`` at the first step, ``update`` at every later one. An observation is the
   prey's cell and the predator's cell when the track says the prey saw it, else -1: the scorer knows no
   more than the prey did. The filter's stream is seeded from ``(seed, track)`` alone, so every planner
   scored with the same seed and filter plans on the same beliefs (common random numbers).
2. **The planner's distribution.** At step ``t`` the planner decides ``repeats`` times (K) on the same
   belief, repetition ``k`` with its own Generator seeded from ``(seed, track, t, k)``. Before each
   decision the planner is ``reset`` with that Generator, so nothing of one repetition's search (a tree
   kept for ``reuse``, a ``commit``\\ ted option, the count of steps waited that ``patience`` bounds)
   leaks into the next. The price: what a planner carries from one decision to the next *within* an
   episode is not scored; a planner is scored as if each step were the first it decided in that belief
   (its ``patience`` never forces a move here, its ``deadline`` rule, which reads only the step, does).
3. **Smoothing.** The counts ``n_m`` over the legal moves (stay, then the free neighbours; ``M`` of them)
   become ``p_m = (n_m + alpha) / (K + alpha M)`` (add-alpha): no move has probability 0, so a move the
   planner never chose costs ``log(alpha / (K + alpha M))`` instead of minus infinity. ``alpha`` is fixed
   before looking at the data (default :data:`ALPHA`), the same for every planner; it is a lapse rate of
   ``alpha M / (K + alpha M)`` (3.4% at K = 20 with 7 moves), and a deterministic planner that always
   chooses the move taken scores ``(K + alpha) / (K + alpha M)`` per step (0.97 at K = 20).
4. **The score.** The log-likelihood of the move taken, per step, per track and in total; per scored step
   with a bootstrap interval over tracks (episodes resampled with replacement, the statistic the pooled
   log-likelihood per step of the resample). Several planners on the same tracks share the resamples, so
   their differences get paired intervals (:func:`compare`).

A step whose next cell is not a legal move (a timed track sampled too coarsely, a jump in tracking) is
not scored and is counted (``skipped``); the belief still sees it. The last cell of a track has no move
after it. Everything is reproducible from ``seed``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from hexplan.components import NO_CELL, Budget, Observation
from hexplan.errors import InputError

#: Default pseudo-count of add-alpha smoothing per legal move (see the module docstring, point 3).
ALPHA = 0.1

#: Default decisions per step (K).
REPEATS = 20

#: Default bootstrap resamples of the tracks.
BOOTSTRAP = 1000

#: The most legal moves of a cell: stay and six neighbours.
MAX_MOVES = 7

# spawn keys of the streams, kept apart by their first element
_FILTER, _DECISION, _BOOTSTRAP = 0, 1, 2


@dataclass(frozen=True)
class TrackScore:
    """One track under one planner: arrays over its scored steps.

    ``step``: the track's step index; ``cell``: the prey's cell there; ``moved``: the cell it moved to;
    ``moves``: the legal moves (``(steps, 7)``, stay first, padded with -1); ``counts``: the planner's
    choices among them out of ``repeats``; ``p``: the smoothed probability of ``moved``; ``mode``: the
    planner's most chosen move (ties: the first in ``moves`` order). ``skipped``: steps not scored
    (their next cell not a legal move).
    """

    source: str
    outcome: str
    step: np.ndarray
    cell: np.ndarray
    moved: np.ndarray
    moves: np.ndarray
    counts: np.ndarray
    p: np.ndarray
    mode: np.ndarray
    skipped: int = 0

    @property
    def loglik(self) -> float:
        return float(np.log(self.p).sum())

    @property
    def scored(self) -> int:
        return int(self.p.shape[0])

    def departures(self) -> np.ndarray:
        """Indices (into the scored steps) where the move taken is not the planner's most likely move."""
        return np.flatnonzero(self.moved != self.mode)

    def to_dict(self) -> dict[str, Any]:
        return {"source": self.source, "outcome": self.outcome, "scored": self.scored, "skipped": self.skipped,
                "loglik": round(self.loglik, 6),
                "steps": {"step": self.step.tolist(), "cell": self.cell.tolist(), "moved": self.moved.tolist(),
                          "mode": self.mode.tolist(), "p": [round(float(x), 6) for x in self.p],
                          "moves": [[int(c) for c in row if c >= 0] for row in self.moves],
                          "counts": [[int(n) for n, c in zip(nrow, crow) if c >= 0] for nrow, crow in zip(self.counts, self.moves)]}}


@dataclass
class ScoreResult:
    """A planner at a budget scored on tracks (see the module docstring)."""

    planner: str
    budget: Budget
    filter: str
    repeats: int
    alpha: float
    seed: int
    tracks: list[TrackScore]
    cpu_s: float            # CPU seconds of the scoring (filter and decisions), compilation excluded
    bootstrap: int = BOOTSTRAP
    confidence: float = 0.95
    interval: tuple[float, float] = (float("nan"), float("nan"))
    notes: list[str] = field(default_factory=list)

    @property
    def label(self) -> str:
        return f"{self.planner}@{budget_label(self.budget)}"

    @property
    def steps(self) -> int:
        return int(sum(t.scored for t in self.tracks))

    @property
    def loglik(self) -> float:
        return float(sum(t.loglik for t in self.tracks))

    @property
    def per_step(self) -> float:
        return self.loglik / self.steps if self.steps else float("nan")

    @property
    def skipped(self) -> int:
        return int(sum(t.skipped for t in self.tracks))

    def to_dict(self, steps: bool = True) -> dict[str, Any]:
        """JSON-able; ``steps=False`` leaves out the per-step arrays."""
        out = {"planner": self.planner, "budget": {"branches": self.budget.branches, "ms": self.budget.ms},
               "label": self.label, "filter": self.filter, "repeats": self.repeats, "alpha": self.alpha, "seed": self.seed,
               "tracks": len(self.tracks), "steps": self.steps, "skipped": self.skipped, "loglik": round(self.loglik, 6),
               "loglik_per_step": round(self.per_step, 6), "interval": [round(x, 6) for x in self.interval],
               "confidence": self.confidence, "bootstrap": self.bootstrap, "cpu_s": round(self.cpu_s, 3),
               "cpu_s_per_step": round(self.cpu_s / self.steps, 6) if self.steps else None, "notes": list(self.notes)}
        if steps:
            out["per_track"] = [t.to_dict() for t in self.tracks]
        else:
            out["per_track"] = [{k: v for k, v in t.to_dict().items() if k != "steps"} for t in self.tracks]
        return out


def check_alpha(alpha: float, flag: str = "alpha") -> None:
    """Refuse a smoothing pseudo-count that is not a finite number > 0 (:class:`InputError`)."""
    import math

    if not (isinstance(alpha, (int, float)) and math.isfinite(alpha) and alpha > 0):
        raise InputError(f"{flag} must be a finite number > 0 (no move may have probability 0), got {alpha}")


def budget_label(budget: Budget) -> str:
    parts = []
    if budget.branches is not None:
        parts.append(str(budget.branches))
    if budget.ms is not None:
        parts.append(f"{budget.ms:g}ms")
    return "+".join(parts)


def observations(track: Any) -> list[Observation]:
    """What the prey saw at each step of ``track``: its cell, and the predator's when seen (else -1)."""
    seen = track.observed(full=False)
    return [Observation(step=t, prey=int(track.prey[t]), predator=int(seen[t]) if seen[t] >= 0 else NO_CELL)
            for t in range(len(track))]


def legal_moves(world: Any, cell: int) -> np.ndarray:
    """Stay, then the free neighbours of ``cell`` (in the world's neighbour order)."""
    nb = np.asarray(world.neighbours[cell])
    return np.concatenate(([cell], nb[nb >= 0])).astype(np.int32)


def decision_rng(seed: int, track: int, step: int, k: int) -> np.random.Generator:
    """The Generator of repetition ``k`` of the decision at ``step`` of track ``track``."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(_DECISION, int(track), int(step), int(k))))


def filter_rng(seed: int, track: int) -> np.random.Generator:
    """The belief filter's Generator for track ``track`` (the same for every planner scored)."""
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(_FILTER, int(track))))


def score_tracks(arena: Any, tracks: Sequence[Any], planner: str, budget: Budget | int, *, repeats: int = REPEATS,
                 alpha: float = ALPHA, seed: int = 0, filter: str = "particle", bootstrap: int = BOOTSTRAP,
                 confidence: float = 0.95, on_step: Callable[[int, int], None] | None = None) -> ScoreResult:
    """Score ``tracks`` (of ``arena``, an :class:`hexplan.Arena`) under ``planner`` at ``budget``.

    Parameters
    ----------
    repeats : decisions per step (K), each on its own stream (see the module docstring).
    alpha : add-alpha pseudo-count per legal move (> 0).
    seed : every stream (filter, decisions, bootstrap) derives from it and the track's index.
    filter : the belief filter's name, as ``hexplan run --filter``.
    on_step : progress callback ``(track index, step)``.

    Returns
    -------
    ScoreResult
        Per track and in total; ``interval`` the bootstrap interval of the log-likelihood per scored step.
    """
    from hexplan.agent import Session

    if not isinstance(budget, Budget):
        budget = Budget(branches=int(budget))
    if repeats < 1:
        raise InputError(f"repeats must be at least 1, got {repeats}")
    check_alpha(alpha)
    session = Session(arena, planner, budget, filter=filter, transport="sim")
    try:
        session.warm_up()  # compiling is not scoring
        problem, brain, belief = session.problem, session.planner, session.belief
        world = problem.world
        t0 = time.process_time()
        scores = []
        for i, track in enumerate(tracks):
            scores.append(_score_track(i, track, world, brain, belief, budget, repeats, alpha, seed, on_step))
        cpu = time.process_time() - t0
    finally:
        session.close()
    result = ScoreResult(planner, budget, filter, int(repeats), float(alpha), int(seed), scores, cpu, int(bootstrap), float(confidence))
    result.interval = _interval(bootstrap_per_step([result], bootstrap, seed)[0], confidence)
    if result.skipped:
        result.notes.append(f"{result.skipped} steps not scored: the next cell is not a legal move (stay or a free neighbour)")
    return result


def _score_track(index: int, track: Any, world: Any, planner: Any, belief: Any, budget: Budget, repeats: int,
                 alpha: float, seed: int, on_step: Callable[[int, int], None] | None) -> TrackScore:
    obs = observations(track)
    brng = filter_rng(seed, index)
    n = len(obs) - 1
    step = np.empty(n, np.int32)
    cell = np.empty(n, np.int32)
    moved = np.empty(n, np.int32)
    moves = np.full((n, MAX_MOVES), -1, np.int32)
    counts = np.zeros((n, MAX_MOVES), np.int32)
    keep = np.zeros(n, bool)
    belief.reset(obs[0], brng)
    for t in range(n):
        if t > 0:
            belief.update(obs[t], brng)
        here, there = obs[t].prey, int(track.prey[t + 1])
        legal = legal_moves(world, here)
        step[t], cell[t], moved[t] = t, here, there
        moves[t, : len(legal)] = legal
        if there not in legal:
            continue
        keep[t] = True
        for k in range(repeats):
            rng = decision_rng(seed, index, t, k)
            planner.reset(rng)
            choice = int(planner.decide(obs[t], belief, budget, rng).cell)
            hit = np.flatnonzero(legal == choice)
            if not hit.size:  # a planner bug: the simulator refuses it as well
                from hexplan.simulation import InvalidMove

                raise InvalidMove(f"{track.source}: step {t}: the planner chose cell {choice}, not a legal move from {here}")
            counts[t, hit[0]] += 1
        if on_step is not None:
            on_step(index, t)
    m = (moves >= 0).sum(axis=1)
    taken = np.argmax(moves == moved[:, None], axis=1)
    p = (counts[np.arange(n), taken] + alpha) / (repeats + alpha * m)
    # the most chosen move; among ties the first in moves order (stay first), so it is reproducible
    mode = moves[np.arange(n), np.argmax(np.where(moves >= 0, counts, -1), axis=1)]
    return TrackScore(track.source, getattr(track, "outcome", ""), step[keep], cell[keep], moved[keep], moves[keep],
                      counts[keep], p[keep], mode[keep], int((~keep).sum()))


def bootstrap_per_step(results: Sequence[ScoreResult], bootstrap: int, seed: int) -> np.ndarray:
    """``(len(results), bootstrap)``: the log-likelihood per scored step of each result on the same
    resamples of the tracks (with replacement; all results must score the same tracks)."""
    n = len(results[0].tracks)
    if any(len(r.tracks) != n for r in results):
        raise ValueError("the results score different tracks")
    ll = np.array([[t.loglik for t in r.tracks] for r in results])
    steps = np.array([[t.scored for t in r.tracks] for r in results], dtype=np.float64)
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(_BOOTSTRAP,)))
    out = np.empty((len(results), max(int(bootstrap), 0)))
    for b in range(out.shape[1]):
        pick = rng.integers(0, n, n)
        s = steps[:, pick].sum(axis=1)
        out[:, b] = np.where(s > 0, ll[:, pick].sum(axis=1) / np.maximum(s, 1), np.nan)
    return out


def _interval(samples: np.ndarray, confidence: float) -> tuple[float, float]:
    samples = samples[np.isfinite(samples)]
    if not samples.size:
        return (float("nan"), float("nan"))
    q = (1 - confidence) / 2
    return (float(np.quantile(samples, q)), float(np.quantile(samples, 1 - q)))


def compare(results: Sequence[ScoreResult]) -> list[dict[str, Any]]:
    """Rows of a comparison table of planners scored on the same tracks, best first.

    Each row: the label, steps, total and per-step log-likelihood with its interval, and the difference
    per step from the best row with a paired bootstrap interval (the same resamples for every row).
    No parameter is fitted to the tracks (``alpha``, ``repeats`` and the budgets are chosen beforehand),
    so the rows are compared by likelihood directly: a BIC would subtract the same penalty from every row.
    """
    if not results:
        return []
    r0 = results[0]
    samples = bootstrap_per_step(results, r0.bootstrap, r0.seed)
    order = sorted(range(len(results)), key=lambda i: -results[i].per_step)
    best = order[0]
    rows = []
    for i in order:
        r = results[i]
        diff = samples[i] - samples[best]
        rows.append({"label": r.label, "planner": r.planner, "budget": budget_label(r.budget), "tracks": len(r.tracks),
                     "steps": r.steps, "loglik": r.loglik, "per_step": r.per_step, "interval": list(r.interval),
                     "vs_best": r.per_step - results[best].per_step,
                     "vs_best_interval": list(_interval(diff, r.confidence)) if i != best else [0.0, 0.0],
                     "cpu_s_per_step": r.cpu_s / r.steps if r.steps else None})
    return rows


def markdown_table(rows: Sequence[dict[str, Any]], confidence: float = 0.95) -> str:
    """The comparison as a Markdown table."""
    pct = f"{int(round(confidence * 100))}%"
    lines = [f"| planner | budget | tracks | steps | log-lik | per step [{pct}] | vs best [{pct}, paired] | CPU s/step |",
             "|---|---:|---:|---:|---:|---|---|---:|"]
    for r in rows:
        lo, hi = r["interval"]
        dlo, dhi = r["vs_best_interval"]
        cpu = "" if r["cpu_s_per_step"] is None else f"{r['cpu_s_per_step']:.4f}"
        lines.append(f"| {r['planner']} | {r['budget']} | {r['tracks']} | {r['steps']} | {r['loglik']:.1f} | "
                     f"{r['per_step']:.3f} [{lo:.3f}, {hi:.3f}] | {r['vs_best']:+.3f} [{dlo:+.3f}, {dhi:+.3f}] | {cpu} |")
    return "\n".join(lines)


def logged_arena(path: str) -> tuple[str, list[tuple[str, Any]]]:
    """The arena file and ``--set`` overrides that the run header of hexplan log ``path`` names.

    For scoring a log without ``--arena``; raises :class:`InputError` when ``path`` is not such a log
    or its arena file is gone.
    """
    import json
    import os

    from hexplan.fitting.tracks import MAX_TRACK_BYTES
    from hexplan.io import read_regular_file

    head = read_regular_file(path, MAX_TRACK_BYTES, "track file").split(b"\n", 1)[0]
    try:
        record = json.loads(head)
    except (json.JSONDecodeError, UnicodeDecodeError):
        record = None
    if not isinstance(record, dict) or record.get("type") != "run" or not isinstance(record.get("arena"), dict):
        raise InputError(f"{path}:1: not a hexplan log with a run header: give the arena with --arena")
    source = record["arena"].get("source")
    if not isinstance(source, str) or not os.path.isfile(source):
        raise InputError(f"{path}:1: the log's arena file {source!r} is not there: give the arena with --arena")
    pairs = record.get("overrides") or []
    if not isinstance(pairs, list) or not all(isinstance(p, list) and len(p) == 2 and isinstance(p[0], str) for p in pairs):
        raise InputError(f"{path}:1: the run header's overrides are not [key, value] pairs")
    return source, [(k, v) for k, v in pairs]
