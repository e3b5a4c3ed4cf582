"""Loading arena files: ``extends``, ``--set`` overrides, presets, obstacle primitives and validation.

:func:`load_arena` reads a YAML arena file (see docs/arena-dsl.md), merges the files it extends,
applies ``--set`` overrides and the rule preset, expands obstacle primitives to cell ids and checks
everything, collecting **all** problems before raising one :class:`~hexplan.errors.ConfigError`
whose issues read ``file:line:col: key.path: message``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import yaml

from hexplan.arena import model, primitives
from hexplan.arena.presets import PRESETS
from hexplan.arena.schema import (
    LAYOUT_KEYS, LIMITS, PRIMITIVES, SECTIONS, TOP_KEYS, UNITS, KeySpec, all_key_paths, section_keys,
)
from hexplan.arena.yaml_positions import Where, YMap, YSeq, make_issue, plain, read_yaml, type_name, wrap
from hexplan.errors import ConfigError, HexplanError, Issue, did_you_mean
from hexplan.grid import HexGrid

#: Where values given on the command line come from, in messages.
OVERRIDE = Where("--set")

_BAD = object()  # a value that failed validation (its issue is already recorded)


def parse_overrides(pairs: Iterable[str]) -> list[tuple[str, Any]]:
    """``key.path=value`` strings (``--set``) -> (key path, value parsed as YAML).

    ``--set lppo.k=20`` gives ``("lppo.k", 20)``; ``--set obstacles=[1,2]`` a list;
    ``--set rules=cellworld-2022`` a string. Raises :class:`ConfigError` listing every malformed pair.
    """
    out: list[tuple[str, Any]] = []
    issues: list[Issue] = []
    for pair in pairs:
        key, sep, text = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            issues.append(make_issue("--set", 0, 0, pair, "expected key.path=value"))
            continue
        if any(not part for part in key.split(".")):
            issues.append(make_issue("--set", 0, 0, key, "a key path is names joined by dots, such as lppo.k"))
            continue
        try:
            value = yaml.safe_load(text) if text.strip() else None
        except yaml.YAMLError as exc:
            problem = getattr(exc, "problem", None) or "invalid YAML"
            issues.append(make_issue("--set", 0, 0, key, f"the value {text!r} is not YAML: {problem}"))
            continue
        except RecursionError:
            issues.append(make_issue("--set", 0, 0, key, "the value is nested too deeply"))
            continue
        out.append((key, value))
    if issues:
        raise ConfigError(issues)
    return out


def load_arena(path: str | Path, overrides: Iterable[tuple[str, Any]] = (), *, components: bool = True) -> model.Arena:
    """Read, resolve and validate an arena file.

    Parameters
    ----------
    path : the arena file (YAML).
    overrides : ``(key.path, value)`` pairs applied over the file (see :func:`parse_overrides`);
        their problems are reported with ``--set`` as their source.
    components : check component names (``predator.plugin``, the keys of ``plugins:``) and their
        parameters against the loaded plugins (:func:`hexplan.plugins.registry`).

    Returns
    -------
    The validated :class:`~hexplan.arena.model.Arena`.

    Raises
    ------
    ConfigError
        With every problem found, each located ``file:line:col`` (or ``--set``).
    """
    label = str(path)
    issues: list[Issue] = []
    doc = _resolve(Path(path), label, [], issues, None)
    if doc is None:
        raise ConfigError(issues)
    _apply_overrides(doc, overrides, issues)
    arena = _Builder(doc, label, issues, components).build()
    if issues or arena is None:
        raise ConfigError(_sorted(issues))
    return arena


def _sorted(issues: list[Issue]) -> list[Issue]:
    # Files in the order met, then by position; --set last. Stable, so ties keep discovery order.
    order: dict[str, int] = {}
    for i in issues:
        order.setdefault(i.file, len(order) + (1000 if i.file == "--set" else 0))
    seen: set[Issue] = set()
    unique = [i for i in issues if not (i in seen or seen.add(i))]
    return sorted(unique, key=lambda i: (order[i.file], i.line, i.col))


# ---------------------------------------------------------------------------------------------------
# Files, extends and overrides


def _resolve(path: Path, label: str, stack: list[Path], issues: list[Issue], via: tuple[Where, str] | None) -> YMap | None:
    """The document at ``path`` with the files it extends merged under it (``None`` after an issue)."""
    if via is not None and not path.is_file():
        where, text = via
        hint = ""
        if path.parent.is_dir():
            hint = did_you_mean(path.name, sorted(p.name for p in path.parent.glob("*.yaml")))
        issues.append(where.issue("extends", f"no arena file {text!r} (looked for {_show(path)}){hint}"))
        return None
    try:
        doc = read_yaml(path, label)
    except ConfigError as exc:
        issues.extend(exc.issues)
        return None
    if doc is None:
        issues.append(make_issue(label, 0, 0, "", "the file is empty: an arena file is a mapping of keys such as name, layout and obstacles (see docs/arena-dsl.md)"))
        return None
    if not isinstance(doc, YMap):
        issues.append(make_issue(label, 1, 1, "", f"an arena file is a mapping of keys such as name, layout and obstacles, not {type_name(doc)}"))
        return None
    if "extends" not in doc:
        return doc
    text = doc["extends"]
    where = doc.value_at["extends"]
    if not isinstance(text, str) or not text.strip():
        issues.append(where.issue("extends", f"expected the path of another arena file, got {type_name(text)}"))
        doc.drop("extends")
        return doc
    base_path = (path.parent / text).resolve()
    here = path.resolve()
    chain = stack + [here]
    if base_path in chain:
        loop = " -> ".join(_show(p) for p in chain[chain.index(base_path):] + [base_path])
        issues.append(where.issue("extends", f"extends itself: {loop}"))
        doc.drop("extends")
        return doc
    base_label = os.path.normpath(os.path.join(os.path.dirname(label), text))
    base = _resolve(base_path, base_label, chain, issues, (where, text))
    doc.drop("extends")
    if base is None:
        return doc
    # What describes a file is not inherited: the child is its own arena.
    for key in ("name", "description"):
        base.drop(key)
    return merge(base, doc)


def _show(p: Path) -> str:
    try:
        return os.path.relpath(p)
    except ValueError:
        return str(p)


def merge(base: YMap, top: YMap) -> YMap:
    """``top`` over ``base``: mappings merge key by key, anything else in ``top`` replaces (positions kept)."""
    out = YMap(top.where)
    for k, v in base.items():
        out.put(k, v, base.key_at[k], base.value_at[k])
    for k, v in top.items():
        if v is None and isinstance(out.get(k), YMap):
            continue  # an empty section (`predator:`) changes nothing
        if isinstance(v, YMap) and isinstance(out.get(k), YMap):
            v = merge(out[k], v)
        out.put(k, v, top.key_at[k], top.value_at[k])
    return out


def _apply_overrides(doc: YMap, overrides: Iterable[tuple[str, Any]], issues: list[Issue]) -> None:
    for key, value in overrides:
        parts = key.split(".")
        node = doc
        for i, part in enumerate(parts[:-1]):
            nxt = node.get(part)
            if nxt is None:
                nxt = YMap(OVERRIDE)
                node.put(part, nxt, OVERRIDE, OVERRIDE)
            elif not isinstance(nxt, YMap):
                issues.append(OVERRIDE.issue(key, f"{'.'.join(parts[:i + 1])} is {type_name(nxt)}, not a mapping of keys"))
                break
            node = nxt
        else:
            node.put(parts[-1], wrap(value, OVERRIDE), OVERRIDE, OVERRIDE)


# ---------------------------------------------------------------------------------------------------
# Validation and construction


@functools.lru_cache(maxsize=1)
def _all_leaf_names() -> dict[str, tuple[str, ...]]:
    out: dict[str, tuple[str, ...]] = {}
    for p in all_key_paths():
        if "." in p:
            leaf = p.rsplit(".", 1)[-1]
            out[leaf] = out.get(leaf, ()) + (p,)
    return out


class _Builder:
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
        return _BAD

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
        if radius is not _BAD:
            self.grid = HexGrid(radius)
        start = self._cell_key(doc, "start", 0)
        goal = self._cell_key(doc, "goal", -1 if self.grid is None else self.grid.goal)

        if isinstance(start, int) and start == goal:
            self.error(self._at(doc, "goal"), "goal", f"goal and start are the same cell ({goal})")
        sections: dict[str, Any] = {}
        for name_, cls in SECTIONS.items():
            sections[name_] = self._section(doc, name_, cls, name_)
        obstacles, set_name = self._obstacles(doc, start, goal)
        plugins = self._plugins(doc)
        predator = sections["predator"]
        if predator is not _BAD:
            self._check_spawn(doc, predator, obstacles)
        if self.check_components:
            self._check_components(plugins)
        if self.issues or any(v is _BAD for v in (radius, spacing, start, goal, obstacles, plugins, *sections.values())):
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

    def _check_spawn(self, doc: YMap, predator: model.PredatorRule, obstacles: Any) -> None:
        if predator.spawn.rule == "cells" and not predator.spawn.cells:
            self.error(self._at(doc, "predator.spawn"), "predator.spawn.cells",
                       "the 'cells' spawn rule needs at least one cell in predator.spawn.cells")
        if obstacles is _BAD:
            return
        blocked = set(obstacles)
        listed = self._at(doc, "predator.spawn.cells")
        for c in predator.spawn.cells:
            if c in blocked:
                self.error(listed, "predator.spawn.cells", f"cell {c} is an obstacle")

    def _at(self, doc: YMap, path: str) -> Where:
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
            return _BAD, _BAD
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
                return self.error(at, path, f"expected an integer, got {_shown(value)}")
        elif kind == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return self.error(at, path, f"expected a number, got {_shown(value)}")
            value = float(value)
            if not math.isfinite(value):
                return self.error(at, path, f"expected a finite number, got {value}")
        elif kind == "bool":
            if not isinstance(value, bool):
                return self.error(at, path, f"expected true or false, got {_shown(value)}")
        elif kind == "str":
            if not isinstance(value, str):
                return self.error(at, path, f"expected a string, got {_shown(value)}")
        elif kind == "enum":
            if not isinstance(value, str) or value not in choices:
                shown = repr(value) if isinstance(value, str) else _shown(value)
                hint = did_you_mean(value, choices) if isinstance(value, str) else ""
                return self.error(at, path, f"expected one of {', '.join(choices)}; got {shown}{hint}")
        limit = LIMITS.get(path)
        if limit is not None and isinstance(value, (int, float)) and not isinstance(value, bool):
            why = limit.check(value)
            if why:
                unit = f" ({_unit(path)})" if _unit(path) else ""
                return self.error(at, path, f"{why}, got {value}{unit}")
        return value

    def _section(self, doc: YMap, key: str, cls: type, path: str) -> Any:
        node = doc.get(key)
        if node is None:
            return cls()
        if not isinstance(node, YMap):
            return self.error(doc.value_at[key], path, f"expected a mapping of {path} keys, got {type_name(node)}")
        specs = section_keys(cls, path)
        kwargs: dict[str, Any] = {}
        bad = False
        for k in node:
            if k not in specs:
                self._unknown_key(node, k, path, specs)
                bad = True
        for k, spec in specs.items():
            if k not in node:
                continue
            value = self._key_value(node, k, spec)
            if value is _BAD:
                bad = True
            else:
                kwargs[k] = value
        if bad:
            return _BAD
        return cls(**kwargs)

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
                return _BAD
            if not 0 <= value < grid.size:
                return self.error(at, path, f"cell {value} is off the arena (ids run from 0 to {grid.size - 1} for radius {grid.radius})")
            return value
        if isinstance(value, list) and len(value) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            x, y = value
            if grid is None:
                return _BAD
            if (x + y) % 2:
                return self.error(at, path, f"[{x}, {y}] is not a cell: doubled coordinates have x + y even")
            if not grid.contains(x, y):
                return self.error(at, path, f"[{x}, {y}] is off the arena (radius {grid.radius}: |y| <= {grid.radius}, |x| + |y| <= {2 * grid.radius})")
            return grid.id_of(x, y)
        return self.error(at, path, f"expected a cell (an id, or [x, y] doubled coordinates), got {_shown(value)}")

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
        if any(c is _BAD for c in cells):
            return _BAD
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
                selected = _BAD
        elif "obstacles" not in doc and sets:
            if "default" in sets:
                selected, select_at = "default", sets.key_at["default"]
            else:
                self.error(doc.key_at["obstacle_sets"], "obstacles",
                           f"several obstacle sets and none chosen: add obstacles: NAME (one of {', '.join(sets)})")
                selected = _BAD
        expander = _Obstacles(self, sets, start, goal)
        # Every set is checked, used or not: a file offers all of them (and --set can pick any).
        checked: dict[str, Any] = {}
        for set_name in sets:
            cells = expander.resolve_set(set_name, sets.key_at[set_name], [])
            if cells is not _BAD:
                cells = expander.check_playable(cells, f"obstacle_sets.{set_name}", sets.key_at[set_name])
            checked[set_name] = cells
        if selected is _BAD:
            return _BAD, ""
        if selected is None:
            return (), ("none" if "obstacles" not in doc else "inline")
        if isinstance(selected, str):
            if selected not in sets:
                known = ", ".join(sets) or "none: add obstacle_sets"
                return self.error(select_at, select_path, f"unknown obstacle set {selected!r}{did_you_mean(selected, sets)}; sets: {known}"), ""
            cells = checked[selected]
            return (_BAD if cells is _BAD else tuple(sorted(cells))), selected
        if isinstance(selected, YSeq):
            cells = expander.resolve_items(selected, "obstacles", [])
            if cells is not _BAD:
                cells = expander.check_playable(cells, "obstacles", select_at)
            return (_BAD if cells is _BAD else tuple(sorted(cells))), "inline"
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
        return _BAD if bad else out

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
                self.error(self._at(self.doc, "predator.plugin"), "predator.plugin",
                           f"unknown predator {name!r}{did_you_mean(name, predators)}; available: "
                           f"{', '.join(predators) or '(none)'}{_failed_hint(reg, name)}")
        if plugins is _BAD:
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


class _Obstacles:
    """Expands obstacle items of the sets (and an inline list) to cell ids."""

    def __init__(self, builder: _Builder, sets: YMap, start: Any, goal: Any):
        self.b = builder
        self.sets = sets
        self.start = start if isinstance(start, int) else None
        self.goal = goal if isinstance(goal, int) else None
        self.expanded: dict[str, Any] = {}

    def resolve_set(self, name: str, at: Where, stack: list[str]) -> Any:
        """The cells of set ``name`` -> the item that placed each (``_BAD`` after an issue)."""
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
            return _BAD
        cells: dict[int, str] = {}
        ok = True
        for i, (item, at) in enumerate(zip(items, items.item_at)):
            sub = f"{path}[{i}]"
            if isinstance(item, YMap) and len(item) == 1 and next(iter(item)) == "clear":
                removed = self._clear(item, sub, stack)
                if removed is _BAD:
                    ok = False
                else:
                    for c in removed:
                        cells.pop(c, None)
                continue
            got = self.item(item, at, sub, stack, cells)
            if got is _BAD:
                ok = False
                continue
            for c in got:
                cells.setdefault(int(c), sub)
        return cells if ok else _BAD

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
            return _BAD if c is _BAD else [c]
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
                return b.error(vat, sub, f"expected a list of at least 2 cells, got {_shown(value)}")
            ends = [b.cell(v, a, f"{sub}[{i}]") for i, (v, a) in enumerate(zip(value, value.item_at))]
            return _BAD if _BAD in ends else primitives.polyline(grid, ends)
        if kind == "set":
            if not isinstance(value, str):
                return b.error(vat, sub, f"expected the name of an obstacle set, got {type_name(value)}")
            if value not in self.sets:
                return b.error(vat, sub, f"unknown obstacle set {value!r}{did_you_mean(value, self.sets)}")
            got = self.resolve_set(value, vat, stack)
            return _BAD if got is _BAD else list(got)
        if kind == "clear":  # pragma: no cover - handled by resolve_items
            return []
        params = self._params(value, vat, sub, kind)
        if params is _BAD:
            return _BAD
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
                if got is not _BAD and got < 0:
                    got = b.error(vat, sub, f"must be >= 0, got {got}")
            elif k == "density":
                got = b.check_value(v, vat, "float", sub)
                if got is not _BAD and not 0.0 <= got <= 1.0:
                    got = b.error(vat, sub, f"must be between 0 and 1 (a share of cells), got {got}")
            elif k == "seed":
                got = b.check_value(v, vat, "int", sub)
                if got is not _BAD and got < 0:
                    got = b.error(vat, sub, f"must be >= 0, got {got}")
            else:
                got = b.check_value(v, vat, "bool", sub)
            if got is _BAD:
                ok = False
            out[k] = got
        return out if ok else _BAD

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
                where = b._at(b.doc, key) if key in b.doc else at
                b.error(where, key, f"{key} cell {c} is an obstacle of {path} (placed by {cells[c]})")
                ok = False
        if ok and self.start is not None and self.goal is not None and self.start != self.goal:
            if not primitives.reachable(grid, blocked, self.start)[self.goal]:
                where = b._at(b.doc, "goal") if "goal" in b.doc else at
                b.error(where, "goal", f"goal cell {self.goal} cannot be reached from start cell {self.start} with the obstacles of {path}")
                ok = False
        return cells if ok else _BAD


def _shown(value: Any) -> str:
    if isinstance(value, (YMap, YSeq, dict, list)) or value is None:
        return type_name(value)
    text = repr(value)
    return f"{type_name(value)} {text if len(text) <= 40 else text[:37] + '...'}"


def _unit(path: str) -> str:
    return UNITS.get(path, "")


