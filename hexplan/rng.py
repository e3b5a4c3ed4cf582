"""Explicit random streams for numba kernels.

Kernels cannot take a ``numpy.random.Generator``, and numba's own ``np.random`` is global state. A
stream here is a ``uint64[2]`` array (xoroshiro128+) seeded from a Generator, passed to every kernel
and advanced in place, so that a run is reproducible from its seed.
"""

from __future__ import annotations

import numba
import numpy as np

_MASK = np.uint64(0xFFFFFFFFFFFFFFFF)


def stream(rng: np.random.Generator) -> np.ndarray:
    """A new kernel stream drawn from ``rng`` (never all zeros)."""
    s = rng.integers(1, 2**63, size=2, dtype=np.uint64)
    return s


@numba.njit(cache=True, inline="always")
def _rotl(x, k):
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@numba.njit(cache=True)
def next_u64(s):
    """Advance the stream and return 64 random bits."""
    s0 = s[0]
    s1 = s[1]
    result = s0 + s1
    s1 ^= s0
    s[0] = _rotl(s0, 24) ^ s1 ^ (s1 << np.uint64(16))
    s[1] = _rotl(s1, 37)
    return result


@numba.njit(cache=True)
def uniform(s):
    """A float in [0, 1)."""
    return (next_u64(s) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@numba.njit(cache=True)
def integer(s, n):
    """An int in [0, n)."""
    return int(uniform(s) * n)
