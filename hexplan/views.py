"""Array views that numba does not reference-count, for kernels' hot loops: :func:`borrowed`.

Every array a kernel receives carries a reference count that numba adjusts, atomically, each time a
function is passed or reads it; in a loop that calls small kernels millions of times per second (a
planner's search, a filter's batch of particles) that bookkeeping costs more than the work (about 3x).
A view made by ``numba.carray`` from the data pointer has no owner to count. It is valid only while the
original is alive, so views are made at a kernel's entry from its own arguments and never returned or
stored. Both functions are for numba code only (their Python bodies do nothing).
"""

from __future__ import annotations

import numba
from numba import types
from numba.extending import intrinsic, overload


@intrinsic
def _data_pointer(typingctx, arr):
    """The data pointer of ``arr`` as a ``void*``."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context, builder, signature, args):
        ary = context.make_array(arr)(context, builder, args[0])
        return builder.bitcast(ary.data, context.get_value_type(types.voidptr))

    return types.voidptr(arr), codegen


def borrowed(x):
    """A view of array ``x`` that numba does not reference-count (other values are returned as they are).

    The view is writable whatever ``x`` was: a kernel's callees then compile for one array type, whoever
    called them (planners and filters share the predator's compiled kernels). An array that numba does not
    know to be C-contiguous (a strided slice) is returned as it is, counted: a view of its data pointer
    with its shape would read the wrong elements.
    """


@overload(borrowed, inline="always")
def _borrowed(x):
    if isinstance(x, types.Array) and x.layout == "C":
        def impl(x):
            return numba.carray(_data_pointer(x), x.shape, x.dtype)
        return impl
    return lambda x: x


def borrowed_world(w):
    """:func:`borrowed` applied to every field of a ``WorldArrays`` (or any named tuple)."""


@overload(borrowed_world)
def _borrowed_world(w):
    if not isinstance(w, types.BaseNamedTuple):
        return None
    fields = ", ".join(f"borrowed(w[{i}])" for i in range(len(w)))
    scope = {"borrowed": borrowed, "cls": w.instance_class}
    exec(f"def impl(w):\n    return cls({fields})\n", scope)  # one line per tuple type, built once
    return scope["impl"]
