"""Arenas: the YAML DSL, its validation, rule presets and the validated :class:`Arena` model."""

from hexplan.arena.dump import arena_to_yaml
from hexplan.arena.load import load_arena, parse_overrides
from hexplan.arena.model import Arena

__all__ = ["Arena", "arena_to_yaml", "load_arena", "parse_overrides"]
