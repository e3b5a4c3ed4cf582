"""The kernels of :mod:`hexplan.rng` (xoroshiro128+ over a ``uint64[2]`` stream), imported on first use."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _rotl(x, k):
    return (x << np.uint64(k)) | (x >> np.uint64(64 - k))


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def next_u64(s):
    """Advance the stream and return 64 random bits."""
    s0 = s[0]
    s1 = s[1]
    result = s0 + s1
    s1 ^= s0
    s[0] = _rotl(s0, 24) ^ s1 ^ (s1 << np.uint64(16))
    s[1] = _rotl(s1, 37)
    return result


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def uniform(s):
    """A float in [0, 1)."""
    return (next_u64(s) >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def integer(s, n):
    """An int in [0, n)."""
    return int(uniform(s) * n)
