"""Distances and next hops for kernels and Python alike, from all-pairs tables or computed on demand.

Up to :data:`ALL_PAIRS_LIMIT` cells a world holds the dense ``(N, N)`` int16 tables of
:mod:`hexplan.world.paths` (2 x 241 MB at 10,981 cells, so not beyond). Larger worlds hold a
:class:`Routes` instead: one row per *target* ``t``, computed by a breadth-first search from ``t`` the
first time it is asked for, giving every cell's hop distance to ``t``; a cell's next hop towards
``t`` is read off that row among its six neighbours (with the same tie rule as the tables, so every
answer equals the table's). Rows live in a store of
a fixed number of slots (least recently used rows are recomputed later), so memory is linear in
``N``. Targets are few in practice: the goal, the LPPOs, a predator's destination, the cell it chases.

Kernels read both forms through :func:`path_distance`, :func:`path_next`, :func:`reachable` and
:func:`reachable_apart`, which take a :class:`~hexplan.world.WorldArrays` (or :func:`table_distance`,
:func:`table_next` and :func:`table_reachable_apart`, given its two tables alone). With tables, its
``distance``/``next_hop`` fields are the tables and each accessor is the lookup it stands for. In a
large world both are empty, and ``next_hop`` is a ``uint16`` view whose buffer is the store (one block
of memory: a header of addresses, then the store's arrays); the accessors choose between the two forms
by that type, when a kernel is compiled, so a lab-sized world's kernels hold no code of the store.
The store rides in a field the tuple already has because every field of that tuple costs time in every kernel call that passes it on
(numba passes a tuple field by field, and increments and decrements a reference count for each array
in it): eight more fields made a lab-sized world's TLPPO decision 1.6 times as long, and even one more
integer 4 % longer (docs/planners.md, "Large arenas"). The store is written by the kernels that read
it: a large world's store must not be used by threads running at the same time (processes each have
their own copy).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from hexplan.world.paths import fill_row, hop_from_row

#: The largest world (in cells) that holds all-pairs distance and next-hop tables; larger worlds
#: compute rows on demand (:class:`Routes`). Radius 50 (7,651 cells) is below it, radius 60 above.
ALL_PAIRS_LIMIT = 8192
#: Memory for the rows of a large world's route store (at least ``len(lppo) + 257`` rows are kept):
#: 6,110 rows of the 10,981 at radius 60, 2,214 of 30,301 at radius 100. Pages are touched as rows fill.
ROUTE_STORE_BYTES = 128 << 20
#: The dtype of a large world's ``next_hop`` (the store's view): not the tables' int16, so that kernels
#: tell the two forms apart by type, when they are compiled.
STORE_DTYPE = np.uint16
#: Most cells a world may have: distances and cell ids are int16 in every table and row.
MAX_CELLS = 32767


@numba.njit(cache=True, nogil=True)
def _hop_row(neighbours, positions, tie, target, dist, hop):
    for s in range(dist.shape[0]):
        hop[s] = hop_from_row(neighbours, positions, tie, target, dist, s)


@intrinsic
def _at(typingctx, address, dtype):
    """The memory at ``address`` (an int64) as a pointer to ``dtype``'s items, for :func:`numba.carray`."""
    if not isinstance(address, types.Integer) or not isinstance(dtype, types.DTypeSpec):
        return None

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

    return types.CPointer(dtype.dtype)(address, dtype), codegen


@intrinsic
def _address(typingctx, a):
    """The address of array ``a``'s data, as an int64."""
    if not isinstance(a, types.Array):
        return None

    def codegen(context, builder, signature, args):
        data = context.make_array(a)(context, builder, args[0]).data
        return builder.ptrtoint(data, context.get_value_type(types.int64))

    return types.int64(a), codegen


# A store's header (int64): cells, rows, tie rule, then the addresses of its arrays in this order.
_CELLS, _ROWS, _TIE, _NEIGHBOURS, _COMPONENT, _POSITIONS, _SLOT, _TARGET, _STAMP, _STATE, _DISTANCE = range(11)
_HEADER = 11


@numba.njit(cache=True, nogil=True)
def _component(address):
    h = numba.carray(_at(address, np.int64), (_HEADER,))
    return numba.carray(_at(h[_COMPONENT], np.int32), (h[_CELLS],))


