"""The shape of the arena DSL: every key, its type, range, unit and meaning; and its JSON Schema.

The rule sections (``visibility``, ``lppo``, ``predator``, ...) are the dataclasses of
:mod:`hexplan.arena.model`: their fields are the keys, their annotations the types. What the
annotations cannot say (ranges, units, one-line help) is in :data:`LIMITS`, :data:`UNITS` and
:data:`HELP`, keyed by dotted key path. The loader validates against this description and
:func:`json_schema` turns it into a JSON Schema for editors (yaml-language-server).
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass
from typing import Any, Literal, get_args, get_origin

from hexplan.arena import model
from hexplan.arena.presets import PRESETS

#: DSL section -> the dataclass it fills.
SECTIONS: dict[str, type] = {
    "visibility": model.VisibilityRule,
    "paths": model.PathRule,
    "lppo": model.LppoRule,
    "predator": model.PredatorRule,
    "prey": model.PreyRule,
    "capture": model.CaptureRule,
    "rewards": model.Rewards,
    "episode": model.EpisodeRule,
    "model": model.ModelRule,
}


def rule_path(path: str) -> str:
    """The key of the world's rules that ``path`` mirrors: ``model.predator.speed`` is ``predator.speed``.

    The planners' model (``model.predator``) takes exactly the keys of ``predator``, with their types,
    ranges, units and help.
    """
    return path[len("model."):] if path.startswith("model.predator.") else path

#: Keys with a meaning the annotation does not carry: cells of the arena, component names.
SPECIAL_KINDS: dict[str, str] = {
    "predator.plugin": "component:predator",
    "predator.spawn.cells": "cells",
}


@dataclass(frozen=True)
class Limit:
    """An allowed range; ``None`` leaves that side open, ``strict`` excludes the bound itself."""

    low: float | None = None
    high: float | None = None
    low_strict: bool = False
    high_strict: bool = False

    def check(self, value: float) -> str | None:
        """Why ``value`` is out of range, or ``None``."""
        if self.low is not None and (value <= self.low if self.low_strict else value < self.low):
            return f"must be {'>' if self.low_strict else '>='} {_num(self.low)}"
        if self.high is not None and (value >= self.high if self.high_strict else value > self.high):
            return f"must be {'<' if self.high_strict else '<='} {_num(self.high)}"
        return None

    def describe(self) -> str:
        lo = "" if self.low is None else f"{_num(self.low)} {'<' if self.low_strict else '<='} "
        hi = "" if self.high is None else f" {'<' if self.high_strict else '<='} {_num(self.high)}"
        return f"{lo}value{hi}" if lo or hi else ""


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else str(x)


POSITIVE = Limit(0.0, None, low_strict=True)

#: The largest arena radius accepted: radius 100 is 30,301 cells (int16 cell ids and distances reach radius 103;
#: visibility, an all-pairs bool table, grows as cells squared: 918 MB at radius 100).
MAX_RADIUS = 100

LIMITS: dict[str, Limit] = {
    "layout.radius": Limit(1, MAX_RADIUS),
    "layout.spacing": POSITIVE,
    "visibility.tile_scale": Limit(0.0, 2.0, low_strict=True),
    "lppo.depth": Limit(1, 1000),
    "lppo.k": Limit(1),
    "lppo.percent": Limit(0.0, 100.0, low_strict=True),
    "predator.speed": Limit(0.0, 100.0, low_strict=True),
    "predator.randomness": Limit(0.0, 1.0),
    "predator.exploration_speed": Limit(0.0, 100.0),
    "predator.pursuit_speed": Limit(0.0, 100.0),
    "predator.spawn.min_distance": Limit(0.0),
    "prey.speed_mps": POSITIVE,
    "capture.radius": Limit(0.0),
    "rewards.discount": Limit(0.0, 1.0, low_strict=True),
    "episode.max_steps": Limit(1, 1_000_000),
}

UNITS: dict[str, str] = {
    "layout.radius": "cells",
    "layout.spacing": "metres",
    "visibility.tile_scale": "fraction of the exact tile circumradius",
    "predator.speed": "cells per prey step",
    "predator.randomness": "probability per sub-step or per turn (randomness_per)",
    "predator.exploration_speed": "cells per prey step; 0: speed",
    "predator.pursuit_speed": "cells per prey step; 0: speed",
    "predator.spawn.min_distance": "canonical units (arena diagonal = 1)",
    "prey.speed_mps": "metres per second",
    "capture.radius": "cell spacings",
    "lppo.percent": "% of free cells",
    "episode.max_steps": "prey steps",
}

HELP: dict[str, str] = {
    "name": "Arena name (default: the file name without .yaml). Not inherited through extends.",
    "description": "Free text about the arena. Not inherited through extends.",
    "extends": "Another arena file (path relative to this one) whose keys this file overrides.",
    "rules": "Rule preset the defaults come from; every key stays overridable.",
    "layout": "Size of the arena.",
    "layout.radius": "Hex radius: the arena has 3R(R+1)+1 cells (10: the paper's 331).",
    "layout.spacing": "Distance between neighbouring cell centres (the real arena: 0.1097 m).",
    "start": "The prey's entrance cell (default: cell 0, the west corner).",
    "goal": "The prey's goal cell (default: the last cell, the east corner).",
    "obstacles": "The obstacles: the name of one of obstacle_sets, or a list of obstacle items.",
    "obstacle_set": "Name of the obstacle set to use, overriding obstacles (handy as --set obstacle_set=NAME).",
    "obstacle_sets": "Named lists of obstacle items; obstacles or obstacle_set chooses one.",
    "visibility": "Line of sight between cell centres, blocked by obstacle tiles.",
    "visibility.tiles": "exact: pointy-top tiles that tile the layout; lab: the lab's tiles, rotated by 0.5236 degrees.",
    "visibility.touch": "Whether a sight line that only touches a tile (vertex or edge) is blocked.",
    "visibility.tile_scale": "Tile circumradius as a fraction of the exact one (spacing / sqrt 3).",
    "paths": "Shortest paths on the movement graph.",
    "paths.tie": "Among equal next hops: euclidean (nearest to the destination in straight line, the lab's) or first.",
    "lppo": "How the locations where planning pays off (LPPOs) are chosen.",
    "lppo.centrality": "eigenvector centrality, or the lab's truncated power iteration.",
    "lppo.depth": "Power-iteration steps of the truncated centrality.",
    "lppo.product": "Derivative product of absolute or signed derivatives.",
    "lppo.select": "top-k (distinct values downward until k cells, ties kept), threshold or percent.",
    "lppo.k": "Cells top-k selects at least.",
    "lppo.threshold": "Least derivative product threshold selects.",
    "lppo.percent": "Share of free cells percent selects (ties kept).",
    "lppo.endpoints": "Add start and goal to the LPPOs.",
    "lppo.options": "Which LPPOs a cell may branch to: unblocked (path passes no other LPPO, the lab's) or visible.",
    "lppo.zero_products": "skip: top-k and percent never select cells whose product is 0 (flat centrality); keep: they do when ties reach 0 (the lab's code).",
    "lppo.forward": "Keep a way forward: a cell with no option nearer the goal gets the first LPPO on its shortest path there (or the goal).",
    "predator": "The robot predator.",
    "predator.plugin": "The predator component (a plugin name, see hexplan plugins).",
    "predator.destinations": "Where it wanders when it does not see the prey: hidden cells (the paper) or visible ones (the lab's 2022 simulator).",
    "predator.candidates": "Cells that may be destinations: free, or open (free with 6 free neighbours).",
    "predator.speed": "Cells per prey step; the fractional part is the probability of one more step.",
    "predator.randomness": "Probability of a uniformly random move instead of the planned one (per sub-step or per turn: randomness_per).",
    "predator.randomness_per": "step: each sub-step may be random; turn: the whole turn is one random move, whatever the speed (the lab's 2022 simulator).",
    "predator.targeting": "step: re-target before every sub-step; turn: destination and behaviour fixed at the start of the turn, updated after it (the lab's 2022 simulator).",
    "predator.pursue_after_random_turn": "targeting turn only: a random turn also ends with the pursuit update (a prey seen from where it ended becomes the destination), as the lab's C++ does.",
    "predator.exploration_speed": "Speed while wandering (0: speed); the lab's 2022 simulator had separate speeds.",
    "predator.pursuit_speed": "Speed while pursuing a prey it sees or saw (0: speed).",
    "predator.own_cell": "Whether its own cell may be drawn as a destination (included: the lab's 2022 simulator; it idles one turn).",
    "predator.spawn": "Where the predator starts.",
    "predator.spawn.rule": "hidden-far-third (the paper), cellworld (the lab's spawn_locations_old rule) or cells.",
    "predator.spawn.min_distance": "cellworld rule: least distance from the start.",
    "predator.spawn.cells": "cells rule: the cells it may start in.",
    "prey": "The prey.",
    "prey.speed_mps": "The prey's speed in real time (a mouse: 0.76 m/s).",
    "model": "What the planners and belief filters assume, where it differs from the world they play.",
    "model.predator": "The planners' model of the predator: the keys of predator; each key not set is the world's.",
    "capture": "When the predator catches the prey.",
    "capture.rule": "same-cell, or radius: centres within radius cell spacings.",
    "capture.radius": "Capture distance of the radius rule.",
    "capture.line_of_sight": "The radius rule also needs the predator to see the prey.",
    "capture.checked": "hop: the predator's turn is checked after each hop; turn: only where the turn ends (the lab's 2022 simulator).",
    "rewards": "Rewards the planners optimise.",
    "rewards.step": "Reward per prey step.",
    "rewards.discount": "Discount factor per step.",
    "rewards.capture": "Reward when captured.",
    "rewards.goal": "Reward when the goal is reached.",
    "rewards.timeout": "Reward when the episode ends in a timeout (a failure, valued as a capture by default; 0: the end of step costs only).",
    "episode": "Episode limits.",
    "episode.max_steps": "Prey steps before a timeout (a failure).",
    "plugins": "Parameters of components by name: plugins: {tlppo: {horizon: 20}}.",
}

#: Keys of the top level, in the order the documentation gives them.
TOP_KEYS: tuple[str, ...] = (
    "name", "description", "extends", "rules", "layout", "start", "goal", "obstacles", "obstacle_set",
    "obstacle_sets", *SECTIONS, "plugins",
)
LAYOUT_KEYS: tuple[str, ...] = ("radius", "spacing")

#: Obstacle primitives: item key -> its parameters (``None``: the item's value is not a mapping).
PRIMITIVES: dict[str, tuple[str, ...] | None] = {
    "line": None,
    "ring": ("center", "radius"),
    "blob": ("center", "radius", "density", "seed"),
    "random": ("density", "seed", "connected"),
    "clear": None,
    "set": None,
}


@dataclass(frozen=True)
class KeySpec:
    """One key of a section: ``kind`` is ``int``, ``float``, ``bool``, ``str``, ``enum``, ``cells``,
    ``component:<kind>`` or ``section`` (then ``section`` is its dataclass)."""

    name: str
    path: str
    kind: str
    default: Any
    choices: tuple[str, ...] = ()
    limit: Limit | None = None
    section: type | None = None


def _kind_of(tp: Any) -> tuple[str, tuple[str, ...]]:
    if get_origin(tp) is Literal:
        return "enum", tuple(str(a) for a in get_args(tp))
    if tp is bool:
        return "bool", ()
    if tp is int:
        return "int", ()
    if tp is float:
        return "float", ()
    if tp is str:
        return "str", ()
    if dataclasses.is_dataclass(tp):
        return "section", ()
    return "any", ()


def section_keys(cls: type, prefix: str) -> dict[str, KeySpec]:
    """The keys of the section ``prefix`` that dataclass ``cls`` fills."""
    hints = typing.get_type_hints(cls)
    out: dict[str, KeySpec] = {}
    for f in dataclasses.fields(cls):
        path = f"{prefix}.{f.name}"
        tp = hints[f.name]
        kind, choices = _kind_of(tp)
        kind = SPECIAL_KINDS.get(rule_path(path), kind)
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else None)  # type: ignore[misc]
        out[f.name] = KeySpec(f.name, path, kind, default, choices, LIMITS.get(rule_path(path)),
                              tp if kind == "section" else None)
    return out


def all_key_paths() -> list[str]:
    """Every key path of the DSL (sections' keys included), for documentation and tests."""
    paths = list(TOP_KEYS) + [f"layout.{k}" for k in LAYOUT_KEYS]

    def walk(cls: type, prefix: str) -> None:
        for spec in section_keys(cls, prefix).values():
            paths.append(spec.path)
            if spec.section is not None:
                walk(spec.section, spec.path)

    for name, cls in SECTIONS.items():
        walk(cls, name)
    return paths


def preset_default(path: str, preset: str = "paper") -> Any:
    """The value a key takes in ``preset`` when the file does not set it (``None`` if it has none)."""
    parts = path.split(".")
    node: Any = PRESETS.get(preset, {})
    for p in parts:
        if not isinstance(node, dict) or p not in node:
            node = None
            break
        node = node[p]
    if node is not None:
        return node
    if parts[0] in SECTIONS:
        cls: Any = SECTIONS[parts[0]]
        for p in parts[1:]:
            spec = section_keys(cls, "")[p]
            if spec.section is None:
                return spec.default
            cls = spec.section
    return None


# ---------------------------------------------------------------------------------------------------
# JSON Schema

JSON_SCHEMA_DIALECT = "http://json-schema.org/draft-07/schema#"
SCHEMA_ID = "https://hexplan.invalid/schema/arena.json"


def _describe(path: str) -> str:
    text = HELP.get(path) or HELP.get(rule_path(path), "")
    if path != rule_path(path):
        text += " Default: the world's (its key under predator)."
    unit = UNITS.get(rule_path(path))
    return f"{text} Unit: {unit}." if unit else text


def _scalar_schema(spec: KeySpec, components: dict[str, list[str]]) -> dict[str, Any]:
    s: dict[str, Any]
    if spec.kind == "enum":
        s = {"type": "string", "enum": list(spec.choices)}
    elif spec.kind == "bool":
        s = {"type": "boolean"}
    elif spec.kind == "int":
        s = {"type": "integer"}
    elif spec.kind == "float":
        s = {"type": "number"}
    elif spec.kind == "str":
        s = {"type": "string"}
    elif spec.kind == "cells":
        s = {"type": "array", "items": {"$ref": "#/definitions/cell"}}
    elif spec.kind.startswith("component:"):
        names = components.get(spec.kind.split(":", 1)[1], [])
        s = {"type": "string", **({"enum": names} if names else {})}
    else:
        s = {}
    if spec.limit is not None:
        lim = spec.limit
        if lim.low is not None:
            s["exclusiveMinimum" if lim.low_strict else "minimum"] = lim.low
        if lim.high is not None:
            s["exclusiveMaximum" if lim.high_strict else "maximum"] = lim.high
    default = preset_default(spec.path)
    if isinstance(default, tuple):
        default = list(default)
    if default is not None and default != [] and spec.kind != "section":
        s["default"] = default
    s["description"] = _describe(spec.path)
    return s


def _section_schema(cls: type, prefix: str, components: dict[str, list[str]]) -> dict[str, Any]:
    props: dict[str, Any] = {}
    for name, spec in section_keys(cls, prefix).items():
        props[name] = _section_schema(spec.section, spec.path, components) if spec.section else _scalar_schema(spec, components)
    return {"type": "object", "description": _describe(prefix), "properties": props, "additionalProperties": False}


def params_schema(cls: type | None) -> dict[str, Any]:
    """JSON Schema of a plugin's parameter dataclass (types from its annotations)."""
    if cls is None or not dataclasses.is_dataclass(cls):
        return {"type": "object", "maxProperties": 0, "description": "takes no parameters"}
    try:
        hints = typing.get_type_hints(cls)
    except Exception:  # a plugin's annotations that do not resolve: accept any value
        hints = {}
    props: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        props[f.name] = _type_schema(hints.get(f.name, Any))
        if f.default is not dataclasses.MISSING and _jsonable(f.default):
            props[f.name]["default"] = list(f.default) if isinstance(f.default, tuple) else f.default
    doc = (cls.__doc__ or "").strip().split("\n")[0]
    return {"type": "object", "description": doc, "properties": props, "additionalProperties": False}


def _jsonable(v: Any) -> bool:
    if isinstance(v, float):
        return math.isfinite(v)
    return isinstance(v, (str, int, bool, tuple, list)) or v is None


def _type_schema(tp: Any) -> dict[str, Any]:
    origin = get_origin(tp)
    if origin is Literal:
        return {"enum": list(get_args(tp))}
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        return {"anyOf": [_type_schema(a) for a in get_args(tp)]}
    if origin in (tuple, list):
        args = [a for a in get_args(tp) if a is not Ellipsis]
        return {"type": "array", **({"items": _type_schema(args[0])} if args else {})}
    if tp is type(None):
        return {"type": "null"}
    if tp is bool:
        return {"type": "boolean"}
    if tp is int:
        return {"type": "integer"}
    if tp is float:
        return {"type": "number"}
    if tp is str:
        return {"type": "string"}
    if dataclasses.is_dataclass(tp):
        return params_schema(tp)  # type: ignore[arg-type]
    return {}


def _obstacle_item_schema() -> dict[str, Any]:
    cell = {"$ref": "#/definitions/cell"}
    prob = {"type": "number", "minimum": 0, "maximum": 1}
    seed = {"type": "integer", "minimum": 0, "default": 0, "description": "Seed of numpy.random.default_rng."}
    radius = {"type": "integer", "minimum": 0, "description": "Steps from the centre. Unit: cells."}

    def one(key: str, value: dict[str, Any], description: str) -> dict[str, Any]:
        return {"type": "object", "description": description, "properties": {key: value},
                "required": [key], "additionalProperties": False}

    def params(props: dict[str, Any], required: list[str]) -> dict[str, Any]:
        return {"type": "object", "properties": props, "required": required, "additionalProperties": False}

    return {"anyOf": [
        cell,
        one("line", {"type": "array", "items": cell, "minItems": 2},
            "The cells of the straight segments through these cells (a polyline), clipped to the arena."),
        one("ring", params({"center": cell, "radius": radius}, ["center", "radius"]),
            "The cells exactly radius steps from center."),
        one("blob", params({"center": cell, "radius": radius,
                            "density": {**prob, "default": 1, "description": "Share of the blob's cells kept, at random."},
                            "seed": seed}, ["center", "radius"]),
            "The cells within radius steps of center, or a seeded random share (density) of them."),
        one("random", params({"density": {**prob, "description": "Share of all the arena's cells that are obstacles afterwards."},
                              "seed": seed,
                              "connected": {"type": "boolean", "default": True,
                                            "description": "Never split the free cells into more pieces."}},
                             ["density"]),
            "Seeded random cells (never start or goal) until density of the arena is obstacles."),
        one("clear", {"type": "array", "items": {"$ref": "#/definitions/obstacle_item"}},
            "Remove the cells of these items from the obstacles placed so far (gaps in walls)."),
        one("set", {"type": "string"}, "The cells of another obstacle set."),
    ]}


def json_schema(components: dict[str, list[str]] | None = None, params: dict[str, type | None] | None = None) -> dict[str, Any]:
    """JSON Schema (draft-07) of an arena file.

    ``components`` maps a component kind to its names (to list predator names); ``params`` maps a
    component name to its parameter dataclass, so that ``plugins:`` completes each one's keys.
    The schema checks shapes, types and ranges; what depends on the arena's size (cells on the
    arena, reachability) only ``hexplan validate`` checks.
    """
    components = components or {}
    params = params or {}
    obstacle_list = {"type": ["array", "null"], "items": {"$ref": "#/definitions/obstacle_item"}}
    props: dict[str, Any] = {
        "name": {"type": "string", "description": _describe("name")},
        "description": {"type": "string", "description": _describe("description")},
        "extends": {"type": "string", "description": _describe("extends")},
        "rules": {"type": "string", "enum": list(PRESETS), "default": "paper", "description": _describe("rules")},
        "layout": {"type": "object", "description": _describe("layout"), "additionalProperties": False, "properties": {
            "radius": {"type": "integer", "minimum": 1, "maximum": MAX_RADIUS, "default": 10, "description": _describe("layout.radius")},
            "spacing": {"type": "number", "exclusiveMinimum": 0, "default": 0.1097, "description": _describe("layout.spacing")},
        }},
        "start": {"allOf": [{"$ref": "#/definitions/cell"}], "description": _describe("start")},
        "goal": {"allOf": [{"$ref": "#/definitions/cell"}], "description": _describe("goal")},
        "obstacles": {"anyOf": [{"type": "string"}, obstacle_list], "description": _describe("obstacles")},
        "obstacle_set": {"type": "string", "description": _describe("obstacle_set")},
        "obstacle_sets": {"type": "object", "description": _describe("obstacle_sets"), "additionalProperties": obstacle_list},
    }
    for name, cls in SECTIONS.items():
        props[name] = _section_schema(cls, name, components)
    props["plugins"] = {
        "type": "object", "description": _describe("plugins"),
        "properties": {name: params_schema(cls) for name, cls in sorted(params.items())},
        "additionalProperties": False if params else {"type": "object"},
    }
    return {
        "$schema": JSON_SCHEMA_DIALECT,
        "$id": SCHEMA_ID,
        "title": "hexplan arena",
        "description": "An arena file of hexplan (see docs/arena-dsl.md).",
        "type": "object",
        "properties": props,
        "additionalProperties": False,
        "definitions": {
            "cell": {"description": "A cell: its id (0 = the west corner) or [x, y] doubled coordinates (x + y even).",
                     "anyOf": [{"type": "integer", "minimum": 0},
                               {"type": "array", "items": {"type": "integer"}, "minItems": 2, "maxItems": 2}]},
            "obstacle_item": _obstacle_item_schema(),
        },
    }


def installed_schema(with_plugins: bool = True) -> dict:
    """The schema, with the installed plugins' component names and parameter models if ``with_plugins``."""
    from hexplan.plugins import registry

    if not with_plugins:
        return json_schema()

    reg = registry()
    components = {kind: reg.names(kind) for kind in reg.components}
    params: dict[str, type | None] = {}
    for kind in reg.components:
        for name in reg.names(kind):
            params.setdefault(name, reg.get(kind, name).params_type)
    return json_schema(components, params)
