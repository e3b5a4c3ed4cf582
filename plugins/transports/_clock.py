"""The world on a clock: what ``sim-realtime`` and the rig emulator both run.

Time is world seconds since the episode began. The prey takes one step every ``period`` seconds
(the cell spacing over ``arena.prey.speed_mps``: 0.1097 m / 0.76 m/s = 144 ms); after each prey step
the predator takes its turn, the ``moves()`` sub-steps of its plugin's ``step`` kernel spread evenly
over the period, by the one rule of :mod:`hexplan.clock` (so the predator moves as in lockstep,
whatever the form of its kernels). At a prey step the prey moves one cell towards its current target:
the decision received since the last step if any, else the waypoint it is still heading for; with
neither the step is a *deadline miss* and the prey holds, or keeps its heading (``late="heading"``) if
the next cell that way is free. Ties in time: the prey moves first, then the predator, as in the
lockstep engine. Capture is checked after every prey step and
predator sub-step; the episode times out after ``max_steps`` prey steps and the predator's turn that
follows the last (as in lockstep).
"""

from __future__ import annotations

import numpy as np

from hexplan import rng as kernel_rng
from hexplan.clock import PredatorClock
from hexplan.components import NO_CELL, Observation, Problem
from hexplan.rules import capture_args

LATE_POLICIES = ("hold", "heading")


class ClockedWorld:
    """One arena's world advanced by time rather than by decisions (see the module docstring)."""

    def __init__(self, problem: Problem, late: str = "hold"):
        if late not in LATE_POLICIES:
            raise ValueError(f"late policy {late!r}: expected one of {', '.join(LATE_POLICIES)}")
        arena = problem.arena
        self.problem = problem
        self.world = problem.world
        self.w = problem.world.arrays()
        self.model = problem.predator
        self.late = late
        self.period = arena.spacing / arena.prey.speed_mps
        self.clock = PredatorClock(self.model, self.period)
        self.capture = capture_args(arena.capture)
        self.max_steps = arena.episode.max_steps
        self.metres = np.asarray(problem.world.grid.positions, dtype=np.float64)
        self.free = np.asarray(problem.world.free, dtype=bool)
        self.reset(0)

    def reset(self, seed: int) -> None:
        """Begin an episode: prey at the start, predator spawned by its plugin from ``seed``'s stream."""
        self.stream = kernel_rng.stream(np.random.default_rng(seed))
        self.prey = int(self.w.start)
        self.state = np.zeros(self.model.state_size, dtype=np.int32)
        self.model.spawn(self.w, self.model.params, self.prey, self.stream, self.state)
        self.clock.reset(self.stream)
        self.step = 0
        self.time = 0.0
        self.target = self.prey
        self.fresh = False
        self.heading = -1
        self.outcome: str | None = None
        self.misses = 0
        self.predator_moves = 0

    @property
    def predator(self) -> int:
        return int(self.state[0])

    @property
    def done(self) -> bool:
        return self.outcome is not None

    @property
    def next_predator(self) -> float:
        """World time of the predator's next event (a turn's start or a sub-step)."""
        return self.clock.due

    @property
    def next_step_time(self) -> float:
        return (self.step + 1) * self.period

    def command(self, cell: int) -> bool:
        """Set the prey's target for the next step (a neighbour, its own cell, or a farther waypoint).

        Returns False, changing nothing, for a cell that is off the arena, an obstacle or unreachable.
        """
        if not 0 <= cell < self.free.shape[0] or not self.free[cell] or int(self.world.distance[self.prey, cell]) < 0:
            return False
        self.target = int(cell)
        self.fresh = True
        return True

    def end(self, outcome: str) -> None:
        """End the episode from outside (the link went away): ``outcome`` is usually ``interrupted``."""
        if self.outcome is None:
            self.outcome = outcome

    def advance(self, t: float) -> int:
        """Run every prey step and predator sub-step due by world time ``t``; returns prey steps taken."""
        steps = 0
        while self.outcome is None:
            tick, due = self.next_step_time, self.clock.due
            if tick <= due and tick <= t:
                self.time = tick
                self._prey_step()
                steps += 1
            elif due < tick and due <= t:
                self._predator_event(due)
            else:
                break
        if self.outcome is None:
            self.time = max(self.time, t)
        return steps

    def _prey_step(self) -> None:
        self.step += 1
        before = self.prey
        if self.fresh or self.prey != self.target:
            nxt = int(self.world.next_hop[self.prey, self.target])
            if nxt >= 0:
                self.prey = nxt
        else:
            self.misses += 1
            if self.late == "heading" and self.heading >= 0:
                nxt = int(self.w.neighbours[self.prey, self.heading])
                if nxt >= 0:
                    self.prey = nxt
                    self.target = nxt
        self.fresh = False
        if self.prey != before:
            row = self.w.neighbours[before]
            self.heading = int(np.flatnonzero(row == self.prey)[0]) if (row == self.prey).any() else -1
        if self.prey == self.w.goal:
            self.outcome = "goal"
        elif self._caught():
            self.outcome = "capture"
        elif self.step >= self.max_steps:
            # the predator's turn after the last prey step still happens (lockstep order), then time is up
            now, end = self.time, self.next_step_time
            while self.outcome is None and self.clock.due < end:
                self._predator_event(self.clock.due)
            self.time = now
            if self.outcome is None:
                self.outcome = "timeout"

    def _predator_event(self, due: float) -> None:
        self.time = due
        if self.clock.take():
            self._predator_substep()

    def _predator_substep(self) -> None:
        self.predator_moves += self.model.step(self.w, self.model.params, self.state, self.prey, self.stream)
        if self._caught():
            self.outcome = "capture"

    def _caught(self) -> bool:
        code, radius, los = self.capture
        from hexplan.rules import captured  # numba's: loaded when a clocked world first checks, not with the plugin

        return bool(captured(self.w, self.prey, int(self.state[0]), code, radius, los))

    def sees_predator(self, prey: int, predator: int) -> bool:
        return predator >= 0 and bool(self.w.visible[prey, predator])

    def observe(self) -> Observation:
        """What the prey knows now (the predator's cell only with line of sight)."""
        pred = self.predator
        return Observation(
            step=self.step, prey=self.prey, predator=pred if self.sees_predator(self.prey, pred) else NO_CELL,
            done=self.done, outcome=self.outcome, time=self.time, truth=pred,
        )