@numba.njit(cache=True, nogil=True)
def route_slot(address, target):
    """The slot of the store at ``address`` holding ``target``'s row, computed now if absent (evicting
    the least recently used row)."""
    h = numba.carray(_at(address, np.int64), (_HEADER,))
    n, rows = h[_CELLS], h[_ROWS]
    slot = numba.carray(_at(h[_SLOT], np.int32), (n,))
    held = numba.carray(_at(h[_TARGET], np.int32), (rows,))
    stamp = numba.carray(_at(h[_STAMP], np.int64), (rows,))
    state = numba.carray(_at(h[_STATE], np.int64), (3,))  # [use clock, slots in use, rows computed]
    s = slot[target]
    if s < 0:
        if state[1] < rows:
            s = state[1]
            state[1] += 1
        else:
            s = 0
            for i in range(1, rows):
                if stamp[i] < stamp[s]:
                    s = i
            slot[held[s]] = -1
        neighbours = numba.carray(_at(h[_NEIGHBOURS], np.int32), (n, 6))
        distance = numba.carray(_at(h[_DISTANCE], np.int16), (rows, n))
        queue = np.empty(n, dtype=np.int32)
        fill_row(neighbours, target, distance[s], queue)
        state[2] += 1
        held[s] = target
        slot[target] = s
    state[0] += 1
    stamp[s] = state[0]
    return s


@numba.njit(cache=True, nogil=True)
def route_reachable(address, a, b):
    """Whether ``b`` can be reached from ``a`` in the world of the store at ``address``."""
    if a == b:
        return True
    component = _component(address)
    ca = component[a]
    return ca >= 0 and ca == component[b]


@numba.njit(cache=True, nogil=True)
def route_distance(address, a, b):
    """Hop distance from ``a`` to ``b`` (-1 out of reach), from ``b``'s row of the store at ``address``."""
    if not route_reachable(address, a, b):
        return np.int64(-1)
    if a == b:
        return np.int64(0)
    s = route_slot(address, b)
    h = numba.carray(_at(address, np.int64), (_HEADER,))
    distance = numba.carray(_at(h[_DISTANCE], np.int16), (h[_ROWS], h[_CELLS]))
    return np.int64(distance[s, a])


@numba.njit(cache=True, nogil=True)
def route_next(address, a, b):
    """The next cell from ``a`` towards ``b`` (``a`` when equal, -1 out of reach), from the store at ``address``."""
    if a == b:
        return np.int64(a)
    if not route_reachable(address, a, b):
        return np.int64(-1)
    s = route_slot(address, b)
    h = numba.carray(_at(address, np.int64), (_HEADER,))
    n = h[_CELLS]
    distance = numba.carray(_at(h[_DISTANCE], np.int16), (h[_ROWS], n))
    neighbours = numba.carray(_at(h[_NEIGHBOURS], np.int32), (n, 6))
    positions = numba.carray(_at(h[_POSITIONS], np.float64), (n, 2))
    return np.int64(hop_from_row(neighbours, positions, h[_TIE], b, distance[s], a))


# The accessors are inlined where they are called. Which form a world has is known from its types:
# a large world's ``next_hop`` is the store's view, a ``uint16`` array (:data:`STORE_DTYPE`), where the
# tables are ``int16``. The choice is made when a kernel is compiled, by the intrinsics below: a kernel
# compiled for tables holds the table lookup alone and none of the store's functions, one compiled for
# a large world the store's calls alone, so each world kind has its own kernels, each compiled once.
# Intrinsics rather than overloads: numba compiles an overload's implementation again for every set
# of compiler flags its callers have (several compiles, ~0.1 s each, on a first run); an intrinsic
# emits its code into the caller and compiles nothing of its own. The store's functions take its
# address (an int64) and int64 cells, so each compiles once whoever calls it, and a call passes three
# words rather than the whole world.
def _store(next_hop) -> bool:
    """At compile time: whether a ``next_hop`` of this numba type is a route store (else a table)."""
    return isinstance(next_hop, types.Array) and next_hop.dtype == numba.from_dtype(STORE_DTYPE)


