"""Summary statistics of episodes: Wilson score intervals and percentiles."""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (Wilson 1927); ``(0, 1)`` when ``trials == 0``.

    Unlike the normal approximation it stays within [0, 1] and is sensible at 0 and ``trials``
    successes, which small survival experiments often hit.
    """
    if trials <= 0:
        return 0.0, 1.0
    if not 0 <= successes <= trials:
        raise ValueError(f"successes must be within [0, {trials}], got {successes}")
    z = _normal_quantile(0.5 + confidence / 2.0)
    p = successes / trials
    z2n = z * z / trials
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z * math.sqrt(p * (1.0 - p) / trials + z2n / (4.0 * trials)) / (1.0 + z2n)
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == trials else min(1.0, centre + half)
    return lo, hi


def _normal_quantile(q: float) -> float:
    """Inverse standard normal CDF (bisection on erf: exact enough, no scipy import on the CLI path)."""
    lo, hi = -10.0, 10.0
    for _ in range(100):
        mid = (lo + hi) / 2.0
        if 0.5 * (1.0 + math.erf(mid / math.sqrt(2.0))) < q:
            lo = mid
        else:
            hi = mid
    return (lo + hi) / 2.0


def percentile(values: Iterable[float], q: float) -> float | None:
    """The ``q``-th percentile (0-100, linear interpolation); ``None`` for no values."""
    arr = np.asarray(list(values), dtype=np.float64)
    if arr.size == 0:
        return None
    return float(np.percentile(arr, q))
