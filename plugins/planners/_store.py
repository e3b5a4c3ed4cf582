"""Growing the preallocated arrays of a search tree (no numba: the stores are built with the plugin's planners)."""

from __future__ import annotations

import numpy as np


def carried_over(new: dict[str, np.ndarray], old: dict[str, np.ndarray] | None) -> dict[str, np.ndarray]:
    """``new``, freshly allocated and larger, with the leading rows of ``old`` copied in (``old`` may be None)."""
    if old is not None:
        for name, values in old.items():
            new[name][: len(values)] = values
    return new
