"""Fitting the predator's parameters to recorded tracks: maximum likelihood on a grid, bootstrap intervals.

:func:`fit_predator` scores grids of the predator's rules with :class:`~hexplan.fitting.likelihood.TrackLikelihood`
in two stages:

1. **the rules** (``destinations`` and ``targeting``, each of its values): every pair on a coarse grid
   of one speed and the randomness; the pair with the highest likelihood is kept, and the likelihood
   ratio to the runner-up is reported;
2. **the rates**, under that pair: a product grid of exploration speed, pursuit speed and randomness
   around the first stage's best.

The estimate is the grid point of highest summed log-likelihood; its interval, for each parameter,
the 2.5 and 97.5 percentiles of that argmax over episodes resampled with replacement (a bootstrap over
episodes, which keeps each episode's own dependence intact). Resolution is the grid's: report it.
Keys the fit does not touch (the plugin, candidates, spawn, ``randomness_per``, ``own_cell``) are the
arena's.
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from hexplan.arena.model import Arena, PredatorRule
from hexplan.fitting.likelihood import TrackLikelihood
from hexplan.fitting.tracks import Track

#: The first stage's grid: one speed for both behaviours, and the randomness.
COARSE_SPEEDS = (0.2, 0.4, 0.6, 0.8, 1.0, 1.25, 1.5, 2.0)
COARSE_RANDOMNESS = (0.0, 0.1, 0.3)
#: The second stage: offsets around the first stage's speed, and the randomness values.
FINE_SPEED_OFFSETS = (-0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3)
FINE_RANDOMNESS = (0.0, 0.025, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4)


@dataclass(frozen=True)
class Estimate:
    """One parameter: the estimate and its bootstrap interval (``low``, ``high``), on a grid of ``step``."""

    value: Any
    low: Any
    high: Any
    grid: tuple[Any, ...]


@dataclass
class FitResult:
    """What :func:`fit_predator` found. ``estimates`` by key (``exploration_speed``, ``pursuit_speed``,
    ``randomness``, ``destinations``, ``targeting``); ``rules`` the first stage's log-likelihood of each
    rule pair; ``loglik`` the best point's summed log-likelihood."""

    estimates: dict[str, Estimate]
    rules: dict[str, float]
    loglik: float
    episodes: int
    transitions: int
    unexplained: int
    full: bool
    particles: int
    bootstrap: int
    seconds: float
    base: PredatorRule
    confidence: float = 0.95
    notes: list[str] = field(default_factory=list)

    def predator(self) -> PredatorRule:
        """The fitted predator: the arena's rule with every fitted key set."""
        e = self.estimates
        return dataclasses.replace(self.base, speed=float(e["exploration_speed"].value),
                                   exploration_speed=float(e["exploration_speed"].value),
                                   pursuit_speed=float(e["pursuit_speed"].value),
                                   randomness=float(e["randomness"].value),
                                   destinations=e["destinations"].value, targeting=e["targeting"].value)

    def to_dict(self) -> dict[str, Any]:
        return {
            "estimates": {k: {"value": v.value, "interval": [v.low, v.high], "grid": list(v.grid)} for k, v in self.estimates.items()},
            "rules_loglik": self.rules, "loglik": self.loglik, "episodes": self.episodes,
            "transitions": self.transitions, "unexplained": self.unexplained, "full_track": self.full,
            "particles": self.particles, "bootstrap": self.bootstrap, "confidence": self.confidence,
            "seconds": round(self.seconds, 2), "notes": self.notes, "model": {"predator": self.model_keys()},
        }

    def model_keys(self) -> dict[str, Any]:
        p = self.predator()
        return {"destinations": p.destinations, "targeting": p.targeting, "speed": p.speed,
                "exploration_speed": p.exploration_speed, "pursuit_speed": p.pursuit_speed, "randomness": p.randomness}

    def to_yaml(self, sources: Sequence[str] = ()) -> str:
        """A ``model:`` block for an arena file or ``--set``-free use (``extends`` it, or paste it)."""
        lines = [f"# fitted by hexplan fit predator from {self.episodes} episodes ({self.transitions} transitions, "
                 f"{'full tracks' if self.full else 'what the prey saw'}); {int(self.confidence * 100)}% bootstrap "
                 f"intervals over episodes ({self.bootstrap} resamples)"]
        for s in sources[:20]:
            lines.append(f"# from {s}")
        lines += ["model:", "  predator:"]
        for k, v in self.model_keys().items():
            e = self.estimates.get(k) or (self.estimates["exploration_speed"] if k == "speed" else None)
            note = f"  # [{e.low}, {e.high}]" if e is not None and not isinstance(e.value, str) else ""
            lines.append(f"    {k}: {v}{note}")
        return "\n".join(lines) + "\n"


def _variant(arena: Arena, rule: PredatorRule) -> Arena:
    return dataclasses.replace(arena, predator=rule, model=None)


