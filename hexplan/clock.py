"""How the predator's time passes against the prey's: the one rule of lockstep and of every clocked world.

**Lockstep** (:mod:`hexplan.simulation`, and the kernels that simulate a turn: the gym's, the planners'
and the filters'): each prey step is followed by the predator's *turn*, ``moves()`` sub-steps of its
``step`` kernel, capture checked after each.

**On a clock** (``sim-realtime`` and the rig emulator through
:class:`hexplan_plugins.transports._clock.ClockedWorld`, the fake habitat, anything built on
:class:`PredatorClock`): the prey steps every ``period`` seconds, and the same turns are played in
time. The turn that follows prey step ``k`` (at ``k * period`` since the episode began) draws its
``n = moves()`` and takes its sub-steps at ``(k + i / n) * period``, ``i = 0 .. n - 1``: the first at
the prey's instant, after it (the prey moves first, as in lockstep), the others spread evenly over the
period, so that every turn is over before the next prey step.

So a clocked world plays lockstep's turns whatever form the predator's kernels take, and the clock
reads no speed. With the ``reactive`` predator's sub-step form (``moves()`` draws the number of hops
from the speed; each ``step`` is one hop) and its turn form (``moves()`` is a fixed number of sub-steps
and the turn's first ``step`` draws the hops; with ``capture.checked: turn`` one ``step`` plays the
whole turn) alike, the predator moves with the same probabilities in each prey step as in lockstep.
Why not ``period / speed``, a sub-step at a constant rate: in the turn form the speed is already
inside the turn, and a clock that also paced the turns by it applied the speed twice (issue 19: under
``cellworld-2022`` at speed 0.4 the robot changed cell on 0.167 of prey steps against 0.432 in
lockstep); and even in the sub-step form a fixed rate makes the hops of successive prey steps
depend on each other (at 0.4: never two prey steps running), which lockstep's independent draws do not.
"""

from __future__ import annotations

import math

import numpy as np

from hexplan.components import PredatorModel


class PredatorClock:
    """When the predator's sub-steps fall in world time, turn by turn (see the module docstring).

    Driven as an event source: :attr:`due` is the world time of its next event, :meth:`take` plays it.
    An event is either the start of a turn (its sub-steps are drawn then, with the model's ``moves``
    kernel on the episode's stream) or one sub-step, which the caller plays with the model's ``step``::

        clock.reset(stream)
        while clock.due <= t:
            if clock.take():
                model.step(w, model.params, state, prey, stream)

    A turn starts at the prey step's instant; a caller that also steps the prey plays the prey first
    when the two are due at the same time (:class:`~hexplan_plugins.transports._clock.ClockedWorld`).
    """

    def __init__(self, model: PredatorModel, period: float):
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"the prey's step period must be a positive number of seconds, got {period!r}")
        self.model = model
        self.period = float(period)
        self.reset(np.zeros(2, dtype=np.uint64))

    def reset(self, stream: np.ndarray, origin: float = 0.0) -> None:
        """A new episode beginning at world time ``origin``, its draws from ``stream`` (a :mod:`hexplan.rng`
        stream, the one the predator's kernels use): the first turn follows the first prey step."""
        self.stream = stream
        self.origin = float(origin)
        self.turn = 0       # the turn under way: turn k follows prey step k (0: none yet)
        self.substeps = 0   # how many sub-steps it takes (drawn when it starts)
        self.taken = 0      # how many of them were played

    @property
    def due(self) -> float:
        """World time of the next event: the turn's next sub-step, else the next turn's start."""
        if self.taken < self.substeps:
            return self.origin + (self.turn + self.taken / self.substeps) * self.period
        return self.origin + (self.turn + 1) * self.period

    @property
    def slot(self) -> float:
        """World seconds between the sub-steps of the turn under way (the period when it has none)."""
        return self.period / self.substeps if self.substeps > 0 else self.period

    def take(self) -> bool:
        """Play the event that is due: True for a sub-step (the caller calls ``step`` once), False for
        the start of a turn (its sub-steps drawn; the first, if any, is then due at the same instant)."""
        if self.taken < self.substeps:
            self.taken += 1
            return True
        self.turn += 1
        self.substeps = int(self.model.moves(self.model.params, self.stream))
        self.taken = 0
        return False

    def turn_ends(self) -> float:
        """World time at which the turn under way is over (the next turn's start)."""
        return self.origin + (self.turn + 1) * self.period
