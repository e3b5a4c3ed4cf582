"""Batched numba kernels shared by the belief filters: the predator model applied to many states.

:func:`kernels_for` binds the batch loops (the template :mod:`hexplan_plugins.filters._batch`) to a
predator model's own kernels with :func:`hexplan.kernels.bind`, so the filters never know its rules
and the loops are compiled once, then loaded from numba's disk cache by later processes. A compile
or a load must never land inside an episode (a real-time world does not wait), so :func:`warm_up`
runs every loop once on a world at the filters' construction: after it, an episode calls only loops
already compiled for the exact argument types the filters pass.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numba
import numpy as np

from hexplan.kernels import bind
from hexplan.rng import generator_below, integer
from hexplan.rules import captured
from hexplan.views import borrowed


class Sight(NamedTuple):
    """What :func:`hexplan.rules.captured` and :func:`consistent` read of a world, as a kernel argument.

    Defined here, in an importable module, not in a bound template: numba's disk cache of ``captured``
    records the argument types it was compiled for, and a later process must be able to import them.
    """

    positions: np.ndarray
    visible: np.ndarray


@numba.njit(cache=True, no_cfunc_wrapper=True)
def place_everywhere(w, params, cell, prey, rng, state):
    """Fallback ``place`` for predator models without one: every element of the state is ``cell``."""
    for i in range(state.shape[0]):
        state[i] = cell


@numba.njit(cache=True)
def gather_rows(states, rows, scratch):
    """``states[:] = states[rows]`` (``scratch``: a buffer of ``states``' shape): numpy's fancy indexing of
    rows of a few int32 columns is slow (1.2 ms for 100,000 rows of two, ten times one int64 column)."""
    for i in range(rows.shape[0]):
        r = rows[i]
        for k in range(states.shape[1]):
            scratch[i, k] = states[r, k]
    _copy_back(states, scratch, rows.shape[0])


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _copy_back(states, scratch, n):
    """``states[:n] = scratch[:n]``: the gathered rows, written over the originals once all are read."""
    for i in range(n):
        for k in range(states.shape[1]):
            states[i, k] = scratch[i, k]


@numba.njit(cache=True)
def resample(states, alive, kept, rng, scratch, survivors):
    """Rows of ``states`` drawn uniformly, with replacement, from the ``kept`` rows that ``alive`` flags,
    with the kernel stream ``rng`` (``scratch``: a buffer of ``states``' shape, ``survivors``: of its length)."""
    states, alive, rng, scratch, survivors = borrowed(states), borrowed(alive), borrowed(rng), borrowed(scratch), borrowed(survivors)
    j = 0
    for i in range(alive.shape[0]):
        if alive[i]:
            survivors[j] = i
            j += 1
    for i in range(states.shape[0]):
        r = survivors[integer(rng, kept)]
        for k in range(states.shape[1]):
            scratch[i, k] = states[r, k]
    _copy_back(states, scratch, states.shape[0])


@numba.njit(cache=True)
def sample_rows(states, count, source, out):
    """``out[:] = states[rng.integers(0, count, size=len(out))]`` for the Generator whose bit generator
    ``source`` gives (:func:`hexplan.rng.generator_source`): the same rows and the same draws, without
    the ~6 us of Python-level checks a call of ``integers`` costs."""
    for i in range(out.shape[0]):
        r = generator_below(source, count)
        for k in range(states.shape[1]):
            out[i, k] = states[r, k]


@numba.njit(cache=True)
def no_table_turns(table, params, states, prey, rng, stop, alive):
    """The ``table_turns`` of predator models without one: never called (their table is empty)."""


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)  # a leaf: no compile of its own
def consistent(w, cell, prey, seen, condition, code, radius, los):
    """Whether a predator at ``cell`` fits what the prey at ``prey`` saw, the episode going on.

    ``w``: the world's arrays, or any tuple with its ``positions`` and ``visible``.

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


#: The table of a predator model without one (:attr:`Kernels.propagate` then calls its ``step``).
NO_TABLE = np.zeros(0, dtype=np.int32)


def model_table(model, w) -> np.ndarray:
    """``model``'s :attr:`~hexplan.PredatorModel.table` for world ``w`` as ``propagate`` takes it
    (:data:`NO_TABLE` when it has none, or none for this world)."""
    if model.table is None or model.table_turns is None:
        return NO_TABLE
    table = model.table(model, w)
    if table is None:
        return NO_TABLE
    table = np.ascontiguousarray(table)
    if table.dtype != np.int32 or table.ndim != 1:
        raise TypeError(f"predator model {model.name!r}: table() must return a 1-D int32 array or None, got "
                        f"{table.dtype}[{table.ndim}-D]")
    return table


class Kernels(NamedTuple):
    """The batch loops for one predator model (see :func:`kernels_for`).

    ``propagate(w, params, states, prey, seen, advance, condition, code, radius, los, rng, alive, table)``
    advances every state by one predator turn and flags those consistent with the observation (returns
    the survivors): with the model's ``table_turns`` when ``table`` is not empty, else with its ``step``.
    It picks one of two kernels in Python (``propagate_steps``, ``propagate_table``), so that a filter
    compiles only the one it calls.
    """

    spawn_many: Any
    place_many: Any
    propagate_steps: Any
    propagate_table: Any
    turn_outcomes: Any
    replay: Any

    def propagate(self, w, params, states, prey, seen, advance, condition, code, radius, los, rng, alive, table):
        if table.shape[0] > 0:
            return self.propagate_table(w, params, states, prey, seen, advance, condition, code, radius, los, rng, alive,
                                        table)
        return self.propagate_steps(w, params, states, prey, seen, advance, condition, code, radius, los, rng, alive)


def kernels_for(model) -> Kernels:
    """The batch loops around ``model``'s kernels (a :class:`hexplan.PredatorModel`), compiled once.

    They are the template :mod:`hexplan_plugins.filters._batch` bound to the model's kernels (see
    :func:`hexplan.kernels.bind`): cached on disk when the kernels are importable module functions.
    """
    from hexplan_plugins.filters import _batch

    bound = bind(_batch, predator_spawn=model.spawn, predator_step=model.step, predator_moves=model.moves,
                 predator_place=model.place or place_everywhere,
                 predator_table_turns=model.table_turns or no_table_turns)
    batch = model.batch_place(model) if model.batch_place is not None else None
    return Kernels(bound.spawn_many, batch or bound.place_many, bound.propagate, bound.propagate_table, bound.turn_outcomes,
                   bound.replay)


def warm_up(kernels: Kernels, w, params: np.ndarray, state_size: int, capture: tuple[int, float, bool],
            replay: bool = False, table: np.ndarray | None = None,
            loops: tuple[str, ...] = ("spawn_many", "place_many", "propagate", "turn_outcomes")) -> None:
    """Compile every loop of ``kernels`` for world ``w`` now, with the argument types filters pass.

    The types are the filters' own (Python ``int``/``bool``/``float`` scalars, C-contiguous int32 state
    arrays, a uint64[2] stream); a world whose arrays differ in read-only flags or dtypes gets its own
    specialisation here, not in its first episode. Cheap when already compiled (one call each).
    ``replay``: also the lab's history refill (only the particle filter's ``lab-2022`` updates call it).
    ``table``: the predator model's table for ``w`` (:func:`model_table`), whose turns are warmed up too.
    ``loops``: the others a filter calls (each is a compile of the predator's kernels around it: a first
    run compiles only those its filter needs).
    """
    code, radius, los = int(capture[0]), float(capture[1]), bool(capture[2])
    rng = np.ones(2, dtype=np.uint64)
    cell = int(w.free_cells[0]) if w.free_cells.shape[0] else 0
    states = np.zeros((1, int(state_size)), dtype=np.int32)
    if "spawn_many" in loops:
        kernels.spawn_many(w, params, cell, rng, states)
    if "place_many" in loops:
        kernels.place_many(w, params, np.array([cell], dtype=np.int32), cell, rng, states)
    if "propagate" in loops:
        # only the loop this filter calls: a table's (whose survivors are resampled with the kernel
        # stream) or the steps' (whose survivors are gathered)
        alive = np.zeros(1, dtype=np.bool_)
        tabled = table is not None and table.shape[0] > 0
        for advance in (False, True):
            kernels.propagate(w, params, states, cell, -1, advance, True, code, radius, los, rng, alive,
                              table if tabled else NO_TABLE)
        if tabled:
            resample(states, np.ones(1, dtype=np.bool_), 1, rng, states.copy(), np.zeros(1, dtype=np.int64))
        else:
            gather_rows(states, np.zeros(1, dtype=np.int64), states.copy())
    if "turn_outcomes" in loops:
        kernels.turn_outcomes(w, params, np.array([cell], dtype=np.int32), cell, int(state_size), code, radius, los, rng,
                              np.zeros((1, 1), dtype=np.int32))
    if replay:
        kernels.replay(w, params, states[0].copy(), True, cell, np.zeros(1, dtype=np.int32), code, radius, los, rng,
                       states, 0, 1)


def signatures(kernels: Kernels) -> int:
    """How many specialisations the loops of ``kernels`` hold (a compile adds one: tests use it)."""
    return sum(len(k.signatures) for k in kernels)
