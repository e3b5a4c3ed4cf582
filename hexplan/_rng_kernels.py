"""The kernels of :mod:`hexplan.rng` (xoroshiro128+ over a ``uint64[2]`` stream), imported on first use."""

from __future__ import annotations

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.core.extending import intrinsic

from hexplan._numba_cache import install as _guard_numba_cache

_guard_numba_cache()  # before any cached kernel loads (a broken or shared numba cache never crashes a run)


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


# ``uniform`` and ``integer`` repeat ``next_u64``'s arithmetic rather than call it: they are inlined
# wherever a kernel draws (dozens of sites in a first run), and numba inlines a nested call by copying
# and re-typing its IR each time, so each level of nesting was paid again at every site. (Calling a
# flat ``next_u64`` from both, one level, made a first run about 0.3 CPU-s longer: measured, kept.)
@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def uniform(s):
    """A float in [0, 1) (:func:`next_u64`'s 53 high bits)."""
    s0 = s[0]
    s1 = s[1]
    result = s0 + s1
    s1 ^= s0
    s[0] = ((s0 << np.uint64(24)) | (s0 >> np.uint64(40))) ^ s1 ^ (s1 << np.uint64(16))
    s[1] = (s1 << np.uint64(37)) | (s1 >> np.uint64(27))
    return (result >> np.uint64(11)) * (1.0 / 9007199254740992.0)


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def integer(s, n):
    """An int in [0, n) (``int(uniform(s) * n)``)."""
    s0 = s[0]
    s1 = s[1]
    result = s0 + s1
    s1 ^= s0
    s[0] = ((s0 << np.uint64(24)) | (s0 >> np.uint64(40))) ^ s1 ^ (s1 << np.uint64(16))
    s[1] = (s1 << np.uint64(37)) | (s1 >> np.uint64(27))
    return int((result >> np.uint64(11)) * (1.0 / 9007199254740992.0) * n)


def _generator_call(bits):
    """An intrinsic calling a bit generator's ``next_uint<bits>(state)`` from their addresses."""

    @intrinsic
    def call(typingctx, fn, state):
        if not isinstance(fn, types.Integer) or not isinstance(state, types.Integer):
            return None

        def codegen(context, builder, signature, args):
            void_p = ir.IntType(8).as_pointer()
            target = builder.inttoptr(args[0], ir.FunctionType(ir.IntType(bits), [void_p]).as_pointer())
            return builder.call(target, [builder.inttoptr(args[1], void_p)])

        return (types.uint32 if bits == 32 else types.uint64)(fn, state), codegen

    return call


#: ``next_uint32(state)`` and ``next_uint64(state)`` of a numpy bit generator, from the addresses
#: :func:`hexplan.rng.generator_source` gives: the generator's own draws (its state, 32-bit buffer
#: included, advances as numpy's would).
generator_u32 = _generator_call(32)
generator_u64 = _generator_call(64)


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def generator_below(source, count):
    """An int in [0, count) (1 <= count < 2**32) drawn as ``Generator.integers(0, count)`` draws each
    element of an int64 array: Lemire's bounded 32-bit draw, numpy's rejection threshold included."""
    if count == 1:
        return 0  # numpy draws nothing for a range of one
    span = np.uint64(count)
    fn, state = source[0], source[2]
    m = np.uint64(generator_u32(fn, state)) * span
    leftover = m & np.uint64(0xFFFFFFFF)
    if leftover < span:
        threshold = (np.uint64(0xFFFFFFFF) - (span - np.uint64(1))) % span
        while leftover < threshold:
            m = np.uint64(generator_u32(fn, state)) * span
            leftover = m & np.uint64(0xFFFFFFFF)
    return np.int64(m >> np.uint64(32))


@numba.njit(cache=True, inline="always", no_cfunc_wrapper=True)
def _high_word(x, y):
    """The high 64 bits of the 128-bit product ``x * y`` (uint64)."""
    low = np.uint64(0xFFFFFFFF)
    x0, x1, y0, y1 = x & low, x >> np.uint64(32), y & low, y >> np.uint64(32)
    w0 = x0 * y0
    t = x1 * y0 + (w0 >> np.uint64(32))
    w1 = (t & low) + x0 * y1
    return x1 * y1 + (t >> np.uint64(32)) + (w1 >> np.uint64(32))


@numba.njit(cache=True, no_cfunc_wrapper=True)
def seed_stream(source, out):
    """Write into ``out`` (``uint64[2]``) the stream :func:`hexplan.rng.stream` draws from the Generator
    whose bit generator ``source`` gives (:func:`hexplan.rng.generator_source`): two draws of
    ``integers(1, 2**63, dtype=uint64)``, Lemire's bounded 64-bit draw with numpy's threshold."""
    span = np.uint64(2**63 - 1)
    threshold = (np.uint64(0xFFFFFFFFFFFFFFFF) - (span - np.uint64(1))) % span
    for i in range(2):
        x = generator_u64(source[1], source[2])
        while x * span < threshold:  # the low word of the product (uint64 arithmetic wraps)
            x = generator_u64(source[1], source[2])
        out[i] = _high_word(x, span) + np.uint64(1)
    return out
