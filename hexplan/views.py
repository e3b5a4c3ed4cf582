"""Array views that numba does not reference-count, for kernels' hot loops: :func:`borrowed`.

Every array a kernel receives carries a reference count that numba adjusts, atomically, each time a
function is passed or reads it; in a loop that calls small kernels millions of times per second (a
planner's search, a filter's batch of particles) that bookkeeping costs more than the work (about 3x).
A view with no owner (a null meminfo) has nothing to count. It is valid only while the original is
alive, so views are made at a kernel's entry from its own arguments and never returned or stored. Both
functions are intrinsics, for numba code only.
"""

from __future__ import annotations

from numba import types
from numba.extending import intrinsic


def _unowned(context, builder, typ, value):
    """``value`` of numba type ``typ``: an array as a view with no owner (a null meminfo and parent, the
    same numba type), anything else as it is (a new reference, as an intrinsic returns)."""
    if not isinstance(typ, types.Array):
        context.nrt.incref(builder, typ, value)
        return value
    src = context.make_array(typ)(context, builder, value)
    view = context.make_array(typ)(context, builder)
    context.populate_array(view, data=src.data, shape=src.shape, strides=src.strides, itemsize=src.itemsize,
                           meminfo=None, parent=None)
    return view._getvalue()


@intrinsic
def borrowed(typingctx, x):
    """A view of array ``x`` that numba does not reference-count (other values are returned as they are).

    Every array a kernel receives carries a reference count that numba adjusts, atomically, each time a
    function is passed or reads it; in a search that calls small kernels millions of times per second
    that bookkeeping costs more than the work (about 3x here). A view without an owner has nothing to
    count. It is valid only while the original is alive, so views are made at a kernel's entry from its
    own arguments and never returned. The view has the original's exact numba type (dtype, layout,
    read-only flag), so that a kernel called with views and with the arrays themselves (the predator's,
    from a planner and from a filter) compiles once. An intrinsic, not an overload: nothing is compiled
    for it on its own.
    """
    def codegen(context, builder, signature, args):
        return _unowned(context, builder, x, args[0])

    return x(x), codegen


@intrinsic
def borrowed_world(typingctx, w):
    """:func:`borrowed` applied to every field of a ``WorldArrays`` (or any named tuple)."""
    if not isinstance(w, types.BaseTuple):
        return None

    def codegen(context, builder, signature, args):
        fields = [_unowned(context, builder, t, builder.extract_value(args[0], i)) for i, t in enumerate(w)]
        return context.make_tuple(builder, w, fields)

    return w(w), codegen
