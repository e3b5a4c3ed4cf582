"""Batched numba kernels shared by the belief filters: the predator model applied to many states.

:func:`kernels_for` compiles the batch loops around a predator model's own kernels, so the filters
never know its rules. The loops are closures over the model's kernels rather than functions taking
them as arguments: numba keys a cached function by its argument types, and a dispatcher's type is
tied to one process's dispatcher object, so a cached first-class-function kernel never hits the
cache and its index cannot be rewritten once an old entry's dispatcher is gone. Closures are
compiled once per process and model (about a second), the models' kernels themselves stay cached.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numba
import numpy as np

from hexplan.rules import captured


@numba.njit(cache=True)
def place_everywhere(w, params, cell, prey, rng, state):
    """Fallback ``place`` for predator models without one: every element of the state is ``cell``."""
    for i in range(state.shape[0]):
        state[i] = cell


@numba.njit(cache=True)
def consistent(w, cell, prey, seen, condition, code, radius, los):
    """Whether a predator at ``cell`` fits what the prey at ``prey`` saw, the episode going on.

    Not a capture; and, when ``condition`` (the observation is fresh): at ``seen`` if the prey saw the
    predator, else out of the prey's sight.
    """
    if captured(w, prey, cell, code, radius, los):
        return False
    if not condition:
        return True
    if seen >= 0:
        return cell == seen
    return not w.visible[prey, cell]


class Kernels(NamedTuple):
    """The batch loops for one predator model (see :func:`kernels_for`)."""

    spawn_many: Any
    place_many: Any
    propagate: Any
    turn_outcomes: Any


# keyed by the kernels' ids; the value keeps them alive so that an id is never reused for another
_compiled: dict[tuple[int, ...], tuple[Kernels, tuple[Any, ...]]] = {}


def kernels_for(model) -> Kernels:
    """The batch loops around ``model``'s kernels (a :class:`hexplan.PredatorModel`), compiled once."""
    place = model.place or place_everywhere
    key = tuple(id(k) for k in (model.spawn, model.step, model.moves, place))
    hit = _compiled.get(key)
    if hit is not None:
        return hit[0]
    spawn, step, moves = model.spawn, model.step, model.moves

    @numba.njit
    def spawn_many(w, params, prey, rng, states):
        """``spawn`` into every row of ``states``."""
        for i in range(states.shape[0]):
            spawn(w, params, prey, rng, states[i])

    @numba.njit
    def place_many(w, params, cells, prey, rng, states):
        """``place`` row ``i`` of ``states`` at ``cells[i]``."""
        for i in range(states.shape[0]):
            place(w, params, cells[i], prey, rng, states[i])

    @numba.njit
    def propagate(w, params, states, prey, seen, advance, condition, code, radius, los, rng, alive):
        """Advance every state by one predator turn and flag those consistent with the observation.

        The prey has just moved to ``prey``. A state is rejected when the prey's move put it within reach
        (a capture), when any of its ``moves`` sub-steps catches the prey, or when it ends inconsistent
        with what was seen (:func:`consistent`). ``advance=False`` only checks. Returns the survivors.
        """
        kept = 0
        for i in range(states.shape[0]):
            s = states[i]
            ok = not captured(w, prey, s[0], code, radius, los)
            if ok and advance:
                k = moves(params, rng)
                for _ in range(k):
                    step(w, params, s, prey, rng)
                    if captured(w, prey, s[0], code, radius, los):
                        ok = False
                        break
            if ok:
                ok = consistent(w, s[0], prey, seen, condition, code, radius, los)
            alive[i] = ok
            if ok:
                kept += 1
        return kept

    @numba.njit
    def turn_outcomes(w, params, cells, prey, state_size, code, radius, los, rng, ends):
        """Sampled end cells of one predator turn from each of ``cells``, the prey (just moved) at ``prey``.

        ``ends[i, m]``: where the m-th sample from a plausible state at ``cells[i]`` (``place``) ends after
        its ``moves`` sub-steps, or -1 when the prey's move or a sub-step is a capture. Returns the largest
        number of sub-steps drawn.
        """
        state = np.zeros(state_size, dtype=np.int32)
        most = 0
        for i in range(cells.shape[0]):
            c = cells[i]
            caught_at_start = captured(w, prey, c, code, radius, los)
            for m in range(ends.shape[1]):
                if caught_at_start:
                    ends[i, m] = -1
                    continue
                place(w, params, c, prey, rng, state)
                k = moves(params, rng)
                if k > most:
                    most = k
                out = c
                for _ in range(k):
                    step(w, params, state, prey, rng)
                    out = state[0]
                    if captured(w, prey, out, code, radius, los):
                        out = -1
                        break
                ends[i, m] = out
        return most

    kernels = Kernels(spawn_many, place_many, propagate, turn_outcomes)
    _compiled[key] = (kernels, (model.spawn, model.step, model.moves, place))
    return kernels
