"""Explicit random streams for numba kernels.

Kernels cannot take a ``numpy.random.Generator``, and numba's own ``np.random`` is global state. A
stream here is a ``uint64[2]`` array (xoroshiro128+) seeded from a Generator, passed to every kernel
and advanced in place, so that a run is reproducible from its seed. Inside numba code draw with
:func:`uniform` (a float in [0, 1)) and :func:`integer` (an int in [0, n)); never with ``np.random``.
"""

from __future__ import annotations

import ctypes

import numpy as np

#: The kernels (numba), in :mod:`hexplan._rng_kernels`: imported on first use, so that importing this
#: module for :func:`stream` does not load numba.
KERNELS = ("next_u64", "uniform", "integer", "generator_u32", "generator_u64", "generator_below", "seed_stream")


def stream(rng: np.random.Generator) -> np.ndarray:
    """A new kernel stream drawn from ``rng`` (never all zeros).

    Exactly what ``rng.integers(1, 2**63, size=2, dtype=np.uint64)`` gives (each element of a 64-bit
    bounded draw is drawn on its own), in a fraction of the time: every decision makes a stream, and
    a draw through ``Generator.integers`` costs ~2.5 us of Python-level checks. With a PCG64 generator
    (``default_rng``'s) the two raw words are drawn at once and bounded here as numpy bounds them
    (:func:`bounded_words`); other bit generators take two scalar draws.
    """
    bits = rng.bit_generator
    if type(bits) is np.random.PCG64:
        x0, x1 = bits.random_raw(2).tolist()
        m0, m1 = x0 * _SPAN, x1 * _SPAN
        if m0 & _LOW >= _REDRAW_BELOW and m1 & _LOW >= _REDRAW_BELOW:  # no redraw: all but 4 in 2**64
            return np.array([1 + (m0 >> 64), 1 + (m1 >> 64)], dtype=np.uint64)
        return np.array(bounded_words([x0, x1], bits.random_raw), dtype=np.uint64)
    return np.array([rng.integers(1, 2**63, dtype=np.uint64), rng.integers(1, 2**63, dtype=np.uint64)], dtype=np.uint64)


def generator_source(rng: np.random.Generator) -> tuple[int, int, int]:
    """``(next_uint32, next_uint64, state)``: the addresses of ``rng``'s bit generator's two draws and of
    its state, for kernels that draw from ``rng`` itself (:func:`generator_below`, :func:`seed_stream`)
    exactly as ``rng.integers`` would, without its Python-level cost (~2.5-6 us a call).

    Such a kernel bypasses the bit generator's lock: call it where nothing else draws from ``rng`` at
    the same time (a Generator is not shared between threads in hexplan).
    """
    last = _LAST
    if last[0] is rng:  # a decision asks several times: the addresses are fixed for a generator's life
        return last[1]
    interface = rng.bit_generator.ctypes
    kind = type(rng.bit_generator)
    fns = _DRAWS.get(kind)
    if fns is None:
        fns = _DRAWS[kind] = (ctypes.cast(interface.next_uint32, ctypes.c_void_p).value,
                              ctypes.cast(interface.next_uint64, ctypes.c_void_p).value)
    source = (fns[0], fns[1], interface.state_address)
    globals()["_LAST"] = (rng, source)
    return source


_DRAWS: dict[type, tuple[int, int]] = {}  # per bit generator type: its C draw functions (one pair per type)
_LAST: tuple = (None, None)  # the generator asked last and its source (it keeps that generator alive)


#: ``integers(1, 2**63)``'s exclusive span, and the low words below which numpy's Lemire bounding
#: draws again: ``(2**64 - 1 - (2**63 - 2)) % (2**63 - 1)``.
_SPAN = 2**63 - 1
_REDRAW_BELOW = (2**64 - 1 - (_SPAN - 1)) % _SPAN
_LOW = 2**64 - 1


def bounded_words(raw: list[int], more) -> list[int]:
    """Two integers in [1, 2**63) from raw 64-bit words, by numpy's ``bounded_lemire_uint64`` (the
    high word of ``x * span``; a low word below the threshold draws ``x`` again): ``raw`` holds the
    first two words drawn, ``more()`` draws another (called only after a rejection, which has odds
    of 2 in 2**64, so that no word is drawn that numpy would not draw)."""
    out = []
    words = iter(raw)
    while len(out) < 2:
        x = next(words, None)
        m = (int(more()) if x is None else x) * _SPAN
        if m & _LOW >= _REDRAW_BELOW:
            out.append(1 + (m >> 64))
    return out


def __getattr__(name: str):
    if name in KERNELS:
        from hexplan import _rng_kernels

        return getattr(_rng_kernels, name)
    raise AttributeError(f"module 'hexplan.rng' has no attribute {name!r}")