def _load(context, builder, aryty, ary, a, b):
    """``ary[a, b]`` (a 2-d table, int64 indices, negative ones from the end) as an int64."""
    array = context.make_array(aryty)(context, builder, ary)
    item = builder.load(cgutils.get_item_pointer(context, builder, aryty, array, [a, b], wraparound=True))
    return context.cast(builder, item, aryty.dtype, types.int64)


def _lookup(table_code, store_impl, result):
    """An intrinsic ``(distance, next_hop, a, b) -> result``: ``table_code(context, builder, signature,
    distance, next_hop, a, b)`` emits a table world's answer (LLVM values in, one out); a large world's
    is the numba function ``store_impl``, compiled into the caller."""

    @intrinsic
    def lookup(typingctx, distance, next_hop, a, b):
        if not (isinstance(distance, types.Array) and isinstance(next_hop, types.Array)):
            return None
        signature = result(distance, next_hop, types.int64, types.int64)
        if _store(next_hop):
            def codegen(context, builder, sig, args):
                return context.compile_internal(builder, store_impl, sig, args)
        else:
            def codegen(context, builder, sig, args):
                d, nh, x, y = args
                return table_code(context, builder, sig, d, nh, x, y)
        return signature, codegen

    return lookup


def _table_reachable(context, builder, sig, d, nh, a, b):
    same = builder.icmp_signed("==", a, b)
    reach = builder.icmp_signed(">=", _load(context, builder, sig.args[0], d, a, b), ir.Constant(ir.IntType(64), 0))
    return builder.or_(same, reach)


def _table_reachable_apart(context, builder, sig, d, nh, a, b):
    return builder.icmp_signed(">", _load(context, builder, sig.args[0], d, a, b), ir.Constant(ir.IntType(64), 0))


def _table_distance(context, builder, sig, d, nh, a, b):
    return _load(context, builder, sig.args[0], d, a, b)


def _table_next(context, builder, sig, d, nh, a, b):
    return _load(context, builder, sig.args[1], nh, a, b)


def _store_reachable(distance, next_hop, a, b):
    return route_reachable(_address(next_hop), a, b)


def _store_reachable_apart(distance, next_hop, a, b):
    if a == b:
        return False
    return route_reachable(_address(next_hop), a, b)


def _store_distance(distance, next_hop, a, b):
    return route_distance(_address(next_hop), a, b)


def _store_next(distance, next_hop, a, b):
    return route_next(_address(next_hop), a, b)


_lookup_reachable = _lookup(_table_reachable, _store_reachable, types.boolean)
_lookup_reachable_apart = _lookup(_table_reachable_apart, _store_reachable_apart, types.boolean)
_lookup_distance = _lookup(_table_distance, _store_distance, types.int64)
_lookup_next = _lookup(_table_next, _store_next, types.int64)


@numba.njit(inline="always", no_cfunc_wrapper=True)
def reachable(w, a, b):
    """Whether ``b`` can be reached from ``a`` (``distance[a, b] >= 0``): always for ``a == b``."""
    return _lookup_reachable(w.distance, w.next_hop, np.int64(a), np.int64(b))


@numba.njit(inline="always", no_cfunc_wrapper=True)
def reachable_apart(w, a, b):
    """Whether ``b`` is another cell than ``a`` and can be reached from it (``distance[a, b] > 0``)."""
    return _lookup_reachable_apart(w.distance, w.next_hop, np.int64(a), np.int64(b))


@numba.njit(inline="always", no_cfunc_wrapper=True)
def path_distance(w, a, b):
    """Hop distance from ``a`` to ``b``, -1 when out of reach (``distance[a, b]``)."""
    return _lookup_distance(w.distance, w.next_hop, np.int64(a), np.int64(b))


@numba.njit(inline="always", no_cfunc_wrapper=True)
def path_next(w, a, b):
    """The next cell from ``a`` towards ``b`` (``next_hop[a, b]``): ``a`` when equal, -1 when out of reach."""
    return _lookup_next(w.distance, w.next_hop, np.int64(a), np.int64(b))


# The same on a world's two tables alone (``w.distance, w.next_hop``, either form), for kernels that
# are given those rather than the whole world tuple.
@numba.njit(inline="always", no_cfunc_wrapper=True)
def table_reachable_apart(distance, next_hop, a, b):
    """:func:`reachable_apart` from the world's ``distance`` and ``next_hop`` fields."""
    return _lookup_reachable_apart(distance, next_hop, np.int64(a), np.int64(b))


