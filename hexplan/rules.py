"""Rules of the game shared by the simulator, the planners and the filters, as numba kernels.

Capture (see :class:`hexplan.arena.model.CaptureRule`): ``same-cell``, or centres within ``radius``
cell spacings, with the predator seeing the prey when ``line_of_sight``.
"""

from __future__ import annotations

import numba
import numpy as np

from hexplan.arena.model import CaptureRule

SAME_CELL = 0
RADIUS = 1


def capture_args(rule: CaptureRule) -> tuple[int, float, bool]:
    """A capture rule as kernel arguments ``(code, radius, line_of_sight)``."""
    return (SAME_CELL if rule.rule == "same-cell" else RADIUS), float(rule.radius), bool(rule.line_of_sight)


@numba.njit(cache=True)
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


def capture_mask(w, prey: int, code: int, radius: float, line_of_sight: bool) -> np.ndarray:
    """``(N,)`` bool: predator cells from which a prey at ``prey`` is caught (vectorised, for filters)."""
    if code == SAME_CELL:
        m = np.zeros(len(w.positions), dtype=bool)
        m[prey] = True
        return m
    d2 = ((w.positions - w.positions[prey]) ** 2).sum(axis=1)
    m = d2 < radius * radius - 1e-9
    if line_of_sight:
        m &= w.visible[prey]
    m[prey] = True
    return m
