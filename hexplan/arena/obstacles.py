"""Obstacle items (cells, ``line``, ``ring``, ``blob``, seeded ``random`` fill, ``set``, ``clear``) expanded to cell ids."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from hexplan.arena import primitives
from hexplan.arena.schema import PRIMITIVES
from hexplan.arena.yaml_positions import BAD, Where, YMap, YSeq, shown, type_name
from hexplan.errors import did_you_mean
from hexplan.grid import HexGrid
from hexplan.limits import MAX_SET_DEPTH, OBSTACLE_WORK


class Checker(Protocol):
    """What the expander asks of the arena's checker (:class:`hexplan.arena.checks.ArenaBuilder` is one):
    the grid once the layout is read, the document, and its ways to check values and report issues.
    A protocol, so that this module needs nothing of ``checks`` (which uses it)."""

    grid: HexGrid | None
    doc: YMap

    def error(self, where: Where, path: str, message: str) -> object: ...

    def check_value(self, value: Any, at: Where, kind: str, path: str, choices: tuple[str, ...] = ()) -> Any: ...

    def cell(self, value: Any, at: Where, path: str) -> Any: ...

    def position(self, doc: YMap, path: str) -> Where: ...


class ObstacleExpander:
    """Expands obstacle items of the sets (and an inline list) to cell ids."""

    def __init__(self, builder: Checker, sets: YMap, start: Any, goal: Any):
        self.b = builder
        self.sets = sets
        self.start = start if isinstance(start, int) else None
        self.goal = goal if isinstance(goal, int) else None
        self.expanded: dict[str, Any] = {}
        self.work = 0
        self.over = False

    def charge(self, cells: int, at: Where, path: str) -> bool:
        """Count ``cells`` placements against :data:`~hexplan.limits.OBSTACLE_WORK`, before they are made;
        ``False`` (and one issue, the first time) once the budget is spent."""
        self.work += cells
        if self.work <= OBSTACLE_WORK:
            return True
        if not self.over:
            self.over = True
            self.b.error(at, path, f"the obstacles cost more than the load budget of {OBSTACLE_WORK:,} cell placements "
                                   f"(items x the cells each may place; reached {self.work:,} here): use fewer or smaller items")
        return False

    def _prepare(self, name: str, at: Where) -> None:
        """Mark as failed every set reached from ``name`` that lies on a cycle or too deep a chain, without
        recursion, then expand the rest deepest first: :meth:`resolve_set` then never nests more than one level."""
        order: list[str] = []
        state: dict[str, int] = {}  # 1: on the current path, 2: done
        path: list[str] = [name]
        todo: list[list[tuple[str, Where]]] = [self._references(name)]
        state[name] = 1
        while todo:
            if not todo[-1]:
                done = path.pop()
                todo.pop()
                state[done] = 2
                order.append(done)
                continue
            ref, ref_at = todo[-1].pop()
            if ref in self.expanded or state.get(ref) == 2:
                continue
            if state.get(ref) == 1:
                loop = " -> ".join(path[path.index(ref):] + [ref])
                self.expanded[ref] = self.b.error(ref_at, f"obstacle_sets.{ref}", f"obstacle sets include each other: {loop}")
                continue
            if len(path) >= MAX_SET_DEPTH:
                chain = " -> ".join(path[:3] + ["..."] + path[-2:] + [ref])
                self.expanded[ref] = self.b.error(ref_at, f"obstacle_sets.{ref}",
                                                  f"obstacle sets include one another more than {MAX_SET_DEPTH} deep: {chain}")
                continue
            state[ref] = 1
            path.append(ref)
            todo.append(self._references(ref))
        for set_name in order[:-1]:
            self.resolve_set(set_name, self.sets.key_at.get(set_name, at), [name])

    def _references(self, name: str) -> list[tuple[str, Where]]:
        """The sets that set ``name``'s items (``clear`` lists included) name, with where they name them."""
        out: list[tuple[str, Where]] = []
        lists = [self.sets.get(name)]
        while lists:
            items = lists.pop()
            if not isinstance(items, YSeq):
                continue
            for item in items:
                if isinstance(item, YMap) and len(item) == 1:
                    kind = next(iter(item))
                    value = item[kind]
                    if kind == "set" and isinstance(value, str) and value in self.sets:
                        out.append((value, item.value_at[kind]))
                    elif kind == "clear":
                        lists.append(value)
        out.reverse()
        return out

    def resolve_set(self, name: str, at: Where, stack: list[str]) -> Any:
        """The cells of set ``name`` -> the item that placed each (``BAD`` after an issue)."""
        if name in self.expanded:
            return self.expanded[name]
        if not stack:
            self._prepare(name, at)
            if name in self.expanded:
                return self.expanded[name]
        path = f"obstacle_sets.{name}"
        if name in stack:
            loop = " -> ".join(stack[stack.index(name):] + [name])
            return self.b.error(at, path, f"obstacle sets include each other: {loop}")
        items = self.sets[name]
        if items is None:
            cells: Any = {}
        elif not isinstance(items, YSeq):
            cells = self.b.error(self.sets.value_at[name], path, f"expected a list of obstacles, got {type_name(items)}")
        else:
            cells = self.resolve_items(items, path, stack + [name])
        self.expanded[name] = cells
        return cells

    def resolve_items(self, items: YSeq, path: str, stack: list[str]) -> Any:
        """The cells of a list of obstacle items, applied in order -> the item that placed each."""
        if self.b.grid is None:
            return BAD
        cells: dict[int, str] = {}
        ok = True
        for i, (item, at) in enumerate(zip(items, items.item_at)):
            sub = f"{path}[{i}]"
            if isinstance(item, YMap) and len(item) == 1 and next(iter(item)) == "clear":
                removed = self._clear(item, sub, stack)
                if removed is BAD:
                    ok = False
                else:
                    for c in removed:
                        cells.pop(c, None)
                continue
            got = self.item(item, at, sub, stack, cells)
            if got is BAD:
                ok = False
                continue
            for c in got:
                cells.setdefault(int(c), sub)
        return cells if ok else BAD

    def _clear(self, item: YMap, path: str, stack: list[str]) -> Any:
        value, at = item["clear"], item.value_at["clear"]
        if not isinstance(value, YSeq):
            return self.b.error(at, f"{path}.clear", f"expected a list of obstacle items to clear, got {type_name(value)}")
        got = self.resolve_items(value, f"{path}.clear", stack)
        return got

    def item(self, item: Any, at: Where, path: str, stack: list[str], so_far: dict[int, str]) -> Any:
        b = self.b
        grid = b.grid
        assert grid is not None
        if not isinstance(item, YMap):
            c = b.cell(item, at, path)
            return BAD if c is BAD or not self.charge(1, at, path) else [c]
        if len(item) != 1:
            keys = ", ".join(item) or "none"
            return b.error(at, path, f"an obstacle item has exactly one key ({', '.join(PRIMITIVES)}); got {keys}")
        kind = next(iter(item))
        value, vat = item[kind], item.value_at[kind]
        sub = f"{path}.{kind}"
        if kind not in PRIMITIVES:
            return b.error(item.key_at[kind], sub, f"unknown obstacle primitive {kind!r}{did_you_mean(kind, PRIMITIVES)}; primitives: {', '.join(PRIMITIVES)}")
        if kind == "line":
            if not isinstance(value, YSeq) or len(value) < 2:
                return b.error(vat, sub, f"expected a list of at least 2 cells, got {shown(value)}")
            ends = [b.cell(v, a, f"{sub}[{i}]") for i, (v, a) in enumerate(zip(value, value.item_at))]
            if BAD in ends or not self.charge((len(ends) - 1) * (2 * grid.radius + 1), vat, sub):
                return BAD
            return primitives.polyline(grid, ends)
        if kind == "set":
            if not isinstance(value, str):
                return b.error(vat, sub, f"expected the name of an obstacle set, got {type_name(value)}")
            if value not in self.sets:
                return b.error(vat, sub, f"unknown obstacle set {value!r}{did_you_mean(value, self.sets)}")
            got = self.resolve_set(value, vat, stack)
            if got is BAD or not self.charge(len(got), vat, sub):
                return BAD
            return list(got)
        if kind == "clear":  # pragma: no cover - handled by resolve_items
            return []
        params = self._params(value, vat, sub, kind)
        if params is BAD or not self.charge(_cost(grid, kind, params), vat, sub):
            return BAD
        if kind == "ring":
            return primitives.ring(grid, params["center"], params["radius"])
        if kind == "blob":
            return primitives.blob(grid, params["center"], params["radius"], params.get("density", 1.0), params.get("seed", 0))
        # random: fill the arena to the target density, counting what this list placed so far
        blocked = np.zeros(grid.size, dtype=bool)
        blocked[list(so_far)] = True
        keep = [c for c in (self.start, self.goal) if c is not None]
        density, seed, connected = params["density"], params.get("seed", 0), params.get("connected", True)
        want = primitives.fill_target(grid, blocked, density)
        got = primitives.random_fill(grid, blocked, density, seed, keep, connected)
        if len(got) < want:
            reached = (len(got) + int(blocked.sum())) / grid.size
            return b.error(vat, f"{sub}.density", f"density {density} cannot be reached without splitting the free cells "
                           f"(reached {reached:.3f}); lower it or set connected: false")
        return got

    def _params(self, value: Any, at: Where, path: str, kind: str) -> Any:
        b = self.b
        allowed = PRIMITIVES[kind] or ()
        if not isinstance(value, YMap):
            return b.error(at, path, f"expected a mapping with {', '.join(allowed)}, got {type_name(value)}")
        ok = True
        for k in value:
            if k not in allowed:
                b.error(value.key_at[k], f"{path}.{k}", f"unknown key {k!r}{did_you_mean(k, allowed)}; {kind} takes {', '.join(allowed)}")
                ok = False
        required = {"ring": ("center", "radius"), "blob": ("center", "radius"), "random": ("density",)}[kind]
        for k in required:
            if k not in value:
                b.error(value.where, path, f"{kind} needs {k}")
                ok = False
        out: dict[str, Any] = {}
        for k in value:
            if k not in allowed:
                continue
            v, vat, sub = value[k], value.value_at[k], f"{path}.{k}"
            if k == "center":
                got = b.cell(v, vat, sub)
            elif k == "radius":
                got = b.check_value(v, vat, "int", sub)
                if got is not BAD and got < 0:
                    got = b.error(vat, sub, f"must be >= 0, got {got}")
            elif k == "density":
                got = b.check_value(v, vat, "float", sub)
                if got is not BAD and not 0.0 <= got <= 1.0:
                    got = b.error(vat, sub, f"must be between 0 and 1 (a share of cells), got {got}")
            elif k == "seed":
                got = b.check_value(v, vat, "int", sub)
                if got is not BAD and got < 0:
                    got = b.error(vat, sub, f"must be >= 0, got {got}")
            else:
                got = b.check_value(v, vat, "bool", sub)
            if got is BAD:
                ok = False
            out[k] = got
        return out if ok else BAD

    def check_playable(self, cells: dict[int, str], path: str, at: Where) -> Any:
        """Start and goal free and the goal reachable from the start, with these obstacles."""
        b = self.b
        grid = b.grid
        assert grid is not None
        if not self.charge(grid.size, at, path):  # a search over the whole layout
            return BAD
        blocked = np.zeros(grid.size, dtype=bool)
        blocked[list(cells)] = True
        ok = True
        for key, c in (("start", self.start), ("goal", self.goal)):
            if c is not None and blocked[c]:
                where = b.position(b.doc, key) if key in b.doc else at
                b.error(where, key, f"{key} cell {c} is an obstacle of {path} (placed by {cells[c]})")
                ok = False
        if ok and self.start is not None and self.goal is not None and self.start != self.goal:
            if not primitives.reachable(grid, blocked, self.start)[self.goal]:
                where = b.position(b.doc, "goal") if "goal" in b.doc else at
                b.error(where, "goal", f"goal cell {self.goal} cannot be reached from start cell {self.start} with the obstacles of {path}")
                ok = False
        return cells if ok else BAD


def _cost(grid, kind: str, params: dict[str, Any]) -> int:
    """The most cells a ``ring``, ``blob`` or ``random`` item may place (or visit), known before it runs."""
    if kind == "ring":
        return min(grid.size, 6 * max(1, params["radius"]))
    if kind == "blob":
        r = params["radius"]
        return min(grid.size, 3 * r * (r + 1) + 1)
    return RANDOM_FILL_WEIGHT * grid.size  # random: every cell drawn in turn, each with a test of its neighbours


#: A ``random`` item's cost per cell of the layout, relative to placing one cell (measured: its draw
#: tests each cell's neighbours, about 8 times the work of placing a listed cell).
RANDOM_FILL_WEIGHT = 8
