"""A transport: hexplan's lockstep world, but each decision has a deadline, and a late one is not applied.

A complete transport plugin. ``deadline_ms()`` tells the agent how long it has (the agent passes it to
the planner as the budget's ``ms``); the clock starts when an observation is handed over. A decision
that arrives after the deadline is recorded as a fault and the prey holds its cell instead. The world
itself is :class:`hexplan.simulation.LockstepWorld`, seeded from the episode's seed, so episodes
replay exactly whenever every decision is on time.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

import hexplan
from hexplan.simulation import LockstepWorld


@dataclass(frozen=True)
class DeadlineParams:
    """``deadline_ms``: milliseconds per decision. ``grace_ms``: lateness forgiven (scheduling jitter)."""

    deadline_ms: float = 100.0
    grace_ms: float = 5.0


class DeadlineTransport:
    def __init__(self, problem: hexplan.Problem, params: DeadlineParams, options: dict[str, Any]):
        if params.deadline_ms <= 0 or params.grace_ms < 0:
            raise hexplan.HexplanError(f"sim-deadline: deadline_ms must be > 0 and grace_ms >= 0, got {params}")
        self.params = params
        self.world = LockstepWorld(problem)
        self._faults = {"late_decisions": 0}
        self._handed = 0.0

    def _hand(self, obs: hexplan.Observation) -> hexplan.Observation:
        self._handed = time.perf_counter()
        return obs

    def start_episode(self, index: int, seed: int) -> hexplan.Observation:
        self._faults = {"late_decisions": 0}
        return self._hand(self.world.reset(np.random.default_rng(np.random.SeedSequence(seed))))

    def act(self, decision: hexplan.Decision) -> hexplan.Observation:
        late = (time.perf_counter() - self._handed) * 1000.0 > self.params.deadline_ms + self.params.grace_ms
        cell = decision.cell
        if late:
            self._faults["late_decisions"] += 1
            cell = self.world.prey
        return self._hand(self.world.step(cell))

    def deadline_ms(self) -> float | None:
        return max(0.0, self.params.deadline_ms - (time.perf_counter() - self._handed) * 1000.0)

    def faults(self) -> dict[str, int]:
        return dict(self._faults)

    def close(self) -> None:
        pass


@hexplan.hookimpl
def register_transports(register):
    register("sim-deadline", DeadlineTransport, params=DeadlineParams,
             help="The lockstep world with a deadline per decision; late decisions are not applied (example plugin).")
