"""The capture kernel of :mod:`hexplan.rules`, imported on first use."""

from __future__ import annotations

import numba

from hexplan._capture_codes import SAME_CELL
from hexplan._numba_cache import install as _guard_numba_cache

_guard_numba_cache()  # before any cached kernel loads (a broken or shared numba cache never crashes a run)


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def captured(w, prey, predator, code, radius, line_of_sight):
    """Whether a predator at ``predator`` catches a prey at ``prey`` (``w``: WorldArrays, or any tuple
    with its ``positions`` and ``visible``)."""
    return captured_at(w.positions, w.visible, prey, predator, code, radius, line_of_sight)


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def captured_at(positions, visible, prey, predator, code, radius, line_of_sight):
    """:func:`captured` given the world's two arrays it reads: for loops that call it every step (a
    call, inlined or not, pays a reference-count call per array it receives; the world holds eleven)."""
    if predator < 0:
        return False
    if prey == predator:
        return True
    if code == SAME_CELL:
        return False
    dx = positions[prey, 0] - positions[predator, 0]
    dy = positions[prey, 1] - positions[predator, 1]
    # strictly within the radius, with a tolerance so that 2.5 spacings exactly is not a coin toss
    if dx * dx + dy * dy >= radius * radius - 1e-9:
        return False
    return (not line_of_sight) or visible[predator, prey]
