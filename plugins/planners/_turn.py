"""Kernel template: one episode step and the shortest-path rollout, calling the predator's kernels.

Bound to a :class:`hexplan.PredatorModel`'s ``step`` and ``moves`` by
:func:`hexplan_plugins.planners._search.turn_kernels` (:func:`hexplan.kernels.bind`), so that these
and every search that calls them are cached on disk. The turn order is the episode engine's: the prey
moves (reaching the goal ends the episode, then capture is checked), then the predator takes
``moves()`` sub-steps with a capture check after each.
"""

from __future__ import annotations

import numba
import numpy as np

from hexplan.kernels import slot
from hexplan.rules import captured_at
from hexplan.world.routes import path_next
from hexplan_plugins.planners._search import CAPTURE, GOAL, ONGOING, end_value, step_reward

predator_step = slot("PredatorModel.step")
predator_moves = slot("PredatorModel.moves")


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def play_step(w, pparams, state, prey, nxt, code, radius, los, rng):
    """One episode step: the prey goes ``prey -> nxt``, then the predator's sub-steps.

    Returns ``GOAL``, ``CAPTURE`` or ``ONGOING``; ``state`` is advanced in place.
    """
    if nxt == w.goal:
        return GOAL
    # the capture rule is given the two arrays it reads, not the world (a reference count per array)
    positions, visible = w.positions, w.visible
    if captured_at(positions, visible, nxt, state[0], code, radius, los):
        return CAPTURE
    k = predator_moves(pparams, rng)
    for _ in range(k):
        predator_step(w, pparams, state, np.int64(nxt), rng)
        if captured_at(positions, visible, nxt, state[0], code, radius, los):
            return CAPTURE
    return ONGOING


@numba.njit(cache=True, no_cfunc_wrapper=True, no_cpython_wrapper=True)
def goal_rollout(w, pparams, state, prey, steps, code, radius, los, rewards, rng):
    """Discounted return of walking the shortest path to the goal for at most ``steps`` steps (the
    horizon: then its end value is added, :func:`~hexplan_plugins.planners._search.end_value`)."""
    total = 0.0
    g = 1.0
    for _ in range(steps):
        nxt = path_next(w, prey, w.goal)
        if nxt < 0:
            nxt = prey
        out = play_step(w, pparams, state, prey, np.int64(nxt), code, radius, los, rng)
        total += step_reward(out, g, rewards)
        if out != ONGOING:
            return total
        g *= rewards[1]
        prey = nxt
    return total + g * end_value(w, prey, rewards)
