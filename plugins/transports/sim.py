"""The ``sim`` transport: the lockstep simulator (:class:`hexplan.simulation.LockstepWorld`).

The world waits for each decision, so :meth:`SimTransport.deadline_ms` is ``None`` and there are no
faults. Each episode's randomness comes from its seed alone, so any episode replays on its own.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hexplan import Decision, Observation, Problem, hookimpl
from hexplan.simulation import LockstepWorld


@dataclass(frozen=True)
class SimParams:
    """The lockstep simulator has no parameters of its own: the arena's rules say everything."""


class SimTransport:
    """A :class:`hexplan.Transport` over a :class:`LockstepWorld`."""

    def __init__(self, problem: Problem, options: dict[str, Any] | None = None):
        self.world = LockstepWorld(problem)
        self.options = dict(options or {})

    def start_episode(self, index: int, seed: int) -> Observation:
        return self.world.reset(np.random.default_rng(np.random.SeedSequence(seed)))

    def act(self, decision: Decision) -> Observation:
        return self.world.step(decision.cell)

    def deadline_ms(self) -> float | None:
        return None

    def faults(self) -> dict[str, int]:
        return {}

    def close(self) -> None:
        pass


def build(problem: Problem, params: SimParams | None, options: dict[str, Any] | None = None) -> SimTransport:
    """The lockstep simulator of ``problem``'s arena."""
    return SimTransport(problem, options)


@hookimpl
def register_transports(register):
    register("sim", build, params=SimParams, help="Lockstep simulation: the world waits for each decision.")
