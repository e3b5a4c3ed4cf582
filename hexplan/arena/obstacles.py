"""Obstacle items (cells, ``line``, ``ring``, ``blob``, seeded ``random`` fill, ``set``, ``clear``) expanded to cell ids."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from hexplan.arena import primitives
from hexplan.arena.schema import PRIMITIVES
from hexplan.arena.yaml_positions import BAD, Where, YMap, YSeq, shown, type_name
from hexplan.errors import did_you_mean
from hexplan.grid import HexGrid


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

    def resolve_set(self, name: str, at: Where, stack: list[str]) -> Any:
        """The cells of set ``name`` -> the item that placed each (``BAD`` after an issue)."""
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
            return BAD if c is BAD else [c]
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
            return BAD if BAD in ends else primitives.polyline(grid, ends)
        if kind == "set":
            if not isinstance(value, str):
                return b.error(vat, sub, f"expected the name of an obstacle set, got {type_name(value)}")
            if value not in self.sets:
                return b.error(vat, sub, f"unknown obstacle set {value!r}{did_you_mean(value, self.sets)}")
            got = self.resolve_set(value, vat, stack)
            return BAD if got is BAD else list(got)
        if kind == "clear":  # pragma: no cover - handled by resolve_items
            return []
        params = self._params(value, vat, sub, kind)
        if params is BAD:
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
