"""What ``hexplan bench filters`` measures: belief-filter update and sample times over simulated episodes.

For each world (the lab's 21_05, imported from a cellworld_data checkout, and the project's cluttered
arena) and each filter, the filter is built through its plugin factory (its kernels are compiled
there, timed as ``build``), then episodes of the lockstep simulator are played with the prey on the
shortest path to the goal; every ``update`` and a ``sample(n)`` per decision are timed. Nothing is
discarded as warm-up: a filter that compiles inside an episode shows it in ``max``.

Times are wall-clock and, beside them, the thread's CPU time: on a shared machine the wall time of a
sub-millisecond call includes whatever preempted it, the CPU time much less so. Never asserted.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from hexplan.bench.defaults import DEFAULT_FILTERS, P_MIN, REFERENCE_SIZES
from hexplan.errors import InputError


__all__ = ["DEFAULT_FILTERS", "P_MIN", "REFERENCE_SIZES", "NumpyParticles", "compare_episodes", "compare_reference",
           "permutation_tv", "time_filter"]


def _stats(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"p50": None, "p99": None, "max": None}
    a = np.asarray(values)
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}


def time_filter(arena, name: str, episodes: int, seed: int, sample_n: int) -> dict[str, Any]:
    """Build filter ``name`` for ``arena`` and time it over ``episodes`` shortest-path episodes.

    Returns build seconds, update and sample times in ms (``update``/``update_cpu``/``sample``/
    ``sample_cpu``, each ``p50``/``p99``/``max``), how many updates, how many of them waited over 1 ms
    for the CPU (``preempted``), sightings, and the filters' refills (particle) or restarts (occupancy).
    """
    from hexplan.assemble import make_component, make_problem
    from hexplan.simulation import LockstepWorld

    problem = make_problem(arena)
    t0 = time.perf_counter()
    belief = make_component("filter", name, arena, problem)
    build_s = time.perf_counter() - t0
    world = LockstepWorld(problem)
    hop, goal = problem.world.next_hop, int(problem.world.goal)
    rng = np.random.default_rng(seed)
    wall: list[float] = []
    cpu: list[float] = []
    sample: list[float] = []
    sample_cpu: list[float] = []
    seen = refills = 0
    for _ in range(episodes):
        obs = world.reset(rng)
        belief.reset(obs, rng)
        while not obs.done:
            c, t = time.thread_time(), time.perf_counter()
            belief.sample(sample_n, rng)
            sample.append((time.perf_counter() - t) * 1000.0)
            sample_cpu.append((time.thread_time() - c) * 1000.0)
            obs = world.step(int(hop[obs.prey, goal]))
            if obs.done:
                break
            c, t = time.thread_time(), time.perf_counter()
            belief.update(obs, rng)
            wall.append((time.perf_counter() - t) * 1000.0)
            cpu.append((time.thread_time() - c) * 1000.0)
            seen += obs.predator >= 0
        s = belief.summary()
        refills += int(s.get("refills", s.get("restarts", 0)))
    return {"filter": name, "cells": problem.world.size, "build_s": build_s, "episodes": episodes, "updates": len(wall),
            "seen": int(seen), "refills": refills, "update": _stats(wall), "update_cpu": _stats(cpu),
            # updates whose wall time exceeds their CPU time by over 1 ms: the thread waited (preempted)
            "preempted": int(sum(wt - ct > 1.0 for wt, ct in zip(wall, cpu))),
            "sample": _stats(sample), "sample_cpu": _stats(sample_cpu),
            "sample_n": sample_n, "exact": getattr(belief, "exact", None)}


class NumpyParticles:
    """The particle filter's update for the paper's predator, in plain numpy: the reference it is timed against.

    The same rules as the ``reactive`` predator's sub-step form (``randomness_per: step``, ``targeting:
    step``, one speed) and the ``particle`` filter's default updates, from the arena's rules alone:
    ``int(speed)`` sub-steps plus one with probability ``speed - int(speed)``; each pursues a prey it
    sees, else keeps its destination until it stands on it (or cannot reach it) and then draws a new
    one uniformly from the candidates it cannot see (``hidden``) or sees (``visible``), falling back on any
    reachable candidate, then any reachable free cell; a random neighbour with probability
    ``randomness`` (a wall: it stays), else the next hop. A particle is dropped when the prey's move or
    a sub-step catches the prey, or when it ends where the prey would (not) have seen it; survivors are
    resampled uniformly; none left: a refill at the consistent cells. Random numbers: a numpy Generator.
    """

    def __init__(self, problem, particles: int):
        from hexplan.rules import capture_args

        w = problem.world.arrays()
        rule = problem.arena.predator
        self.w = w
        self.n = int(particles)
        self.capture = capture_args(problem.capture)
        self.speed = float(rule.speed)
        self.randomness = float(rule.randomness)
        n_cells = len(w.positions)
        cands = np.asarray(w.destination_cells)
        dist, vis = np.asarray(w.distance), np.asarray(w.visible)
        reach = dist[:, cands] > 0
        qualifies = reach & (vis[:, cands] == (rule.destinations == "visible"))
        if rule.own_cell == "included":
            qualifies |= cands[None, :] == np.arange(n_cells)[:, None]
        qualifies[~qualifies.any(axis=1)] = reach[~qualifies.any(axis=1)]
        free = np.asarray(w.free_cells)
        rows = [cands[qualifies[c]] for c in range(n_cells)]
        for c in np.flatnonzero(~qualifies.any(axis=1)):
            reachable = free[dist[c, free] > 0]
            rows[c] = reachable if len(reachable) else np.array([c])
        self.first = np.concatenate([[0], np.cumsum([len(r) for r in rows])]).astype(np.int64)
        self.lists = np.concatenate(rows).astype(np.int64)
        self.spawn_at = np.asarray(w.spawn_cells if len(w.spawn_cells) else w.free_cells)
        self.free = np.zeros(n_cells, dtype=bool)
        self.free[free] = True
        self.cell = np.zeros(self.n, dtype=np.int64)
        self.dest = np.zeros(self.n, dtype=np.int64)

    @staticmethod
    def supports(problem) -> str | None:
        """Why the reference cannot play ``problem``'s predator (None: it can)."""
        rule = problem.arena.predator
        if rule.plugin != "reactive":
            return f"predator {rule.plugin!r} (the reference plays the reactive predator)"
        if rule.randomness_per != "step" or rule.targeting != "step" or problem.capture.checked != "hop":
            return "the reactive predator's turn form (the reference plays its sub-step form: the paper's rules)"
        exploration, pursuit = rule.speeds()
        if exploration != pursuit:
            return "two predator speeds (the reference plays one)"
        return None

    def _fresh(self, cells: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        a = self.first[cells]
        return self.lists[a + (rng.random(len(cells)) * (self.first[cells + 1] - a)).astype(np.int64)]

    def reset(self, obs, rng: np.random.Generator) -> None:
        self.cell = self.spawn_at[rng.integers(0, len(self.spawn_at), size=self.n)].astype(np.int64)
        self.dest = self.cell.copy()
        self._condition(obs, rng, advance=False)

    def update(self, obs, rng: np.random.Generator) -> None:
        if not obs.done:
            self._condition(obs, rng, advance=True)

    def probabilities(self) -> np.ndarray:
        return np.bincount(self.cell, minlength=len(self.w.positions)) / self.n

    def _condition(self, obs, rng: np.random.Generator, advance: bool) -> None:
        from hexplan.rules import capture_mask

        w, prey, seen = self.w, int(obs.prey), int(obs.predator)
        caught = capture_mask(w, prey, *self.capture)
        cell, dest = self.cell, self.dest
        ok = ~caught[cell]
        if advance:
            whole = int(self.speed)
            steps = whole + (rng.random(self.n) < self.speed - whole)
            for j in range(int(np.ceil(self.speed))):
                i = np.flatnonzero(ok & (steps > j))
                c, d = cell[i], dest[i]
                sees = w.visible[c, prey]
                d = np.where(sees, prey, d)
                new = ~sees & ((d == c) | (d < 0) | (w.distance[c, np.maximum(d, 0)] < 0))
                d[new] = self._fresh(c[new], rng)
                nxt = w.next_hop[c, d].astype(np.int64)
                if self.randomness > 0:
                    at_random = rng.random(len(c)) < self.randomness
                    nxt[at_random] = w.neighbours[c[at_random], rng.integers(0, 6, size=int(at_random.sum()))]
                nxt = np.where(nxt < 0, c, nxt)
                cell[i], dest[i] = nxt, d
                ok[i] &= ~caught[nxt]
        ok &= ~caught[cell] & ((cell == seen) if seen >= 0 else ~w.visible[prey, cell])
        survivors = np.flatnonzero(ok)
        if len(survivors) == 0:
            fits = self.free & ~caught & ((np.arange(len(caught)) == seen) if seen >= 0 else ~w.visible[prey])
            cells = np.flatnonzero(fits if fits.any() else self.free & ~caught if (self.free & ~caught).any() else self.free)
            self.cell = cells[rng.integers(0, len(cells), size=self.n)].astype(np.int64)
            self.dest = np.where(w.visible[self.cell, prey], prey, self._fresh(self.cell, rng))
            return
        pick = survivors[rng.integers(0, len(survivors), size=self.n)]
        self.cell, self.dest = cell[pick], dest[pick]


def _observations(problem, seed: int, episodes: int) -> list[list]:
    """The observations of ``episodes`` lockstep episodes with the prey on the shortest path to the goal."""
    from hexplan.simulation import LockstepWorld

    world = LockstepWorld(problem)
    hop, goal = problem.world.next_hop, int(problem.world.goal)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(episodes):
        obs = world.reset(rng)
        seq = [obs]
        while not obs.done:
            obs = world.step(int(hop[obs.prey, goal]))
            seq.append(obs)
        out.append(seq)
    return out


def _play(belief, sequence: list, rng: np.random.Generator, hist: np.ndarray) -> list[float]:
    """Reset ``belief`` on ``sequence[0]``, update it on the rest; returns each update's thread CPU ms and
    adds the cell probabilities after each update into ``hist``."""
    belief.reset(sequence[0], rng)
    ms = []
    for obs in sequence[1:]:
        if obs.done:
            break
        c = time.thread_time()
        belief.update(obs, rng)
        ms.append((time.thread_time() - c) * 1000.0)
        hist += belief.probabilities()
    return ms


def _tv(a: np.ndarray, b: np.ndarray) -> float:
    return 0.5 * float(np.abs(a / a.sum() - b / b.sum()).sum())


def permutation_tv(units_a: np.ndarray, units_b: np.ndarray, strata: np.ndarray, rng: np.random.Generator,
                   shuffles: int = 2000) -> tuple[float, float, float]:
    """``(tv, chance, p)``: the total variation distance between the mean histograms of two sets of
    independent runs (one row of cell probabilities each; ``strata[i]``: which observation sequence row
    ``i`` of either set played, the same layout in both), its median when the runs' labels are shuffled
    within each sequence (what chance alone gives), and the permutation test's p-value (small: the two
    differ)."""
    observed = _tv(units_a.mean(axis=0), units_b.mean(axis=0))
    both = np.concatenate([units_a, units_b])
    groups = [np.flatnonzero(np.concatenate([strata, strata]) == g) for g in np.unique(strata)]
    shuffled = np.empty(shuffles)
    for s in range(shuffles):
        first = np.zeros(len(both), dtype=bool)
        for g in groups:
            first[rng.permutation(g)[: len(g) // 2]] = True
        shuffled[s] = _tv(both[first].mean(axis=0), both[~first].mean(axis=0))
    return observed, float(np.median(shuffled)), (1.0 + float((shuffled >= observed).sum())) / (shuffles + 1.0)


def compare_reference(arena, sizes: tuple[int, ...], repeats: int, seed: int, sequences: int = 3) -> list[dict[str, Any]]:
    """Time the ``particle`` filter's update against :class:`NumpyParticles` at each of ``sizes``, and test
    that both give the same distribution.

    For each size, ``repeats`` rounds each play the observations of ``sequences`` shortest-path episodes
    through hexplan's filter and through the reference, which goes first alternating between rounds;
    per-update thread CPU times are pooled (median reported). Each episode's run gives one unit: the
    mean of the cell probabilities after its updates; runs are independent (their own seeds), so under
    "same distribution" the units of both filters are exchangeable: :func:`permutation_tv` tests it
    (pass: p >= :data:`P_MIN`).
    """
    from dataclasses import replace

    from hexplan.assemble import make_component, make_problem

    problem = make_problem(arena)
    why = NumpyParticles.supports(problem)
    if why is not None:
        return [{"size": None, "skipped": why}]
    episodes = _observations(problem, seed, sequences)
    rows = []
    for size in sizes:
        plugins = {**arena.plugins, "particle": {**arena.plugins.get("particle", {}), "particles": int(size)}}
        sized = replace(arena, plugins=plugins)
        hexplan_filter = make_component("filter", "particle", sized, make_problem(sized))
        reference = NumpyParticles(problem, size)
        cells = int(problem.world.size)
        units: dict[str, list[np.ndarray]] = {"hexplan": [], "numpy": []}
        strata: dict[str, list[int]] = {"hexplan": [], "numpy": []}
        ms: dict[str, list[float]] = {"hexplan": [], "numpy": []}
        for r in range(repeats):
            order = [("hexplan", hexplan_filter, 0), ("numpy", reference, 1)]
            for name, belief, k in (order if r % 2 == 0 else order[::-1]):
                rng = np.random.default_rng([seed, size, r, k])
                for j, sequence in enumerate(episodes):
                    hist = np.zeros(cells)
                    times = _play(belief, sequence, rng, hist)
                    ms[name] += times
                    units[name].append(hist / max(len(times), 1))
                    strata[name].append(j)
        h, ref = float(np.median(ms["hexplan"])), float(np.median(ms["numpy"]))
        tv, chance, p = permutation_tv(np.array(units["hexplan"]), np.array(units["numpy"]), np.array(strata["hexplan"]),
                                       np.random.default_rng([seed, size]))
        rows.append({"size": int(size), "updates": len(ms["hexplan"]), "runs": len(units["hexplan"]), "hexplan_ms": h,
                     "numpy_ms": ref, "speedup": ref / h if h > 0 else None,
                     "table": bool(getattr(hexplan_filter, "table", np.zeros(0)).shape[0]),
                     "tv": tv, "tv_chance": chance, "p": p, "same": p >= P_MIN})
    return rows


#: A worker that plays episodes on request, for :func:`compare_episodes`: it only uses what older versions of
#: hexplan also have (``Session``, ``load_arena``), so that an older checkout's interpreter can run it.
#: Reads ``index`` lines on stdin, answers one JSON line per episode with its process CPU and wall seconds.
EPISODE_WORKER = """
import json, sys, time
from hexplan.agent import Session
from hexplan.arena import load_arena
from hexplan.components import Budget
path, planner, budget, seed, overrides = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), json.loads(sys.argv[5])
with Session(load_arena(path, [tuple(o) for o in overrides]), planner, Budget(branches=budget)) as session:
    session.play(seed + 10_000, [0])  # warm-up: kernels compile or load here, not in a timed episode
    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        c, t = time.process_time(), time.perf_counter()
        (result,) = session.play(seed, [int(line)])
        print(json.dumps({"cpu": time.process_time() - c, "wall": time.perf_counter() - t,
                          "steps": result.get("steps"), "survived": bool(result.get("survived"))}), flush=True)
"""


def compare_episodes(path: Path, planner: str, budget: int, episodes: int, seed: int, overrides: list[tuple[str, Any]],
                     before_python: str | None, before_set: list[tuple[str, Any]]) -> dict[str, Any]:
    """Episode CPU time of ``planner`` at ``budget`` branches, this version ("after") against "before".

    "before" is ``before_python`` (the interpreter of another install of hexplan, e.g. an older commit's
    worktree) with the same arena, or, without it, this interpreter with ``before_set`` added to the
    overrides. Both run as worker processes that warm up, then play episode 0, 1, ... alternately (the
    same seeds in both), so that the machine's load falls on both alike.
    """
    import subprocess
    import sys
    import tempfile

    path = Path(path).resolve()
    # ``-c`` puts the working folder first on sys.path: run the workers elsewhere, so that each imports
    # its own install of hexplan, not this checkout's
    neutral = tempfile.gettempdir()

    def start(python: str, extra: list[tuple[str, Any]]) -> subprocess.Popen:
        args = [python, "-c", EPISODE_WORKER, str(path), planner, str(budget), str(seed), json.dumps([list(o) for o in overrides + extra])]
        proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                cwd=neutral)
        ready = proc.stdout.readline()
        if not ready:
            err = proc.stderr.read()[-2000:]
            raise InputError(f"the episode worker ({python}) stopped before it was ready:\n{err}")
        return proc

    workers = {"before": start(before_python or sys.executable, [] if before_python else before_set)}
    try:
        workers["after"] = start(sys.executable, [])
    except InputError:
        workers["before"].kill()
        raise
    cpu: dict[str, list[float]] = {"before": [], "after": []}
    wall: dict[str, list[float]] = {"before": [], "after": []}
    survived = {"before": 0, "after": 0}
    steps = {"before": 0, "after": 0}
    try:
        for i in range(episodes):
            for name in (("before", "after") if i % 2 == 0 else ("after", "before")):
                proc = workers[name]
                proc.stdin.write(f"{i}\n")
                proc.stdin.flush()
                line = proc.stdout.readline()
                if not line:
                    raise InputError(f"the {name} worker stopped:\n{proc.stderr.read()[-2000:]}")
                got = json.loads(line)
                cpu[name].append(got["cpu"])
                wall[name].append(got["wall"])
                survived[name] += got["survived"]
                steps[name] += int(got.get("steps") or 0)
    finally:
        for proc in workers.values():
            proc.stdin.close()
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
    med = {k: float(np.median(v)) for k, v in cpu.items()}
    return {"planner": planner, "budget": budget, "episodes": episodes,
            "before": before_python or " ".join(f"{k}={v}" for k, v in before_set), "after": sys.executable,
            "cpu_s": med, "wall_s": {k: float(np.median(v)) for k, v in wall.items()}, "survived": survived,
            "steps": steps, "cpu_ms_per_step": {k: 1000.0 * sum(cpu[k]) / max(steps[k], 1) for k in cpu},
            "speedup": med["before"] / med["after"] if med["after"] > 0 else None}
