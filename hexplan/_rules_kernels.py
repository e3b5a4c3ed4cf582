"""The capture kernel of :mod:`hexplan.rules`, imported on first use."""

from __future__ import annotations

import numba

from hexplan.rules import SAME_CELL


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def captured(w, prey, predator, code, radius, line_of_sight):
    """Whether a predator at ``predator`` catches a prey at ``prey`` (``w``: WorldArrays)."""
    if predator < 0:
        return False
    if prey == predator:
        return True
    if code == SAME_CELL:
        return False
    dx = w.positions[prey, 0] - w.positions[predator, 0]
    dy = w.positions[prey, 1] - w.positions[predator, 1]
    # strictly within the radius, with a tolerance so that 2.5 spacings exactly is not a coin toss
    if dx * dx + dy * dy >= radius * radius - 1e-9:
        return False
    return (not line_of_sight) or w.visible[predator, prey]
