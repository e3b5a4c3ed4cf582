"""Arenas: the YAML DSL, its validation, rule presets and the validated :class:`Arena` model.

The names below are imported on first use (PEP 562): a module that needs only the model
(``hexplan.arena.model``, as the components and every plugin do) does not load the YAML reader and
its checks, which a command's start (``hexplan --help``) would otherwise pay for.
"""

__all__ = ["Arena", "arena_to_yaml", "load_arena", "parse_overrides"]

_LAZY = {"Arena": "hexplan.arena.model", "arena_to_yaml": "hexplan.arena.dump",
         "load_arena": "hexplan.arena.load", "parse_overrides": "hexplan.arena.load"}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'hexplan.arena' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
