"""Explicit random streams for numba kernels.

Kernels cannot take a ``numpy.random.Generator``, and numba's own ``np.random`` is global state. A
stream here is a ``uint64[2]`` array (xoroshiro128+) seeded from a Generator, passed to every kernel
and advanced in place, so that a run is reproducible from its seed. Inside numba code draw with
:func:`uniform` (a float in [0, 1)) and :func:`integer` (an int in [0, n)); never with ``np.random``.
"""

from __future__ import annotations

import numpy as np

#: The kernels (numba), in :mod:`hexplan._rng_kernels`: imported on first use, so that importing this
#: module for :func:`stream` does not load numba.
KERNELS = ("next_u64", "uniform", "integer")


def stream(rng: np.random.Generator) -> np.ndarray:
    """A new kernel stream drawn from ``rng`` (never all zeros).

    Two scalar draws give exactly what ``rng.integers(1, 2**63, size=2, dtype=np.uint64)`` gives (each
    element of a 64-bit bounded draw is drawn on its own), in a third of the time: an array draw
    spends most of its ~10 us in numpy's Python-level size check, and every decision makes a stream.
    """
    return np.array([rng.integers(1, 2**63, dtype=np.uint64), rng.integers(1, 2**63, dtype=np.uint64)], dtype=np.uint64)


def __getattr__(name: str):
    if name in KERNELS:
        from hexplan import _rng_kernels

        return getattr(_rng_kernels, name)
    raise AttributeError(f"module 'hexplan.rng' has no attribute {name!r}")