def _scores(arena: Arena, likelihood: TrackLikelihood, rules: list[PredatorRule],
            on_point: Callable[[], None] | None) -> tuple[np.ndarray, np.ndarray]:
    """``(len(rules), tracks)`` log-likelihoods, and each rule's transitions no particle explained."""
    from hexplan.assemble import make_component

    out = np.zeros((len(rules), len(likelihood.tracks)))
    unexplained = np.zeros(len(rules), dtype=np.int64)
    for i, rule in enumerate(rules):
        variant = _variant(arena, rule)
        model = make_component("predator", rule.plugin, variant, variant)
        out[i], unexplained[i] = likelihood.per_track(model)
        if on_point is not None:
            on_point()
    return out, unexplained


def fit_predator(arena: Arena, problem: Any, tracks: Sequence[Track], *, full: bool = True, particles: int = 256,
                 bootstrap: int = 200, seed: int = 0, confidence: float = 0.95,
                 coarse_speeds: Sequence[float] = COARSE_SPEEDS, coarse_randomness: Sequence[float] = COARSE_RANDOMNESS,
                 fine_offsets: Sequence[float] = FINE_SPEED_OFFSETS, fine_randomness: Sequence[float] = FINE_RANDOMNESS,
                 destinations: Sequence[str] = ("hidden", "visible"), targeting: Sequence[str] = ("step", "turn"),
                 on_point: Callable[[int, int], None] | None = None) -> FitResult:
    """Fit the world's predator of ``arena`` (its plugin and fixed keys) to ``tracks``; see the module doc.

    ``problem``: the arena's world-side problem (:func:`hexplan.assemble.make_problem` with
    ``side="world"``). ``on_point(done, total)`` reports progress.
    """
    t0 = time.perf_counter()
    base = arena.predator
    likelihood = TrackLikelihood(problem, tracks, full=full, particles=particles, seed=seed)
    pairs = list(itertools.product(destinations, targeting))
    coarse = [(d, g, s, r) for d, g in pairs for s in coarse_speeds for r in coarse_randomness]
    # the second stage's size is only known after the first (speeds must stay > 0): its largest here
    total = [len(coarse) + len(fine_offsets) ** 2 * len(fine_randomness)]
    done = [0]

    def tick() -> None:
        done[0] += 1
        if on_point is not None:
            on_point(done[0], total[0])

    rules = [dataclasses.replace(base, destinations=d, targeting=g, speed=s, exploration_speed=s, pursuit_speed=s, randomness=r)
             for d, g, s, r in coarse]
    first = _scores(arena, likelihood, rules, tick)[0].sum(axis=1)
    by_pair = {f"{d}/{g}": float(max(first[i] for i, c in enumerate(coarse) if c[:2] == (d, g))) for d, g in pairs}
    best = coarse[int(np.argmax(first))]
    d_best, g_best, s_best, _ = best

    speeds = sorted({round(s_best + o, 3) for o in fine_offsets if s_best + o > 0})
    points = list(itertools.product(speeds, speeds, fine_randomness))
    total[0] = len(coarse) + len(points)
    rules = [dataclasses.replace(base, destinations=d_best, targeting=g_best, speed=e, exploration_speed=e, pursuit_speed=p,
                                 randomness=r) for e, p, r in points]
    scores, unexplained = _scores(arena, likelihood, rules, tick)
    summed = scores.sum(axis=1)
    i_best = int(np.argmax(summed))

    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    n = scores.shape[1]
    picks = np.empty((bootstrap, 3))
    for b in range(bootstrap):
        idx = rng.integers(0, n, n)
        picks[b] = points[int(np.argmax(scores[:, idx].sum(axis=1)))]
    alpha = (1 - confidence) / 2
    lo, hi = np.quantile(picks, [alpha, 1 - alpha], axis=0, method="inverted_cdf") if bootstrap else (points[i_best],) * 2
    e, p, r = points[i_best]
    estimates = {
        "exploration_speed": Estimate(e, float(lo[0]), float(hi[0]), tuple(speeds)),
        "pursuit_speed": Estimate(p, float(lo[1]), float(hi[1]), tuple(speeds)),
        "randomness": Estimate(r, float(lo[2]), float(hi[2]), tuple(fine_randomness)),
        "destinations": Estimate(d_best, d_best, d_best, tuple(destinations)),
        "targeting": Estimate(g_best, g_best, g_best, tuple(targeting)),
    }
    notes = []
    edges = [k for k, v in estimates.items() if not isinstance(v.value, str) and v.value in (v.grid[0], v.grid[-1]) and
             not (k == "randomness" and v.value == 0.0)]
    if edges:
        notes.append(f"at the edge of its grid: {', '.join(edges)} (widen the grid: --speeds)")
    ranked = sorted(by_pair.items(), key=lambda kv: -kv[1])
    if len(ranked) > 1:
        notes.append(f"rules {ranked[0][0]} over {ranked[1][0]} by {ranked[0][1] - ranked[1][1]:.1f} log-likelihood units")
    return FitResult(estimates, by_pair, float(summed[i_best]), len(tracks), likelihood.transitions,
                     int(unexplained[i_best]), full, particles, bootstrap, time.perf_counter() - t0, base, confidence, notes)
