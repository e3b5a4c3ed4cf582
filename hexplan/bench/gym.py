"""What ``hexplan bench gym`` measures: steps per second of the gymnasium environments, one env and a batch.

Cases, each on one core (the kernels are single-threaded and this is one process):

- ``lockstep world``: :class:`hexplan.simulation.LockstepWorld` stepped from Python, the engine behind
  ``hexplan run`` (for comparison: the environment does not use it);
- ``ArenaEnv``: ``env.step`` of :class:`hexplan.gym.ArenaEnv` itself, resets included;
- ``gymnasium.make``: the same through ``gymnasium.make``'s wrappers (order enforcing, checker);
- ``ArenaVectorEnv xN``: one ``step`` of N rows, counted as N steps.

Actions are drawn beforehand (uniform over the seven, so about a third point at walls where the
arena is cluttered and keep the prey in place), so the policy costs nothing. Each case is timed
``--repeats`` times and the best and median rates are printed: the machine is shared, so the best
is the closest to what the code can do. Never asserted by the tests.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np


def _rate(run, steps: int, repeats: int) -> dict[str, float]:
    rates = []
    for _ in range(repeats):
        t = time.perf_counter()
        run(steps)
        rates.append(steps / (time.perf_counter() - t))
    return {"best": max(rates), "median": statistics.median(rates)}


def measure(arena, steps: int, envs: int, repeats: int, seed: int = 0) -> list[dict[str, Any]]:
    """Steps per second of each case (see the module docstring) on ``arena``."""
    import gymnasium

    from hexplan.assemble import make_problem
    from hexplan.gym import ENV_ID, ArenaEnv, ArenaVectorEnv
    from hexplan.simulation import LockstepWorld

    actions = np.random.default_rng(seed).integers(0, 7, size=max(steps, 1))
    rows = []

    world = LockstepWorld(make_problem(arena))
    rng = np.random.default_rng(seed)
    neighbours = np.asarray(world.w.neighbours)

    def lockstep(n: int) -> None:
        world.reset(rng)
        for i in range(n):
            if world.done:
                world.reset(rng)
            a = actions[i]
            nxt = world.prey if a == 6 or neighbours[world.prey, a] < 0 else int(neighbours[world.prey, a])
            world.step(nxt)

    rows.append({"case": "lockstep world", "envs": 1, **_rate(lockstep, max(steps // 5, 1), repeats)})

    for label, env in (("ArenaEnv", ArenaEnv(arena)), ("gymnasium.make", gymnasium.make(ENV_ID, arena=arena))):
        env.reset(seed=seed)

        def single(n: int, env=env) -> None:
            for i in range(n):
                _, _, terminated, truncated, _ = env.step(int(actions[i]))
                if terminated or truncated:
                    env.reset()

        rows.append({"case": label, "envs": 1, **_rate(single, steps, repeats)})

    vec = ArenaVectorEnv(envs, arena)
    vec.reset(seed=seed)
    batches = np.random.default_rng(seed).integers(0, 7, size=(max(steps // envs, 1), envs))

    def batched(n: int) -> None:
        for i in range(n // envs):
            vec.step(batches[i % len(batches)])

    rows.append({"case": f"ArenaVectorEnv x{envs}", "envs": envs, **_rate(batched, max(steps // envs, 1) * envs * 10, repeats)})
    return rows
