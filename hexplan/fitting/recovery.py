"""Does the fit recover what played? Tracks generated with known parameters, fitted back, many times.

:func:`recovery` plays ``episodes`` lockstep episodes of a planner on an arena whose predator is known,
fits them with :func:`~hexplan.fitting.fit_predator`, and repeats on disjoint seeds; :func:`summarise`
gives, per parameter, the mean estimate and its bias, the share of intervals that cover the truth
(about 0.95 for a 95% interval when the fit is right), and how often the destination rule and the
targeting were identified. Everything is a function of its seeds.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from hexplan.agent import run_episodes
from hexplan.arena import load_arena
from hexplan.assemble import make_problem
from hexplan.fitting.fit import fit_predator
from hexplan.fitting.tracks import TrackWorld, read_tracks

#: The recovery's grid: coarser than the command's default, so that repeated fits stay affordable.
GRID = {"coarse_speeds": (0.2, 0.4, 0.8, 1.2), "coarse_randomness": (0.0, 0.1, 0.3),
        "fine_offsets": (-0.2, -0.1, 0.0, 0.1, 0.2), "fine_randomness": (0.0, 0.05, 0.1, 0.15, 0.2, 0.3)}

CONTINUOUS = ("exploration_speed", "pursuit_speed", "randomness")
DISCRETE = ("destinations", "targeting")


@dataclass(frozen=True)
class Repetition:
    """One fit of one generated data set: the estimates and intervals, and the truth."""

    episodes: int
    seed: int
    truth: dict[str, Any]
    estimates: dict[str, tuple[Any, Any, Any]]
    seconds: float


def truth_of(predator: Any) -> dict[str, Any]:
    e, p = predator.speeds()
    return {"exploration_speed": e, "pursuit_speed": p, "randomness": predator.randomness,
            "destinations": predator.destinations, "targeting": predator.targeting}


def recovery(arena_path: str | Path, overrides: Sequence[tuple[str, Any]] = (), *, episodes: int = 100,
             repetitions: int = 10, seed: int = 0, planner: str = "shortest-path", particles: int = 256,
             bootstrap: int = 200, grid: dict[str, Any] | None = None,
             on_fit: Callable[[Repetition], None] | None = None) -> list[Repetition]:
    """``repetitions`` fits of ``episodes`` generated episodes each (seeds ``seed``, ``seed + 1``, ...)."""
    arena = load_arena(arena_path, overrides)
    problem = make_problem(arena, side="world")
    world = TrackWorld.of(problem)
    truth = truth_of(arena.predator)
    out = []
    for r in range(repetitions):
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as folder:
            log = Path(folder) / "tracks.jsonl"
            run_episodes(arena, planner, 1, seed=seed + r, episodes=episodes, log=log)
            tracks = read_tracks([log], world)
        fit = fit_predator(arena, problem, tracks, particles=particles, bootstrap=bootstrap, seed=seed + r,
                           **(grid or GRID))
        rep = Repetition(episodes, seed + r, truth,
                         {k: (v.value, v.low, v.high) for k, v in fit.estimates.items()}, time.perf_counter() - t0)
        out.append(rep)
        if on_fit is not None:
            on_fit(rep)
    return out


def summarise(reps: Sequence[Repetition]) -> dict[str, Any]:
    """Bias, spread and interval coverage per continuous parameter; identification rate per rule."""
    if not reps:
        return {}
    truth = reps[0].truth
    out: dict[str, Any] = {"fits": len(reps), "episodes": reps[0].episodes,
                           "seconds_per_fit": float(np.mean([r.seconds for r in reps]))}
    for k in CONTINUOUS:
        values = np.array([r.estimates[k][0] for r in reps], dtype=float)
        covered = np.mean([r.estimates[k][1] <= truth[k] <= r.estimates[k][2] for r in reps])
        out[k] = {"truth": truth[k], "mean": float(values.mean()), "bias": float(values.mean() - truth[k]),
                  "sd": float(values.std(ddof=1)) if len(values) > 1 else 0.0, "coverage": float(covered)}
    for k in DISCRETE:
        out[k] = {"truth": truth[k], "identified": float(np.mean([r.estimates[k][0] == truth[k] for r in reps]))}
    return out
