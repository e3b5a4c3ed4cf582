"""The lockstep world: one prey step, then the predator's sub-steps, with the arena's rules.

The world waits for the agent (as in the paper's simulations). One step, for a decision ``cell``:

1. the prey moves to ``cell`` (its own cell or a free neighbour; anything else is :class:`InvalidMove`);
2. the prey reached the goal: the episode ends, ``goal`` (the prey is out of the arena: survival);
3. capture is checked (the prey may walk into the predator's reach);
4. the predator takes ``moves()`` sub-steps of its ``step`` kernel, capture checked after each;
5. the step limit (``episode.max_steps`` prey steps) reached without goal or capture: ``timeout``;
6. the prey observes: its own cell always, the predator's cell only when they see each other.

A capture at the spawn (only possible with a ``cells`` spawn rule that puts the predator within reach
of the start) ends the episode at step 0. Survival is ``goal`` only: a timeout is a failure. See
docs/episodes.md. The world knows the predator only through its :class:`PredatorModel` kernels and
never knows the planner. Clocked worlds play the same turns in time by the rule of :mod:`hexplan.clock`.
"""

from __future__ import annotations

import numpy as np

from hexplan.components import NO_CELL, Observation, Problem
from hexplan.errors import HexplanError
from hexplan.rng import stream
from hexplan.rules import capture_args


class InvalidMove(HexplanError):
    """A decision that is neither the prey's cell nor a free neighbour of it (a planner bug)."""


class EpisodeOver(HexplanError):
    """An action sent after the episode ended."""


class LockstepWorld:
    """The true state of one episode at a time: the prey's cell and the predator's state.

    >>> world = LockstepWorld(problem)          # doctest: +SKIP
    >>> obs = world.reset(np.random.default_rng(1))
    >>> while not obs.done:
    ...     obs = world.step(planner_cell(obs))

    ``predator_state`` is the predator's full state (element 0: its cell). Randomness comes from the
    Generator given to :meth:`reset`, through one :mod:`hexplan.rng` stream for the kernels.
    """

    def __init__(self, problem: Problem):
        self.problem = problem
        self.w = problem.world.arrays()
        self.model = problem.predator
        self.capture = capture_args(problem.capture)
        self.max_steps = int(problem.max_steps)
        self.goal = int(problem.world.goal)
        from hexplan.rules import captured_at  # numba: when a world is built, not when the module loads

        # the rule's own Python function (the same code, in float64 as compiled): the engine asks a few
        # times a step, and compiling the kernel for a Python caller cost a first run a third of a second
        self._captured = captured_at.py_func
        self.predator_state = np.zeros(self.model.state_size, dtype=np.int32)
        self.prey = int(problem.world.start)
        self.steps = 0
        self.outcome: str | None = None
        self._stream = np.zeros(2, dtype=np.uint64)
        self._started = False

    # -- queries ---------------------------------------------------------------------------------

    @property
    def predator(self) -> int:
        """The predator's true cell."""
        return int(self.predator_state[0])

    @property
    def done(self) -> bool:
        return self.outcome is not None

    def sees_predator(self) -> bool:
        return bool(self.w.visible[self.prey, self.predator])

    def is_captured(self) -> bool:
        code, radius, los = self.capture
        return bool(self._captured(self.w.positions, self.w.visible, self.prey, self.predator, code, radius, los))

    def legal_moves(self, cell: int | None = None) -> np.ndarray:
        """Cells the prey may move to from ``cell`` (default: its own): itself and its free neighbours."""
        c = self.prey if cell is None else int(cell)
        nb = self.w.neighbours[c]
        return np.concatenate(([c], nb[nb >= 0])).astype(np.int32)

    def observe(self, stale: bool = False, time: float = 0.0) -> Observation:
        """What the prey sees now (``truth`` carries the predator's cell for logs only)."""
        seen = self.predator if self.sees_predator() else NO_CELL
        return Observation(step=self.steps, prey=self.prey, predator=seen, done=self.done,
                           outcome=self.outcome, stale=stale, time=time, truth=self.predator)

    # -- dynamics --------------------------------------------------------------------------------

    def reset(self, rng: np.random.Generator) -> Observation:
        """Start an episode: the prey at the start, the predator by its spawn rule."""
        self._stream = stream(rng)
        self.prey = int(self.problem.world.start)
        self.steps = 0
        self.outcome = None
        self.predator_state[:] = 0
        self.model.spawn(self.w, self.model.params, self.prey, self._stream, self.predator_state)
        self._started = True
        if self.is_captured():
            self.outcome = "capture"
        return self.observe()

    def move_prey(self, cell: int) -> str | None:
        """Move the prey to ``cell``, then check goal and capture; the outcome if the episode ended."""
        self._check_running()
        cell = int(cell)
        if cell not in self.legal_moves():
            raise InvalidMove(
                f"step {self.steps}: the planner moved the prey from cell {self.prey} to cell {cell}, which is "
                f"neither its cell nor a free neighbour (legal: {', '.join(map(str, self.legal_moves()))})")
        self.prey = cell
        self.steps += 1
        if cell == self.goal:
            self.outcome = "goal"
        elif self.is_captured():
            self.outcome = "capture"
        return self.outcome

    def move_predator(self, substeps: int | None = None) -> str | None:
        """The predator's turn: ``substeps`` sub-steps (default: drawn by its ``moves`` kernel)."""
        self._check_running()
        m = self.model
        k = m.moves(m.params, self._stream) if substeps is None else int(substeps)
        for _ in range(k):
            m.step(self.w, m.params, self.predator_state, self.prey, self._stream)
            if self.is_captured():
                self.outcome = "capture"
                return self.outcome
        return None

    def end_step(self) -> str | None:
        """Close a prey step: a timeout when the step limit is reached and the episode goes on."""
        if self.outcome is None and self.steps >= self.max_steps:
            self.outcome = "timeout"
        return self.outcome

    def step(self, cell: int) -> Observation:
        """One lockstep step for the decision ``cell``; the observation at which the next decision is due."""
        if self.move_prey(cell) is None:
            self.move_predator()
        self.end_step()
        return self.observe()

    def _check_running(self) -> None:
        if not self._started:
            raise EpisodeOver("no episode has been started (call reset first)")
        if self.outcome is not None:
            raise EpisodeOver(f"the episode already ended ({self.outcome}) at step {self.steps}")
