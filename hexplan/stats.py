"""Summary statistics of episodes: Wilson score intervals, percentiles, paired tests and Holm's correction.

Episodes of two planners (or two settings) played from the same seeds are *paired*: the comparison is
made episode by episode, on the pairs whose outcomes differ (:func:`paired_proportions`), never as if
the two samples were independent. A table of many such comparisons reports each raw p-value beside
its Holm-adjusted one (:func:`holm`).
"""

from __future__ import annotations

import math
from typing import Iterable, Sequence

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


def mcnemar_exact(only_first: int, only_second: int, alternative: str = "two-sided") -> float:
    """McNemar's exact test on paired outcomes: the p-value from the *discordant* pairs alone.

    ``only_first``: pairs in which the first of the two succeeded and the second did not;
    ``only_second``: the reverse. Under the null hypothesis (both succeed equally often) each
    discordant pair goes either way with probability 1/2, so ``only_first`` is binomial(``only_first
    + only_second``, 1/2) (McNemar 1947; exact form as in Fagerland, Lydersen & Laake 2013).
    ``alternative``: ``"two-sided"``, ``"less"`` (the first succeeds less often than the second) or
    ``"greater"``. 1.0 when no pair is discordant.
    """
    if alternative not in ("two-sided", "less", "greater"):
        raise ValueError(f"alternative must be two-sided, less or greater, not {alternative!r}")
    if only_first < 0 or only_second < 0:
        raise ValueError(f"discordant counts must be non-negative, got {only_first} and {only_second}")
    n = only_first + only_second
    if n == 0:
        return 1.0
    from scipy.stats import binomtest  # imported here: the CLI's start-up does not pay for scipy

    return float(binomtest(only_first, n, 0.5, alternative=alternative).pvalue)


def holm(pvalues: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values (Holm 1979), in the order given.

    Rejecting every hypothesis whose adjusted p is at most ``alpha`` keeps the chance of *any* false
    rejection in the family at most ``alpha``, whatever the dependence between the tests. The
    smallest p is multiplied by the family's size ``m``, the next by ``m - 1``..., made monotone and
    capped at 1.
    """
    m = len(pvalues)
    order = sorted(range(m), key=lambda i: pvalues[i])
    adjusted = [1.0] * m
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * float(pvalues[i])))
        adjusted[i] = running
    return adjusted


def paired_proportions(first: Sequence[bool], second: Sequence[bool], confidence: float = 0.95) -> dict:
    """The difference of two success rates measured on the same pairs (second minus first).

    Returns the pair counts (``both``, ``only_first``, ``only_second``, ``neither``, ``pairs``), the
    ``difference`` of the success rates, its interval ``low``, ``high`` by Newcombe's method 10 for
    paired proportions (Newcombe 1998: Wilson intervals of both rates combined with the pairs'
    correlation; unlike mean ± z·sd it is not a zero-width interval when every pair agrees), and
    ``p``, McNemar's exact two-sided p-value (:func:`mcnemar_exact`).
    """
    if len(first) != len(second):
        raise ValueError(f"paired samples must have the same length, got {len(first)} and {len(second)}")
    n = len(first)
    a = sum(1 for x, y in zip(first, second) if x and y)
    b = sum(1 for x, y in zip(first, second) if x and not y)
    c = sum(1 for x, y in zip(first, second) if y and not x)
    d = n - a - b - c
    out = {"pairs": n, "both": a, "only_first": b, "only_second": c, "neither": d}
    if n == 0:
        return {**out, "difference": None, "low": -1.0, "high": 1.0, "p": 1.0}
    p1, p2 = (a + b) / n, (a + c) / n
    l1, u1 = wilson_interval(a + b, n, confidence)
    l2, u2 = wilson_interval(a + c, n, confidence)
    denominator = (a + b) * (c + d) * (a + c) * (b + d)
    # the pairs' correlation with Newcombe's continuity correction of its numerator
    cross = a * d - b * c
    cross = cross - n / 2 if cross > n / 2 else (cross if cross < 0 else 0.0)
    phi = cross / math.sqrt(denominator) if denominator else 0.0
    theta = p2 - p1
    # Newcombe's interval for p1 - p2, turned round for p2 - p1
    below = math.sqrt(max(0.0, (p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2))
    above = math.sqrt(max(0.0, (u1 - p1) ** 2 - 2 * phi * (u1 - p1) * (p2 - l2) + (p2 - l2) ** 2))
    return {**out, "difference": theta, "low": max(-1.0, theta - above), "high": min(1.0, theta + below),
            "p": mcnemar_exact(b, c)}
