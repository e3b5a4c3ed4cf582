"""Loading arena files (provisional minimal loader: explicit obstacle ids, no line numbers yet)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Iterable

import yaml

from hexplan.arena import model
from hexplan.arena.presets import PRESETS, deep_merge
from hexplan.errors import ConfigError, Issue


def parse_overrides(pairs: Iterable[str]) -> list[tuple[str, Any]]:
    """``key.path=value`` strings (``--set``) -> (path, YAML-parsed value)."""
    out = []
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ConfigError([Issue("--set", 0, 0, pair, "expected key=value")])
        out.append((key.strip(), yaml.safe_load(value)))
    return out


def _set_path(doc: dict[str, Any], path: str, value: Any) -> None:
    parts = path.split(".")
    for p in parts[:-1]:
        doc = doc.setdefault(p, {})
    doc[parts[-1]] = value


def _build(cls: type, raw: dict[str, Any]) -> Any:
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name in raw:
            v = raw[f.name]
            sub = getattr(model, str(f.type), None) if isinstance(f.type, str) else None
            kwargs[f.name] = _build(sub, v) if dataclasses.is_dataclass(sub) and isinstance(v, dict) else (tuple(v) if isinstance(v, list) else v)
    return cls(**kwargs)


def load_arena(path: str | Path, overrides: Iterable[tuple[str, Any]] = ()) -> model.Arena:
    """Read, resolve and validate an arena file; ``overrides`` are (key.path, value) pairs."""
    path = Path(path)
    doc = yaml.safe_load(path.read_text()) or {}
    for key, value in overrides:
        _set_path(doc, key, value)
    doc = deep_merge(PRESETS[doc.get("rules", "paper")], doc)
    obstacles = doc.pop("obstacles", [])
    doc.setdefault("name", path.stem)
    doc["obstacles"] = obstacles
    return _build(model.Arena, doc)
