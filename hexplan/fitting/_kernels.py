"""Kernel template: the likelihood of a recorded predator track under a predator model's own kernels.

Bound to a :class:`hexplan.PredatorModel` by :func:`hexplan.fitting.likelihood.kernels_for`
(:func:`hexplan.kernels.bind`). The estimate is a sequential Monte-Carlo (bootstrap particle) filter:
the predator's hidden state (for ``reactive``: its destination and whether it pursues) is carried by
``n`` particles; each recorded transition plays one predator turn of every particle with the model's
``moves`` and ``step`` and keeps those that end where the track says. The mean of the kept fraction over
transitions is an unbiased estimate of the track's likelihood; its log, summed, is what the fit uses.
Nothing here knows which predator it runs: any plugin's kernels fit the same way.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hexplan.kernels import slot
from hexplan.rng import integer
from hexplan.rules import captured

predator_spawn = slot("PredatorModel.spawn")
predator_step = slot("PredatorModel.step")
predator_moves = slot("PredatorModel.moves")
predator_place = slot("PredatorModel.place, or hexplan.fitting.likelihood.place_everywhere")

#: Observation codes of a transition's end, beside a cell id (>= 0): the prey did not see the predator.
UNSEEN = -1


@numba.njit(cache=True)
def _fits(w, cell, observed, prey, full):
    # full track: the recorded cell; the prey's view: the cell it saw, else any cell it could not see
    if full or observed >= 0:
        return cell == observed
    return not w.visible[prey, cell]


@numba.njit(cache=True)
def track_loglik(w, params, prey, observed, full, n, floor, code, radius, los, rng, states, scratch):
    """Log-likelihood of one track, and the number of its transitions that no particle explained.

    ``prey[t]`` and ``observed[t]`` are the prey's cell and the predator's recorded cell (or
    :data:`UNSEEN`) after prey step ``t``; transition ``t`` is the prey's move to ``prey[t + 1]`` followed by
    one predator turn from the state at ``t``. ``full``: ``observed`` is the whole track (the habitat's
    tracker saw both animals); else only what the prey saw. A transition no particle explains adds
    ``log(floor / n)`` (``floor`` = 0.5: the usual half-count for an estimated zero frequency), and the
    particles are placed again at the recorded cell. ``states``/``scratch``: ``(n, state_size)`` int32.
    """
    # the first state: placed at the recorded cell, or spawned out of the prey's sight
    for i in range(n):
        if full or observed[0] >= 0:
            predator_place(w, params, np.int64(observed[0]), prey[0], rng, states[i])
        else:
            for _ in range(100):
                predator_spawn(w, params, prey[0], rng, states[i])
                if not w.visible[prey[0], states[i, 0]]:
                    break
    total = 0.0
    missed = 0
    for t in range(prey.shape[0] - 1):
        p = prey[t + 1]
        kept = 0
        for i in range(n):
            s = scratch[kept]
            s[:] = states[i]
            ok = not captured(w, p, s[0], code, radius, los)
            if ok:
                k = predator_moves(params, rng)
                for _ in range(k):
                    predator_step(w, params, s, p, rng)
                    if captured(w, p, s[0], code, radius, los):
                        ok = False
                        break
            if ok and _fits(w, s[0], observed[t + 1], p, full):
                kept += 1
        if kept == 0:
            missed += 1
            total += math.log(floor / n)
            for i in range(n):
                if full or observed[t + 1] >= 0:
                    predator_place(w, params, np.int64(observed[t + 1]), p, rng, states[i])
                else:
                    free = w.free_cells
                    c = free[integer(rng, free.shape[0])]
                    for _ in range(1000):
                        if not w.visible[p, c]:
                            break
                        c = free[integer(rng, free.shape[0])]
                    predator_place(w, params, np.int64(c), p, rng, states[i])
            continue
        total += math.log(kept / n)
        for i in range(n):  # resample the survivors back to n
            states[i, :] = scratch[integer(rng, kept)]
    return total, missed
