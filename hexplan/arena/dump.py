"""Writing an :class:`Arena` back as an arena file (for importers, and to show what a file resolved to).

:func:`arena_to_yaml` writes the keys that differ from the arena's rule preset (``full=True``: all
of them), obstacles as a flat list of cell ids; loading the text again gives an equal arena.
"""

from __future__ import annotations

from typing import Any

import yaml

from hexplan.arena.model import Arena
from hexplan.arena.schema import SECTIONS, preset_default, section_keys


def _section_dict(value: Any, prefix: str, preset: str, full: bool) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, spec in section_keys(type(value), prefix).items():
        v = getattr(value, name)
        if spec.section is not None:
            sub = _section_dict(v, spec.path, preset, full)
            if sub or full:
                out[name] = sub
            continue
        if isinstance(v, tuple):
            v = list(v)
        default = preset_default(spec.path, preset)
        if isinstance(default, tuple):
            default = list(default)
        if full or v != default:
            out[name] = v
    return out


def arena_to_dict(arena: Arena, full: bool = False) -> dict[str, Any]:
    """The arena file's content as plain data (see :func:`arena_to_yaml`)."""
    doc: dict[str, Any] = {"name": arena.name}
    if arena.description:
        doc["description"] = arena.description
    doc["rules"] = arena.rules
    doc["layout"] = {"radius": arena.radius, "spacing": arena.spacing}
    doc["start"] = arena.start
    doc["goal"] = arena.goal
    # The set's name survives the round trip: a named set is written as the file's only set.
    if arena.obstacle_set not in ("inline", "none"):
        doc["obstacles"] = arena.obstacle_set
        doc["obstacle_sets"] = {arena.obstacle_set: list(arena.obstacles)}
    elif arena.obstacles or arena.obstacle_set == "inline":
        doc["obstacles"] = list(arena.obstacles)
    for name in SECTIONS:
        section = _section_dict(getattr(arena, name), name, arena.rules, full)
        if section or full:
            doc[name] = section
    if arena.plugins:
        doc["plugins"] = {k: dict(v) for k, v in arena.plugins.items()}
    return doc


class _Dumper(yaml.SafeDumper):
    pass


def _list_flow(dumper: yaml.SafeDumper, data: list) -> yaml.Node:
    # Lists of scalars (obstacle ids, cells) on one line: arena files stay short and diffable.
    flow = all(not isinstance(x, (list, dict)) for x in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_Dumper.add_representer(list, _list_flow)


def arena_to_yaml(arena: Arena, full: bool = False, header: str = "") -> str:
    """YAML text of ``arena`` as an arena file; ``header`` lines are written first as comments."""
    comment = "".join(f"# {line}\n" if line else "#\n" for line in header.splitlines())
    body = yaml.dump(arena_to_dict(arena, full), Dumper=_Dumper, sort_keys=False, width=100, allow_unicode=True)
    return comment + body


__all__ = ["arena_to_dict", "arena_to_yaml"]
