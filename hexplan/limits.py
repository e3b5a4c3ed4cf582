"""Bounds on numbers that come from input (flags, ``--set``, transport options): finite and in range."""

from __future__ import annotations

import math
from typing import Any


def out_of_range(value: Any, low: float, high: float, *, exclude_low: bool = False) -> str | None:
    """Why ``value`` is not a finite number in ``[low, high]`` (``(low, high]`` with ``exclude_low``); ``None`` if it is.

    NaN compares false with everything, so a check written ``v < 0`` lets it through; infinities
    overflow timers (``threading.Condition.wait``) and sleeps. Both are refused here.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"expected a number, got {value!r}"
    if not math.isfinite(value):
        return f"expected a finite number, got {value}"
    if value < low or value > high or (exclude_low and value == low):
        interval = f"{'(' if exclude_low else '['}{low:g}, {high:g}]"
        return f"must be within {interval}, got {value:g}"
    return None
