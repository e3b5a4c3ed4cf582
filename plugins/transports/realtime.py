"""The ``sim-realtime`` transport: the simulated world on a wall clock; a late decision costs a move.

The world (see :mod:`hexplan_plugins.transports._clock`) runs at ``time_scale`` world seconds per wall
second. After each prey step the agent has until the next one (~144 ms of world time at the paper's
speeds) to decide; :meth:`RealtimeTransport.deadline_ms` is the wall time left. A decision that comes
in time is applied at the next step; one that misses it leaves the prey to its ``late`` policy for that
step (counted in ``faults()["deadline_misses"]``) and is
applied at the following step if it is still a legal move, while the agent gets the newest observation
at once so that it can catch up.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any, Literal

from hexplan import hookimpl
from hexplan.components import Decision, Observation, Problem
from hexplan.errors import ConfigError, Issue
from hexplan.limits import out_of_range
from hexplan_plugins.transports._clock import LATE_POLICIES, ClockedWorld


@dataclass(frozen=True)
class RealtimeParams:
    """``time_scale``: world seconds per wall second (> 1 runs faster than real time, for tests).
    ``late``: what the prey does at a step with no decision: ``hold`` its cell or keep its ``heading``.
    ``margin_ms``: wall milliseconds kept back from the deadline for the decision to reach the world.
    """

    time_scale: float = 1.0
    late: Literal["hold", "heading"] = "hold"
    margin_ms: float = 1.0

    def __post_init__(self) -> None:
        # a ValueError here is a located issue (plugins.sim-realtime in the file, --set or --transport-opt)
        for name, low, high in (("time_scale", 0.0, MAX_TIME_SCALE), ("margin_ms", None, MAX_MARGIN_MS)):
            problem = out_of_range(getattr(self, name), low or 0.0, high, exclude_low=low is not None)
            if problem:
                raise ValueError(f"{name}: {problem}")


#: Upper limits (docs/cli.md, "Input limits"): faster than a thousand world seconds per wall second
#: no planner can keep up; a margin beyond a minute leaves no step any time.
MAX_TIME_SCALE = 1_000.0
MAX_MARGIN_MS = 60_000.0


def check_params(params: RealtimeParams, section: str) -> None:
    issues = []
    if not (isinstance(params.time_scale, (int, float)) and params.time_scale > 0):
        issues.append(Issue("--set", 0, 0, f"{section}.time_scale", f"must be a number > 0, got {params.time_scale!r}"))
    if params.late not in LATE_POLICIES:
        issues.append(Issue("--set", 0, 0, f"{section}.late", f"must be one of {', '.join(LATE_POLICIES)}, got {params.late!r}"))
    if not (isinstance(params.margin_ms, (int, float)) and params.margin_ms >= 0):
        issues.append(Issue("--set", 0, 0, f"{section}.margin_ms", f"must be a number >= 0, got {params.margin_ms!r}"))
    if issues:
        raise ConfigError(issues)


class RealtimeTransport:
    """The world of ``problem`` on a clock; see the module docstring."""

    realtime = True  # the agent warms its planner up before the first episode

    def __init__(self, problem: Problem, params: RealtimeParams, clock=time.perf_counter, sleep=time.sleep):
        self.world = ClockedWorld(problem, late=params.late)
        self.scale = float(params.time_scale)
        self.margin = params.margin_ms / 1000.0
        self.clock, self.sleep = clock, sleep
        self.origin = clock()
        self.counts = self._zero()
        self.totals = self._zero()
        self.misses_reported = 0
        self.last: Observation | None = None

    @staticmethod
    def _zero() -> dict[str, int]:
        return {"deadline_misses": 0, "late_decisions": 0, "dropped_decisions": 0}

    def _wall(self, world_time: float) -> float:
        return self.origin + world_time / self.scale

    def _now(self) -> float:
        return (self.clock() - self.origin) * self.scale

    def start_episode(self, index: int, seed: int) -> Observation:
        self.world.reset(seed)
        self.origin = self.clock()
        self.misses_reported = 0
        for k, v in self.counts.items():
            self.totals[k] += v
        self.counts = self._zero()
        self.last = self.world.observe()
        return self.last

    def deadline_ms(self) -> float | None:
        if self.world.done:
            return None
        return max(0.0, (self._wall(self.world.next_step_time) - self.clock() - self.margin) * 1000.0)

    def act(self, decision: Decision) -> Observation:
        if self.world.done:
            raise RuntimeError("act() after the episode ended")
        asked_at = self.last.prey if self.last is not None else self.world.prey
        now = self._now()
        if now <= self.world.next_step_time:
            self.world.command(int(decision.cell))
            pause = self._wall(self.world.next_step_time) - self.clock()
            if pause > 0:
                self.sleep(pause)
            self.world.advance(self.world.next_step_time)
        else:
            # the world has moved on without this decision; the agent gets the newest state right away
            self.counts["late_decisions"] += 1
            self.world.advance(now)
            if not self.world.done:
                if self.world.prey == asked_at and self.world.command(int(decision.cell)):
                    pass
                else:
                    self.counts["dropped_decisions"] += 1
        return self._observe()

    def _observe(self) -> Observation:
        obs = self.world.observe()
        missed = self.world.misses - self.misses_reported
        self.misses_reported = self.world.misses
        self.counts["deadline_misses"] += missed
        self.last = obs
        return obs

    def faults(self) -> dict[str, int]:
        """Fault counters of the current episode (per-episode results add up; ``totals`` has the rest)."""
        return dict(self.counts)

    def close(self) -> None:
        pass


def build(problem: Problem, params: RealtimeParams, options: Any = None) -> RealtimeTransport:
    """The ``sim-realtime`` transport; ``options`` may carry ``time_scale``/``late`` overrides."""
    overrides = {k: v for k, v in (options or {}).items() if k in ("time_scale", "late", "margin_ms") and v is not None}
    params = replace(params or RealtimeParams(), **overrides)
    check_params(params, "plugins.sim-realtime")
    return RealtimeTransport(problem, params)


@hookimpl
def register_transports(register):
    register("sim-realtime", build, params=RealtimeParams,
             help="The simulated world on a clock: ~144 ms per prey step; late decisions cost a move.")
