"""The ``reactive`` predator: the paper's Algorithm 1, with the lab's 2022 variants as parameters.

If it sees the prey it heads to the last cell where it saw it; otherwise to a random destination,
drawn from the destination candidates that it cannot see (``destinations: hidden``, the paper) or that
it can see (``visible``, the lab's 2022 simulator), and a new one each time it arrives. With
probability ``randomness`` a sub-step is a random move instead; ``speed`` is in cells per prey step,
its fractional part the probability of one more cell. All rules come from the arena's ``predator:``
section (see :class:`hexplan.arena.model.PredatorRule`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from hexplan import PredatorModel, hookimpl
from hexplan.rng import integer, uniform

HIDDEN, VISIBLE = 0, 1
# params layout
SPEED, RANDOMNESS, DESTINATIONS, TRIES = 0, 1, 2, 3


@dataclass(frozen=True)
class ReactiveParams:
    """``tries``: rejection-sampling attempts for a destination before any candidate is accepted."""

    tries: int = 64


@numba.njit(cache=True)
def spawn(w, params, prey, rng, state):
    cells = w.spawn_cells if w.spawn_cells.shape[0] > 0 else w.free_cells
    c = cells[integer(rng, cells.shape[0])]
    state[0] = c
    state[1] = c


@numba.njit(cache=True)
def moves(params, rng):
    speed = params[SPEED]
    whole = int(speed)
    return whole + (1 if uniform(rng) < speed - whole else 0)


@numba.njit(cache=True)
def pick_destination(w, params, cell, rng):
    cands = w.destination_cells
    n = cands.shape[0]
    want_visible = params[DESTINATIONS] == VISIBLE
    for _ in range(int(params[TRIES])):
        d = cands[integer(rng, n)]
        if d != cell and w.visible[cell, d] == want_visible:
            return d
    # few cells qualify: scan them all, then give up to any candidate
    count = 0
    for i in range(n):
        d = cands[i]
        if d != cell and w.visible[cell, d] == want_visible:
            count += 1
    if count == 0:
        return cands[integer(rng, n)]
    k = integer(rng, count)
    for i in range(n):
        d = cands[i]
        if d != cell and w.visible[cell, d] == want_visible:
            if k == 0:
                return d
            k -= 1
    return cell


@numba.njit(cache=True)
def step(w, params, state, prey, rng):
    cell = state[0]
    if prey >= 0 and w.visible[cell, prey]:
        state[1] = prey
    elif state[1] == cell or state[1] < 0 or w.distance[cell, state[1]] < 0:
        state[1] = pick_destination(w, params, cell, rng)
    if params[RANDOMNESS] > 0.0 and uniform(rng) < params[RANDOMNESS]:
        nxt = w.neighbours[cell, integer(rng, 6)]
        if nxt < 0:
            return 0  # a random move into a wall: the robot stays
    else:
        nxt = w.next_hop[cell, state[1]]
        if nxt < 0 or nxt == cell:
            return 0
    state[0] = nxt
    return 1


def build(arena, params: ReactiveParams) -> PredatorModel:
    """The reactive predator for ``arena``'s ``predator:`` rules."""
    rule = arena.predator
    p = np.array([rule.speed, rule.randomness, VISIBLE if rule.destinations == "visible" else HIDDEN, params.tries], dtype=np.float64)
    return PredatorModel(name="reactive", params=p, state_size=2, spawn=spawn, step=step, moves=moves)


@hookimpl
def register_predators(register):
    register("reactive", build, params=ReactiveParams, help="The paper's robot: pursue when seen, else wander to random (hidden or visible) cells.")
