"""The kernels of :mod:`hexplan.rng` (xoroshiro128+ over a ``uint64[2]`` stream), imported on first use."""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.core.extending import intrinsic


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


@intrinsic
def generator_u32(typingctx, fn, state):
    """``next_uint32(state)`` of a numpy bit generator, from the addresses :func:`hexplan.rng.generator_source`
    gives (the generator's own draw: its state, 32-bit buffer included, advances as numpy's would)."""
    if not isinstance(fn, types.Integer) or not isinstance(state, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        void_p = ir.IntType(8).as_pointer()
        call = builder.inttoptr(args[0], ir.FunctionType(ir.IntType(32), [void_p]).as_pointer())
        return builder.call(call, [builder.inttoptr(args[1], void_p)])

    return types.uint32(fn, state), codegen


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def generator_below(fn, state, count):
    """An int in [0, count) (1 <= count < 2**32) drawn as ``Generator.integers(0, count)`` draws each
    element of an int64 array: Lemire's bounded 32-bit draw, numpy's rejection threshold included."""
    if count == 1:
        return 0  # numpy draws nothing for a range of one
    span = np.uint64(count)
    m = np.uint64(generator_u32(fn, state)) * span
    leftover = m & np.uint64(0xFFFFFFFF)
    if leftover < span:
        threshold = (np.uint64(0xFFFFFFFF) - (span - np.uint64(1))) % span
        while leftover < threshold:
            m = np.uint64(generator_u32(fn, state)) * span
            leftover = m & np.uint64(0xFFFFFFFF)
    return np.int64(m >> np.uint64(32))
