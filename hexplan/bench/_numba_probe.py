"""A trivial cached kernel, in a module of its own so that loading ``hexplan bench world`` imports no numba."""

import numba


@numba.njit(cache=True)
def numba_probe(x):
    """Its first call in a process measures numba's own start-up (importing numba and loading its code
    generator), which every process running any hexplan kernel pays once."""
    return x + 1
