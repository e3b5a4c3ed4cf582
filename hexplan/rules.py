"""Rules of the game shared by the simulator, the planners and the filters, as numba kernels.

Capture (see :class:`hexplan.arena.model.CaptureRule`): ``same-cell``, or centres within ``radius``
cell spacings, with the predator seeing the prey when ``line_of_sight``. :func:`captured` (numba) lives in
:mod:`hexplan._rules_kernels` and is imported on first use, so that this module loads without numba.
"""

from __future__ import annotations

import numpy as np

from hexplan._capture_codes import RADIUS, SAME_CELL
from hexplan.arena.model import CaptureRule

__all__ = ["RADIUS", "SAME_CELL", "capture_args", "capture_mask", "captured", "captured_at"]


def capture_args(rule: CaptureRule) -> tuple[int, float, bool]:
    """A capture rule as kernel arguments ``(code, radius, line_of_sight)``."""
    return (SAME_CELL if rule.rule == "same-cell" else RADIUS), float(rule.radius), bool(rule.line_of_sight)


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


def __getattr__(name: str):
    if name in ("captured", "captured_at"):
        from hexplan import _rules_kernels

        return getattr(_rules_kernels, name)
    raise AttributeError(f"module 'hexplan.rules' has no attribute {name!r}")