@numba.njit(inline="always", no_cfunc_wrapper=True)
def table_distance(distance, next_hop, a, b):
    """:func:`path_distance` from the world's ``distance`` and ``next_hop`` fields."""
    return _lookup_distance(distance, next_hop, np.int64(a), np.int64(b))


@numba.njit(inline="always", no_cfunc_wrapper=True)
def table_next(distance, next_hop, a, b):
    """:func:`path_next` from the world's ``distance`` and ``next_hop`` fields."""
    return _lookup_next(distance, next_hop, np.int64(a), np.int64(b))


def components(neighbours: np.ndarray, free: np.ndarray) -> np.ndarray:
    """Connected component of each free cell in the movement graph (0, 1, ...), -1 on obstacles."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(free)
    rows, cols = np.nonzero(neighbours >= 0)
    graph = csr_matrix((np.ones(len(rows), dtype=np.int8), (rows, neighbours[rows, cols])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    # renumber by first appearance among free cells, so labels do not depend on scipy's numbering
    free_ids = np.flatnonzero(free)
    _, first, inverse = np.unique(labels[free_ids], return_index=True, return_inverse=True)
    rank = np.empty(len(first), dtype=np.int32)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first), dtype=np.int32)
    out = np.full(n, -1, dtype=np.int32)
    out[free_ids] = rank[inverse]
    return out


def _cell(cell, n: int) -> int:
    """``cell`` as an index into ``n`` cells, negative ones from the end as numpy has them (the store's
    functions check no bounds)."""
    c = int(cell)
    if c < 0:
        c += n
    if not 0 <= c < n:
        raise IndexError(f"cell {cell} out of range for a world of {n} cells")
    return c


class StoreView(np.ndarray):
    """What the kernels receive as a large world's ``next_hop``: an empty ``(0, N)`` uint16 table whose
    buffer is the route store (header first), so that the world tuple carries the store in a field
    it already has. Its memory lives as long as the view does. A store means nothing in another
    process: the view is never pickled (an unpickled empty table would point at no store)."""

    def __reduce__(self):
        raise TypeError("a route store cannot leave its process: build the world there instead")


class Routes:
    """A large world's route store: per-target rows computed on demand (see the module docstring).

    ``rows`` slots of ``N`` int16 distances each (a next hop is read off its target's row, among the
    cell's six neighbours, when asked for). :meth:`distance` and
    :meth:`next_hop` give table-like views for Python callers; kernels reach the store through
    :attr:`kernel_view`, the ``next_hop`` of the world's :class:`~hexplan.world.WorldArrays`.
    """

    def __init__(self, neighbours: np.ndarray, component: np.ndarray, tie_positions: np.ndarray, tie: int, rows: int):
        n = len(component)
        if n > MAX_CELLS:
            raise ValueError(f"a world of {n} cells exceeds the {MAX_CELLS} cells int16 tables can index")
        rows = max(1, min(int(rows), n))
        if np.shape(neighbours) != (n, 6):
            raise ValueError(f"neighbours of shape {np.shape(neighbours)}, expected ({n}, 6)")
        self.tie = int(tie)
        # one block of memory, header first, then each array (8-byte items first, so each is aligned)
        parts = [("header", (_HEADER,), np.int64), ("stamp", (rows,), np.int64), ("state", (3,), np.int64),
                 ("tie_positions", (n, 2), np.float64), ("neighbours", (n, 6), np.int32),
                 ("component", (n,), np.int32), ("slot", (n,), np.int32), ("target", (rows,), np.int32),
                 ("distance_rows", (rows, n), np.int16)]
        offsets, size = [], 0
        for _, shape, dtype in parts:
            offsets.append(size)
            size += -(-math.prod(shape) * np.dtype(dtype).itemsize // 8) * 8
        self.memory = np.zeros(size // 8, dtype=np.int64)
        for (name, shape, dtype), offset in zip(parts, offsets):
            setattr(self, name, np.ndarray(shape, dtype=dtype, buffer=self.memory, offset=offset))
        self.tie_positions[:] = tie_positions
        self.neighbours[:] = neighbours
        self.component[:] = component
        self.slot[:] = -1
        self.target[:] = -1  # state: use clock, slots in use, rows computed
        self.address = int(self.memory.ctypes.data)
        self.header[:] = [n, rows, self.tie] + [self.address + offsets[i] for i in (4, 5, 3, 6, 7, 1, 2, 8)]
        view = np.ndarray((0, n), dtype=STORE_DTYPE, buffer=self.memory).view(StoreView)
        view.setflags(write=False)
        self.kernel_view = view

    @staticmethod
    def default_rows(cells: int, lppo: int) -> int:
        """Slots for a world of ``cells`` cells and ``lppo`` LPPOs: :data:`ROUTE_STORE_BYTES` worth, and
        room for every LPPO, the goal and 256 more targets whatever that budget says."""
        return min(cells, max(ROUTE_STORE_BYTES // (2 * cells), lppo + 257))

    def row(self, target: int) -> tuple[np.ndarray, np.ndarray]:
        """``target``'s distance and next-hop rows (entry ``c``: from ``c`` towards ``target``), as copies."""
        target = _cell(target, len(self.slot))
        s = int(route_slot(self.address, target))
        dist = self.distance_rows[s].copy()
        hop = np.empty(len(dist), dtype=np.int16)
        _hop_row(self.neighbours, self.tie_positions, self.tie, target, dist, hop)
        return dist, hop

    def rows(self, targets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance and next-hop rows of ``targets`` as ``(len(targets), N)`` arrays, without the store."""
        n = len(self.component)
        dist = np.empty((len(targets), n), dtype=np.int16)
        hop = np.empty((len(targets), n), dtype=np.int16)
        queue = np.empty(n, dtype=np.int32)
        for i, t in enumerate(np.asarray(targets, dtype=np.int64)):
            fill_row(self.neighbours, int(t), dist[i], queue)
            _hop_row(self.neighbours, self.tie_positions, self.tie, int(t), dist[i], hop[i])
        return dist, hop

    def distance(self) -> "RouteTable":
        return RouteTable(self, 0)

    def next_hop(self) -> "RouteTable":
        return RouteTable(self, 1)


class RouteTable:
    """Reads like the ``(N, N)`` table it stands for (``t[a, b]``, ``t[:, b]``, ``t[a, cells]``), one
    target row at a time. ``np.asarray(t)`` builds the whole table: ``O(N^2)``, for exports only."""

    dtype = np.dtype(np.int16)
    ndim = 2

    def __init__(self, routes: Routes, which: int):
        self.routes = routes
        self.which = which  # 0: distances (symmetric), 1: next hops
        n = len(routes.component)
        self.shape = (n, n)

    def _row(self, target: int) -> np.ndarray:
        return self.routes.row(target)[self.which]

    def __getitem__(self, key):
        if not isinstance(key, tuple) or len(key) != 2:
            raise IndexError("a route table is indexed by [sources, target]")
        src, dst = key
        if isinstance(src, (int, np.integer)) and isinstance(dst, (int, np.integer)):
            src, dst, at = _cell(src, self.shape[0]), _cell(dst, self.shape[0]), self.routes.address
            return np.int16(route_distance(at, src, dst) if self.which == 0 else route_next(at, src, dst))
        if np.ndim(dst) == 0 and not isinstance(dst, slice):
            return self._row(int(dst))[src]
        if self.which == 0 and np.ndim(src) == 0 and not isinstance(src, slice):
            return self._row(int(src))[dst]  # distances are symmetric: one row serves a whole source
        if isinstance(dst, slice):
            dst = np.arange(self.shape[1])[dst]
        dst = np.asarray(dst)
        if isinstance(src, slice):
            return np.stack([self._row(int(t))[src] for t in dst.ravel()], axis=-1).reshape(len(np.arange(self.shape[0])[src]), *dst.shape)
        s, d = np.broadcast_arrays(np.asarray(src), dst)
        out = np.empty(s.shape, dtype=self.dtype)
        for t in np.unique(d):
            at = d == t
            out[at] = self._row(int(t))[s[at]]
        return out

    def __array__(self, dtype=None, copy=None):
        full = np.stack([self._row(t) for t in range(self.shape[1])], axis=1)
        return full if dtype is None else full.astype(dtype)

    def astype(self, dtype) -> np.ndarray:
        return np.asarray(self).astype(dtype)
