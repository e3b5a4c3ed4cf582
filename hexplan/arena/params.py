"""Component parameters: a plugin's frozen dataclass filled from the arena's ``plugins.<name>`` section.

(Provisional: plain keyword construction; the DSL work adds type checks and file positions.)
"""

from __future__ import annotations

import dataclasses
from typing import Any

from hexplan.errors import ConfigError, Issue, did_you_mean


def build_params(cls: type | None, raw: dict[str, Any] | None, path: str, arena: Any = None) -> Any:
    """An instance of ``cls`` from ``raw``; unknown keys and bad values raise :class:`ConfigError`."""
    if cls is None:
        return None
    raw = raw or {}
    names = {f.name for f in dataclasses.fields(cls)}
    issues = [Issue(getattr(arena, "source", None) or "<arena>", 0, 0, f"{path}.{k}", f"unknown key{did_you_mean(k, names)}") for k in raw if k not in names]
    if issues:
        raise ConfigError(issues)
    return cls(**raw)
