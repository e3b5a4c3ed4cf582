"""Kernel template: lockstep episodes of many arenas' worth of prey at once, in one numba call.

Bound to a :class:`hexplan.PredatorModel`'s ``spawn``, ``step`` and ``moves`` kernels by
:func:`hexplan.kernels.bind`. One step follows :class:`hexplan.simulation.LockstepWorld` rule for
rule and draws from the kernel stream in the same order (spawn at reset; then per step ``moves``
and each sub-step's ``step``), so an environment seeded like the ``sim`` transport plays the very
episode ``hexplan run`` plays; tests/test_gym_env.py holds the two to that.

Row ``i`` of every array is one environment: ``prey[i]``, ``state[i]`` (the predator's state),
``steps[i]``, ``streams[i]`` (its :mod:`hexplan.rng` stream), ``outcome[i]`` (:data:`ONGOING` ...),
and what its prey knows: ``seen[i]`` (the predator's cell, -1 unseen), ``last_seen[i]`` and
``since_seen[i]`` (-1 before the first sighting).
"""

from __future__ import annotations

import numba
import numpy as np

from hexplan.kernels import slot
from hexplan.rules import captured

predator_spawn = slot("PredatorModel.spawn")
predator_step = slot("PredatorModel.step")
predator_moves = slot("PredatorModel.moves")

ONGOING, GOAL, CAPTURE, TIMEOUT = 0, 1, 2, 3
STAY = 6  # the action after the six neighbour directions


@numba.njit(cache=True)
def observe(w, i, prey, state, seen, last_seen, since_seen):
    """The prey of row ``i`` looks: the predator's cell if the two cells see each other."""
    p = state[i, 0]
    if p >= 0 and w.visible[prey[i], p]:
        seen[i] = p
        last_seen[i] = p
        since_seen[i] = 0
    else:
        seen[i] = -1
        if last_seen[i] >= 0:
            since_seen[i] += 1


@numba.njit(cache=True)
def reset_row(w, pparams, code, radius, los, i, streams, prey, state, steps, outcome, seen, last_seen, since_seen):
    """Start row ``i``'s episode from its stream (already seeded): prey at the start, predator spawned."""
    prey[i] = w.start
    steps[i] = 0
    outcome[i] = ONGOING
    state[i, :] = 0
    predator_spawn(w, pparams, w.start, streams[i], state[i])
    if captured(w, prey[i], state[i, 0], code, radius, los):
        outcome[i] = CAPTURE
    last_seen[i] = -1
    since_seen[i] = -1
    observe(w, i, prey, state, seen, last_seen, since_seen)


@numba.njit(cache=True)
def step_row(w, pparams, code, radius, los, rewards, max_steps, i, action, streams, prey, state, steps, outcome,
             seen, last_seen, since_seen):
    """One lockstep step of row ``i`` for ``action`` (0-5: a neighbour direction, 6: stay).

    Returns ``(reward, invalid)``: the arena's step reward plus its goal or capture reward, and
    whether the action pointed at a wall or obstacle (the prey then stays, as ``hexplan run`` cannot
    express such a move). A row whose episode already ended (a capture at the spawn) only reports
    the capture again.
    """
    if outcome[i] != ONGOING:
        return rewards[2], False
    cell = prey[i]
    invalid = False
    nxt = cell
    if action != STAY:
        if action < 0 or action > 5 or w.neighbours[cell, action] < 0:
            invalid = True
        else:
            nxt = w.neighbours[cell, action]
    prey[i] = nxt
    steps[i] += 1
    if nxt == w.goal:
        outcome[i] = GOAL
    elif captured(w, nxt, state[i, 0], code, radius, los):
        outcome[i] = CAPTURE
    else:
        k = predator_moves(pparams, streams[i])
        for _ in range(k):
            predator_step(w, pparams, state[i], np.int64(nxt), streams[i])
            if captured(w, nxt, state[i, 0], code, radius, los):
                outcome[i] = CAPTURE
                break
    if outcome[i] == ONGOING and steps[i] >= max_steps:
        outcome[i] = TIMEOUT
    observe(w, i, prey, state, seen, last_seen, since_seen)
    r = rewards[0]
    if outcome[i] == GOAL:
        r += rewards[3]
    elif outcome[i] == CAPTURE:
        r += rewards[2]
    return r, invalid


@numba.njit(cache=True)
def step_rows(w, pparams, code, radius, los, rewards, max_steps, actions, restart, streams, prey, state, steps,
              outcome, seen, last_seen, since_seen, reward, invalid):
    """Every row at once: rows flagged in ``restart`` start a new episode (their action is ignored,
    gymnasium's next-step autoreset), the others take their step; ``reward``/``invalid`` are written."""
    for i in range(actions.shape[0]):
        if restart[i]:
            reset_row(w, pparams, code, radius, los, i, streams, prey, state, steps, outcome, seen, last_seen, since_seen)
            reward[i] = 0.0
            invalid[i] = False
        else:
            r, bad = step_row(w, pparams, code, radius, los, rewards, max_steps, i, actions[i], streams, prey, state,
                              steps, outcome, seen, last_seen, since_seen)
            reward[i] = r
            invalid[i] = bad
