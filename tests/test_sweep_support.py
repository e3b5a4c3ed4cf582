"""Episode runners for the sweep and executor tests: small, real and picklable by reference.

``shortest_path_chunk`` plays real episodes on the arena (the ``reactive`` predator's kernels, the
arena's capture rule) with a prey that walks the shortest path to the goal, hesitating with a
probability that falls with the budget, so that outcomes depend on the seed and on the budget. It
stands in for the episode engine so that the sweep machinery is tested on its own.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from hexplan.components import EpisodeTask
from hexplan.rng import stream
from hexplan.rules import capture_args, captured
from hexplan.agent import episode_seed

SMALL_ARENA = """\
name: small
layout: {radius: 4}
obstacles: [20, 21, 30, 39]
"""


def write_arena(folder: Path) -> Path:
    path = folder / "small.yaml"
    path.write_text(SMALL_ARENA)
    return path


_PROBLEMS: dict[Any, Any] = {}


def _problem(arena_path: str, overrides: tuple[tuple[str, str], ...]) -> Any:
    key = (arena_path, overrides)
    if key not in _PROBLEMS:
        from hexplan.arena.load import load_arena, parse_overrides
        from hexplan.assemble import make_problem

        _PROBLEMS[key] = make_problem(load_arena(arena_path, parse_overrides(f"{k}={v}" for k, v in overrides)))
    return _PROBLEMS[key]


def _episode(task: EpisodeTask) -> dict[str, Any]:
    problem = _problem(task.arena_path, task.overrides)
    w = problem.world.arrays()
    model = problem.predator
    seed = episode_seed(task.seed, task.index)
    rng = np.random.default_rng(seed)
    s = stream(rng)
    state = np.zeros(model.state_size, dtype=np.int32)
    prey = int(w.start)
    model.spawn(w, model.params, prey, s, state)
    code, radius, los = capture_args(problem.capture)
    hesitate = 1.0 / (1.0 + (task.budget.branches or 1) ** 0.5)
    times: list[float] = []
    outcome = "timeout"
    steps = 0
    while steps < problem.max_steps:
        t0 = time.perf_counter()
        nxt = prey if rng.random() < hesitate else int(w.next_hop[prey, w.goal])
        times.append((time.perf_counter() - t0) * 1000.0)
        prey = nxt
        steps += 1
        if prey == w.goal:
            outcome = "goal"
            break
        if captured(w, prey, state[0], code, radius, los):
            outcome = "capture"
            break
        for _ in range(model.moves(model.params, s)):
            model.step(w, model.params, state, prey, s)
            if captured(w, prey, state[0], code, radius, los):
                outcome = "capture"
                break
        if outcome == "capture":
            break
    return {"seed": seed, "outcome": outcome, "steps": steps, "decision_ms": times, "pid": os.getpid()}


def shortest_path_chunk(tasks: list[EpisodeTask]) -> list[dict[str, Any]]:
    return [_episode(t) for t in tasks]


class FailingChunk:
    """Runs like ``shortest_path_chunk`` but raises on the episode with index ``bad`` of ``budget``."""

    def __init__(self, budget: int, bad: int, exc: type[BaseException] = RuntimeError):
        self.budget, self.bad, self.exc = budget, bad, exc

    def __call__(self, tasks: list[EpisodeTask]) -> list[dict[str, Any]]:
        for t in tasks:
            if t.budget.branches == self.budget and t.index == self.bad:
                raise self.exc("planner exploded")
        return shortest_path_chunk(tasks)


TIMING_FIELDS = ("decision_ms", "pid")


def comparable(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Records without timing or process fields, in unit order."""
    cleaned = [{k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in records]
    return sorted(cleaned, key=lambda r: (r["planner"], r["variant"], r["budget"], r["index"]))
