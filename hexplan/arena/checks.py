"""Checking a merged arena document and building the :class:`~hexplan.arena.model.Arena` from it.

:class:`ArenaBuilder` walks the document once, converting and range-checking every key, and records
each problem as a located :class:`~hexplan.errors.Issue` instead of stopping at the first, so that a
user sees all of them at once. Obstacle items are expanded by :mod:`hexplan.arena.obstacles`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path
from typing import Any, Iterable

from hexplan.arena import model
from hexplan.arena.presets import PRESETS
from hexplan.arena.schema import LAYOUT_KEYS, LIMITS, SECTIONS, TOP_KEYS, UNITS, KeySpec, all_key_paths, rule_path, section_keys
from hexplan.arena.sources import merge
from hexplan.arena.obstacles import ObstacleExpander
from hexplan.arena.yaml_positions import BAD, Where, YMap, YSeq, plain, shown, type_name, wrap
from hexplan.errors import ConfigError, HexplanError, Issue, did_you_mean
from hexplan.grid import HexGrid



@functools.lru_cache(maxsize=1)
def _all_leaf_names() -> dict[str, tuple[str, ...]]:
    out: dict[str, tuple[str, ...]] = {}
    for p in all_key_paths():
        if "." in p:
            leaf = p.rsplit(".", 1)[-1]
            out[leaf] = out.get(leaf, ()) + (p,)
    return out


class ArenaBuilder:
    """Checks a merged document and builds the :class:`Arena`, recording every problem on the way."""

    def __init__(self, doc: YMap, label: str, issues: list[Issue], components: bool):
        self.doc = doc
        self.label = label
        self.issues = issues
        self.check_components = components
        self.grid: HexGrid | None = None
        self.locations: dict[str, tuple[str, int, int]] = {}

    # -- recording -------------------------------------------------------------------------------

    def error(self, where: Where, path: str, message: str) -> object:
        self.issues.append(where.issue(path, message))
        return BAD

    def _record_locations(self, node: Any, path: str) -> None:
        if isinstance(node, YMap):
            for k, v in node.items():
                sub = f"{path}.{k}" if path else k
                at = node.value_at[k]
                self.locations[sub] = (at.file, at.line, at.col)
                self._record_locations(v, sub)
        elif isinstance(node, YSeq):
            for i, (v, at) in enumerate(zip(node, node.item_at)):
                sub = f"{path}[{i}]"
                self.locations[sub] = (at.file, at.line, at.col)
                self._record_locations(v, sub)

    # -- the whole file --------------------------------------------------------------------------

    def build(self) -> model.Arena | None:
        doc = self.doc
        for key in doc:
            if key not in TOP_KEYS:
                self._unknown_key(doc, key, "", TOP_KEYS)
        rules = self._rules(doc)
        preset = wrap(PRESETS.get(rules, {}), Where(f"(preset {rules})"))
        doc = merge(preset, doc) if isinstance(preset, YMap) else doc
        self._record_locations(doc, "")

        name = self._string(doc, "name", Path(self.label).stem)
        description = self._string(doc, "description", "")
        radius, spacing = self._layout(doc)
        if radius is not BAD:
            self.grid = HexGrid(radius)
        start = self._cell_key(doc, "start", 0)
        goal = self._cell_key(doc, "goal", -1 if self.grid is None else self.grid.goal)

        if isinstance(start, int) and start == goal:
            self.error(self.position(doc, "goal"), "goal", f"goal and start are the same cell ({goal})")
        sections: dict[str, Any] = {}
        for name_, cls in SECTIONS.items():
            if name_ != "model":
                sections[name_] = self._section(doc, name_, cls, name_)
        sections["model"] = self._model(doc, sections["predator"])
        obstacles, set_name = self._obstacles(doc, start, goal)
        plugins = self._plugins(doc)
        predator = sections["predator"]
        if predator is not BAD and predator.spawn.rule == "cells" and not predator.spawn.cells:
            self.error(self.position(doc, "predator.spawn"), "predator.spawn.cells",
                       "the 'cells' spawn rule needs at least one cell in predator.spawn.cells")
        self._check_spawn_cells(doc, obstacles)
        if self.check_components:
            self._check_components(plugins)
        if self.issues or any(v is BAD for v in (radius, spacing, start, goal, obstacles, plugins, *sections.values())):
            return None
        try:
            return model.Arena(
                name=name, radius=radius, spacing=spacing, obstacles=obstacles, obstacle_set=set_name,
                start=start, goal=goal, rules=rules, plugins=plugins, source=self.label,
                description=description, locations=self.locations, **sections,
            )
        except (TypeError, ValueError) as exc:  # a model invariant the checks above missed
            self.error(Where(self.label), "", f"invalid arena: {exc}")
            return None

    def _model(self, doc: YMap, predator: Any) -> Any:
        """``model:``: the planners' model, each key it sets over the world's (``None``: none set)."""
        node = doc.get("model")
        if node is None:
            return None
        if not isinstance(node, YMap):
            return self.error(doc.value_at["model"], "model", f"expected a mapping of model keys, got {type_name(node)}")
        for k in node:
            if k != "predator":
                self._unknown_key(node, k, "model", ("predator",))
        own = node.get("predator")
        if own is None:
            return None
        if not isinstance(own, YMap):
            return self.error(node.value_at["predator"], "model.predator",
                              f"expected a mapping of model.predator keys, got {type_name(own)}")
        rule = self._overlay(own, predator if predator is not BAD else model.PredatorRule(), "model.predator")
        return BAD if rule is BAD or predator is BAD else model.ModelRule(predator=rule)

    def _overlay(self, node: YMap, base: Any, path: str) -> Any:
        """``base`` (a rule dataclass) with the keys ``node`` sets, each checked as the section's own."""
        specs = section_keys(type(base), path)
        changes: dict[str, Any] = {}
        bad = False
        for k in node:
            if k not in specs:
                self._unknown_key(node, k, path, specs)
                bad = True
                continue
            spec = specs[k]
            if spec.kind == "section" and node[k] is None:
                continue  # an empty sub-section (`spawn:`) changes nothing
            if spec.kind == "section" and isinstance(node[k], YMap):
                value = self._overlay(node[k], getattr(base, k), spec.path)
            else:
                value = self._key_value(node, k, spec)
            if value is BAD:
                bad = True
            else:
                changes[k] = value
        return BAD if bad else dataclasses.replace(base, **changes)

    def _check_spawn_cells(self, doc: YMap, obstacles: Any) -> None:
        """Each listed spawn cell that is an obstacle, whatever else is wrong with the list (all at once)."""
        node: Any = doc
        for part in ("predator", "spawn", "cells"):
            node = node.get(part) if isinstance(node, YMap) else None
        if obstacles is BAD or not isinstance(node, YSeq):
            return
        blocked = set(obstacles)
        for i, (value, at) in enumerate(zip(node, node.item_at)):
            path = f"predator.spawn.cells[{i}]"
            c = self.cell(value, at, path)  # an off-arena cell is reported again here: issues are deduplicated
            if isinstance(c, int) and c in blocked:
                self.error(at, path, f"cell {c} is an obstacle")

    def position(self, doc: YMap, path: str) -> Where:
        """Position of the value at ``path`` (or of its nearest enclosing key)."""
        node: Any = doc
        where = doc.where
        for part in path.split("."):
            if not isinstance(node, YMap) or part not in node:
                break
            where = node.value_at[part]
            node = node[part]
        return where

    def _unknown_key(self, node: YMap, key: str, prefix: str, choices: Iterable[str]) -> None:
        path = f"{prefix}.{key}" if prefix else key
        # A key put at the wrong level (`radius:` at the top for layout.radius) before a near spelling.
        elsewhere = [p for p in _all_leaf_names().get(key, ()) if p != path]
        if elsewhere:
            hint = f" (did you mean {' or '.join(repr(p) for p in elsewhere)}?)"
        else:
            hint = did_you_mean(key, choices)
        known = ", ".join(choices)
        self.error(node.key_at[key], path, f"unknown key {key!r}{hint}; known keys here: {known}")

    def _rules(self, doc: YMap) -> str:
        if "rules" not in doc:
            return "paper"
        value = doc["rules"]
        if isinstance(value, str) and value in PRESETS:
            return value
        if isinstance(value, str):
            message = f"unknown rule preset {value!r}{did_you_mean(value, PRESETS)}"
        else:
            message = f"expected the name of a rule preset, got {type_name(value)}"
        self.error(doc.value_at["rules"], "rules", f"{message}; presets: {', '.join(PRESETS)}")
        return "paper"

    def _string(self, doc: YMap, key: str, default: str) -> str:
        if key not in doc or doc[key] is None:
            return default
        value = doc[key]
        if not isinstance(value, str):
            self.error(doc.value_at[key], key, f"expected a string, got {type_name(value)}")
            return default
        return value

    def _layout(self, doc: YMap) -> tuple[Any, Any]:
        node = doc.get("layout")
        if node is None:
            return 10, 0.1097
        if not isinstance(node, YMap):
            self.error(doc.value_at["layout"], "layout", f"expected a mapping with {', '.join(LAYOUT_KEYS)}, got {type_name(node)}")
            return BAD, BAD
        for key in node:
            if key not in LAYOUT_KEYS:
                self._unknown_key(node, key, "layout", LAYOUT_KEYS)
        radius = self._scalar(node, "radius", "int", 10, "layout.radius")
        spacing = self._scalar(node, "spacing", "float", 0.1097, "layout.spacing")
        return radius, spacing

    # -- typed values ----------------------------------------------------------------------------

    def _scalar(self, node: YMap, key: str, kind: str, default: Any, path: str, choices: tuple[str, ...] = ()) -> Any:
        if key not in node:
            return default
        return self.check_value(node[key], node.value_at[key], kind, path, choices)

    def check_value(self, value: Any, at: Where, kind: str, path: str, choices: tuple[str, ...] = ()) -> Any:
        """``value`` converted to ``kind`` (``int``, ``float``, ``bool``, ``str``, ``enum``) and range-checked."""
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                return self.error(at, path, f"expected an integer, got {shown(value)}")
        elif kind == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return self.error(at, path, f"expected a number, got {shown(value)}")
            value = float(value)
            if not math.isfinite(value):
                return self.error(at, path, f"expected a finite number, got {value}")
        elif kind == "bool":
            if not isinstance(value, bool):
                return self.error(at, path, f"expected true or false, got {shown(value)}")
        elif kind == "str":
            if not isinstance(value, str):
                return self.error(at, path, f"expected a string, got {shown(value)}")
        elif kind == "enum":
            if not isinstance(value, str) or value not in choices:
                got = repr(value) if isinstance(value, str) else shown(value)
                hint = did_you_mean(value, choices) if isinstance(value, str) else ""
                return self.error(at, path, f"expected one of {', '.join(choices)}; got {got}{hint}")
        limit = LIMITS.get(rule_path(path))
        if limit is not None and isinstance(value, (int, float)) and not isinstance(value, bool):
            why = limit.check(value)
            if why:
                units = f" ({unit(path)})" if unit(path) else ""
                return self.error(at, path, f"{why}, got {value}{units}")
        return value

    def _section(self, doc: YMap, key: str, cls: type, path: str) -> Any:
        node = doc.get(key)
        if node is None:
            return cls()
        if not isinstance(node, YMap):
            return self.error(doc.value_at[key], path, f"expected a mapping of {path} keys, got {type_name(node)}")
        return self._overlay(node, cls(), path)

    def _key_value(self, node: YMap, key: str, spec: KeySpec) -> Any:
        value, at = node[key], node.value_at[key]
        if spec.kind == "section":
            return self._section(node, key, spec.section, spec.path)  # type: ignore[arg-type]
        if spec.kind == "cells":
            return self._cells(value, at, spec.path)
        if spec.kind.startswith("component:"):
            return self.check_value(value, at, "str", spec.path)
        if spec.kind == "any":
            return value
        return self.check_value(value, at, spec.kind, spec.path, spec.choices)

    # -- cells -----------------------------------------------------------------------------------

    def cell(self, value: Any, at: Where, path: str) -> Any:
        """A cell id from an id or ``[x, y]`` doubled coordinates, checked against the arena."""
        grid = self.grid
        if isinstance(value, int) and not isinstance(value, bool):
            if grid is None:
                return BAD
            if not 0 <= value < grid.size:
                return self.error(at, path, f"cell {value} is off the arena (ids run from 0 to {grid.size - 1} for radius {grid.radius})")
            return value
        if isinstance(value, list) and len(value) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            x, y = value
            if grid is None:
                return BAD
            if (x + y) % 2:
                return self.error(at, path, f"[{x}, {y}] is not a cell: doubled coordinates have x + y even")
            if not grid.contains(x, y):
                return self.error(at, path, f"[{x}, {y}] is off the arena (radius {grid.radius}: |y| <= {grid.radius}, |x| + |y| <= {2 * grid.radius})")
            return grid.id_of(x, y)
        return self.error(at, path, f"expected a cell (an id, or [x, y] doubled coordinates), got {shown(value)}")

    def _cell_key(self, doc: YMap, key: str, default: int) -> Any:
        if key not in doc:
            return default
        return self.cell(doc[key], doc.value_at[key], key)

    def _cells(self, value: Any, at: Where, path: str) -> Any:
        if value is None:
            return ()
        if not isinstance(value, YSeq):
            return self.error(at, path, f"expected a list of cells, got {type_name(value)}")
        cells = [self.cell(v, a, f"{path}[{i}]") for i, (v, a) in enumerate(zip(value, value.item_at))]
        if any(c is BAD for c in cells):
            return BAD
        return tuple(sorted(set(cells)))

    # -- obstacles -------------------------------------------------------------------------------

    def _obstacles(self, doc: YMap, start: Any, goal: Any) -> tuple[Any, str]:
        sets = doc.get("obstacle_sets")
        if "obstacle_sets" in doc and sets is not None and not isinstance(sets, YMap):
            self.error(doc.value_at["obstacle_sets"], "obstacle_sets", f"expected a mapping of set names to lists of obstacles, got {type_name(sets)}")
            sets = None
        sets = sets if isinstance(sets, YMap) else YMap(doc.where)
        selected: Any = doc.get("obstacles")
        select_at = doc.value_at.get("obstacles", doc.where)
        select_path = "obstacles"
        if doc.get("obstacle_set") is not None:
            selected, select_at, select_path = doc["obstacle_set"], doc.value_at["obstacle_set"], "obstacle_set"
            if not isinstance(selected, str):
                self.error(select_at, select_path, f"expected the name of an obstacle set, got {type_name(selected)}")
                selected = BAD
        elif "obstacles" not in doc and sets:
            if "default" in sets:
                selected, select_at = "default", sets.key_at["default"]
            else:
                self.error(doc.key_at["obstacle_sets"], "obstacles",
                           f"several obstacle sets and none chosen: add obstacles: NAME (one of {', '.join(sets)})")
                selected = BAD
        expander = ObstacleExpander(self, sets, start, goal)
        # Every set is checked, used or not: a file offers all of them (and --set can pick any).
        checked: dict[str, Any] = {}
        for set_name in sets:
            cells = expander.resolve_set(set_name, sets.key_at[set_name], [])
            if cells is not BAD:
                cells = expander.check_playable(cells, f"obstacle_sets.{set_name}", sets.key_at[set_name])
            checked[set_name] = cells
        if selected is BAD:
            return BAD, ""
        if selected is None:
            return (), ("none" if "obstacles" not in doc else "inline")
        if isinstance(selected, str):
            if selected not in sets:
                known = ", ".join(sets) or "none: add obstacle_sets"
                return self.error(select_at, select_path, f"unknown obstacle set {selected!r}{did_you_mean(selected, sets)}; sets: {known}"), ""
            cells = checked[selected]
            return (BAD if cells is BAD else tuple(sorted(cells))), selected
        if isinstance(selected, YSeq):
            cells = expander.resolve_items(selected, "obstacles", [])
            if cells is not BAD:
                cells = expander.check_playable(cells, "obstacles", select_at)
            return (BAD if cells is BAD else tuple(sorted(cells))), "inline"
        return self.error(select_at, select_path, f"expected the name of an obstacle set or a list of obstacles, got {type_name(selected)}"), ""

    # -- plugins ---------------------------------------------------------------------------------

    def _plugins(self, doc: YMap) -> Any:
        node = doc.get("plugins")
        if node is None:
            return {}
        if not isinstance(node, YMap):
            return self.error(doc.value_at["plugins"], "plugins", f"expected a mapping of component names to their parameters, got {type_name(node)}")
        out: dict[str, dict[str, Any]] = {}
        bad = False
        for name, section in node.items():
            if section is None:
                out[name] = {}
            elif not isinstance(section, YMap):
                self.error(node.value_at[name], f"plugins.{name}", f"expected a mapping of parameters, got {type_name(section)}")
                bad = True
            else:
                out[name] = plain(section)
        return BAD if bad else out

    def _check_components(self, plugins: Any) -> None:
        from hexplan.arena.params import build_params
        from hexplan.plugins import KINDS, registry

        try:
            reg = registry()
        except HexplanError as exc:
            self.error(Where(self.label), "", f"cannot load plugins: {exc}")
            return
        section_ = self.doc.get("predator")
        name = section_.get("plugin") if isinstance(section_, YMap) else None
        if isinstance(name, str):
            predators = reg.names("predator")
            if name not in predators:
                self.error(self.position(self.doc, "predator.plugin"), "predator.plugin",
                           f"unknown predator {name!r}{did_you_mean(name, predators)}; available: "
                           f"{', '.join(predators) or '(none)'}{_failed_hint(reg, name)}")
        if plugins is BAD:
            return
        known: dict[str, Any] = {}
        for kind in KINDS:
            for n in reg.names(kind):
                known.setdefault(n, reg.get(kind, n))
        section = self.doc.get("plugins")
        located = _Located(self.label, self.locations)
        for name, raw in plugins.items():
            path = f"plugins.{name}"
            if name not in known:
                at = section.key_at[name] if isinstance(section, YMap) and name in section.key_at else Where(self.label)
                self.error(at, path, f"unknown component {name!r}{did_you_mean(name, known)}; available: "
                           f"{', '.join(sorted(known)) or '(none)'}{_failed_hint(reg, name)}")
                continue
            try:
                build_params(known[name].params_type, raw, path, located)
            except ConfigError as exc:
                self.issues.extend(exc.issues)


def _failed_hint(reg: Any, name: str) -> str:
    """Why a component may be missing: a plugin of that name that failed to load."""
    for p in reg.failures:
        if p.name == name:
            return f" (plugin {name!r} from {p.distribution} failed to load: {p.error})"
    return ""


@dataclasses.dataclass(frozen=True)
class _Located:
    """What :func:`build_params` needs of an arena (its positions) before the arena exists."""

    source: str
    locations: dict[str, tuple[str, int, int]]


def unit(path: str) -> str:
    return UNITS.get(rule_path(path), "")
