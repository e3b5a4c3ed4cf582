"""Bounds on what input may cost: numbers from flags, ``--set`` and transport options (finite and in
range), and the load budget of one arena file (docs/arena-dsl.md, "What a file may cost")."""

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


# -- the load budget of one arena file: each is checked before the work it bounds, and an arena past
# -- it is refused with an error naming the limit (every shipped and lab arena is far inside it).

#: Bytes of one arena file (the largest shipped one is under 2 KB; every cell of a radius-100 layout
#: listed as an obstacle is about 200 KB).
MAX_FILE_BYTES = 4 * 1024 * 1024
#: YAML nodes composed from one file's text (keys, values and items, aliases not expanded): the YAML
#: reader spends about 45 us on each, so this bounds reading a file to about a CPU-second. The largest
#: shipped arena has under 200; the obstacles of a radius-100 layout at 11% density are 3,333 items.
MAX_NODES = 20_000
#: Values once aliases are expanded (guards against "billion laughs" documents).
MAX_VALUES = 250_000
#: Levels of nesting of mappings and lists (deeper is not an arena, and would exhaust Python's recursion).
MAX_DEPTH = 64
#: Obstacle sets naming one another in a chain.
MAX_SET_DEPTH = 64
#: Cell placements of all obstacle items together: each item counts the most cells it may place (a
#: ``blob`` of radius r: 3r(r+1)+1, a ``random`` fill: 8 per layout cell), each ``set:`` use the cells
#: it copies, each set's reachability check the layout's cells. 2,000 blobs covering a radius-100
#: layout would be 60 million (29 s); this budget is well under a second of work on an idle core, and
#: far above a radius-100 layout with a random fill (8 x 30,301 for the fill, 30,301 for its check).
OBSTACLE_WORK = 1_000_000
