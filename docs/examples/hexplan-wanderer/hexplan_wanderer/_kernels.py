"""The wanderer's kernels: ``state[0]`` is its cell (``state_size`` 1). ``params``: [speed, stay]."""

import numba
import numpy as np

from hexplan.rng import integer, uniform

SPEED, STAY = 0, 1


@numba.njit(cache=True)
def spawn(w, params, prey, rng, state):
    cells = w.spawn_cells if w.spawn_cells.shape[0] > 0 else w.free_cells
    state[0] = cells[integer(rng, cells.shape[0])]


@numba.njit(cache=True)
def moves(params, rng):
    whole = int(params[SPEED])
    return whole + (1 if uniform(rng) < params[SPEED] - whole else 0)


@numba.njit(cache=True)
def step(w, params, state, prey, rng):
    cell = state[0]
    if prey >= 0 and w.visible[cell, prey]:
        nxt = w.next_hop[cell, prey]
    elif params[STAY] > 0.0 and uniform(rng) < params[STAY]:
        return 0
    else:
        free = 0
        for k in range(6):
            if w.neighbours[cell, k] >= 0:
                free += 1
        if free == 0:
            return 0
        pick = integer(rng, free)
        nxt = -1
        for k in range(6):
            if w.neighbours[cell, k] >= 0:
                if pick == 0:
                    nxt = w.neighbours[cell, k]
                    break
                pick -= 1
    if nxt < 0 or nxt == cell:
        return 0
    state[0] = nxt
    return 1


@numba.njit(cache=True)
def place(w, params, cell, prey, rng, state):
    state[0] = cell
