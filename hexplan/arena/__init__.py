"""Arenas: the YAML DSL, its validation, rule presets and the validated :class:`Arena` model."""

from hexplan.arena.load import load_arena, parse_overrides
from hexplan.arena.model import Arena

__all__ = ["Arena", "load_arena", "parse_overrides"]
