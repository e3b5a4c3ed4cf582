"""What a planner's root weighed, as ``Decision.options`` (only when the agent asks: ``report_options``)."""

from __future__ import annotations

from typing import Callable, Sequence

from hexplan import OptionValue


def top_options(targets: Sequence[int], visits: Sequence[int], values: Sequence[float], k: int, chosen: int,
                cell_of: Callable[[int], int]) -> tuple[OptionValue, ...]:
    """The ``k`` most visited of a root's options (ties: higher value first; unvisited ones left out), with
    option ``chosen`` (an index) always among them: a choice by value may fall on a less visited one.

    ``cell_of(target)`` is the prey's next cell towards an option, asked only for those kept. Plain
    lists in, for speed: a root has a handful of options, where numpy's per-call cost would dominate.
    """
    order = [i for n, _, i in sorted(zip(visits, values, range(len(visits))), reverse=True)[:k] if n > 0]  # no key function: faster
    if 0 <= chosen < len(visits) and chosen not in order and k > 0:
        order = order[: k - 1] + [chosen]
    return tuple(OptionValue(targets[i], cell_of(targets[i]), visits[i], values[i]) for i in order)
