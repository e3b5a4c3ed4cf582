"""What ``hexplan bench overhead`` measures: what a decision costs around its search, and what a belief sample costs.

A planner's decision is its search (the numba kernels it calls) plus a fixed part in Python: the
belief sample, the root's set-up, the kernel call itself and the choice among the root's options.
At small budgets the fixed part is most of the decision. Each planner plays episodes at ``--budget``
branches through the ordinary agent loop (particle belief, lockstep simulator); every call into the
planner's kernel module is timed, and the overhead of a decision is its time minus those calls
(decisions that ran no search, forced moves, are left out). Then ``sample(n)`` of the particle and
occupancy filters is timed on the belief after a few steps of an episode. Medians of wall-clock
times on whatever else the machine does, with the load average: never asserted.

``--baseline DIR`` compares two versions: each round times this tree's and ``DIR``'s decisions in
fresh processes, in alternating order, with this file's timing code run against each tree's hexplan
and plugins. The kernels' CPU time is the column to compare on a shared machine.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable


def _timed_kernels(module: Any, spent: list[float]) -> Any:
    """A copy of a planner's kernel module whose numba functions add their call time to ``spent[0]``
    and the CPU time of the calling thread to ``spent[1]`` (wrapped once, so that looking one up costs
    what it did)."""
    from types import SimpleNamespace

    from numba.core.dispatcher import Dispatcher

    def timing(kernel: Any) -> Any:
        def timed(*args: Any) -> Any:
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                return kernel(*args)
            finally:
                spent[0] += time.perf_counter() - t0
                spent[1] += time.thread_time() - c0

        return timed

    return SimpleNamespace(**{name: timing(value) if isinstance(value, Dispatcher) else value
                              for name, value in vars(module).items()})


def decision_overhead(arena, planner: str, budget: int, decisions: int, seed: int = 0) -> dict[str, Any]:
    """Median decision time, time in the planner's kernels and their difference (µs) over ``decisions``;
    also the kernels' CPU time (the thread's: what other processes on the machine take from it is left
    out, so that two versions compare on a shared machine)."""
    from hexplan.agent import Session
    from hexplan.components import Budget

    with Session(arena, planner, Budget(branches=budget)) as session:
        session.warm_up()
        plan = session.planner
        spent = [0.0, 0.0]
        totals: list[float] = []
        kernels: list[float] = []
        kernels_cpu: list[float] = []
        plan.kernels = _timed_kernels(plan.kernels, spent)
        decide = plan.decide

        def timed_decide(*args: Any) -> Any:
            spent[0] = spent[1] = 0.0
            t0 = time.perf_counter()
            decision = decide(*args)
            total = time.perf_counter() - t0
            if spent[0] > 0.0:  # a forced move runs no search: not a decision's overhead
                totals.append(total)
                kernels.append(spent[0])
                kernels_cpu.append(spent[1])
            return decision

        plan.decide = timed_decide
        episode = 0
        while len(totals) < decisions and episode < 10 * decisions:
            session.play(seed, [episode])
            episode += 1
    over = [t - k for t, k in zip(totals, kernels)]
    us = lambda xs: round(statistics.median(xs) * 1e6, 1) if xs else None  # noqa: E731
    return {"planner": planner, "budget": budget, "decisions": len(totals), "decide_us": us(totals),
            "kernels_us": us(kernels), "kernels_cpu_us": us(kernels_cpu), "overhead_us": us(over)}


def sample_time(arena, filter: str, n: int, repeats: int, seed: int = 0) -> dict[str, Any]:
    """Median time of ``filter``'s ``sample(n)`` (µs) on the belief of an episode after a few steps."""
    import numpy as np

    from hexplan.agent import Session
    from hexplan.components import Budget, Decision

    with Session(arena, "shortest-path", Budget(branches=1), filter=filter) as session:
        session.warm_up()
        rng = np.random.default_rng(seed)
        belief = session.belief
        obs = session.transport.start_episode(0, seed)
        belief.reset(obs, rng)
        for _ in range(3):  # a belief that has moved: a spread occupancy, resampled particles
            if obs.done:
                break
            obs = session.transport.act(Decision(cell=int(obs.prey)))
            if not obs.done:
                belief.update(obs, rng)
        belief.sample(n, rng)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            belief.sample(n, rng)
            times.append(time.perf_counter() - t0)
    return {"filter": filter, "n": n, "repeats": repeats, "sample_us": round(statistics.median(times) * 1e6, 1)}


# A child process timing one version's decisions: ``hexplan`` comes from PYTHONPATH (that version's
# tree), ``hexplan_plugins`` from that tree's plugins folder, the timing code from this file.
_CHILD = """
import importlib.util, json, pathlib, sys
args = json.loads(sys.argv[1])
plugins = pathlib.Path(args["tree"]) / "plugins"
if (plugins / "__init__.py").is_file():
    spec = importlib.util.spec_from_file_location("hexplan_plugins", plugins / "__init__.py",
                                                  submodule_search_locations=[str(plugins)])
    package = importlib.util.module_from_spec(spec)
    sys.modules["hexplan_plugins"] = package
    spec.loader.exec_module(package)
spec = importlib.util.spec_from_file_location("_hexplan_overhead_probe", args["module"])
probe = importlib.util.module_from_spec(spec)
spec.loader.exec_module(probe)
import hexplan
row = probe.decision_overhead(args["arena"], args["planner"], args["budget"], args["decisions"])
row["hexplan"] = str(pathlib.Path(hexplan.__file__).resolve().parents[1])
print(json.dumps(row))
"""


def versions_compared(arena: Path, planner: str, budget: int, decisions: int, baseline: Path, rounds: int,
                      progress: Callable[[str], None] = lambda text: None) -> list[dict]:
    """This tree's and ``baseline``'s decisions, ``rounds`` fresh processes each, in alternating order:
    per version the medians over rounds of each round's medians; ``progress`` hears each round as it starts."""
    import hexplan

    this = Path(hexplan.__file__).resolve().parents[1]
    versions = [("this", this), ("baseline", baseline.resolve())]
    runs: dict[str, list[dict]] = {name: [] for name, _ in versions}
    for i in range(rounds):
        for name, tree in versions if i % 2 == 0 else versions[::-1]:
            progress(f"timing {planner} at {budget} branches ({name}, round {i + 1}/{rounds})...")
            args = {"tree": str(tree), "module": str(Path(__file__).resolve()), "arena": str(Path(arena).resolve()),
                    "planner": planner, "budget": budget, "decisions": decisions}
            with tempfile.TemporaryDirectory() as cwd:  # ``python -c`` puts the working folder first on the path
                done = subprocess.run([sys.executable, "-c", _CHILD, json.dumps(args)], capture_output=True, text=True,
                                      env={**os.environ, "PYTHONPATH": str(tree)}, cwd=cwd, timeout=3600)
            if done.returncode != 0:
                from hexplan.errors import InputError

                last = done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "no output"
                raise InputError(f"--baseline {tree}: the {name} version failed: {last}")
            runs[name].append(json.loads(done.stdout.strip().splitlines()[-1]))
    rows = []
    for name, tree in versions:
        done = runs[name]
        row = {"planner": planner, "budget": budget, "version": name, "tree": done[0]["hexplan"], "rounds": rounds,
               "decisions": done[0]["decisions"]}
        for key in ("decide_us", "kernels_us", "kernels_cpu_us", "overhead_us"):
            row[key] = round(statistics.median(d[key] for d in done), 1)
            row[key.replace("_us", "_rounds_us")] = [d[key] for d in done]
        rows.append(row)
    return rows
