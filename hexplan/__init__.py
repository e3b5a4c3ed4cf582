"""hexplan: real-time strategic planning in hexagonal predator-prey arenas.

The public API a plugin author may use is what this module names, with :mod:`hexplan.rng` and
:mod:`hexplan.rules` (for kernels) and :mod:`hexplan.testing` (contract checks for a plugin's tests);
everything else may move.
"""

__version__ = "0.1.0"

__all__ = [
    "Arena", "BeliefFilter", "Budget", "ConfigError", "Decision", "EpisodeTask", "Executor", "HexGrid",
    "HexplanError", "Issue", "NO_CELL", "Observation", "OptionValue", "Planner", "PredatorModel", "Problem", "Transition", "Transport",
    "UnknownComponent", "Waiting", "World", "WorldArrays", "build_world", "hookimpl", "load_arena",
]


#: Where each public name lives: imported on first use, so that ``import hexplan`` (and so the CLI's start,
#: ``hexplan --help``) loads neither numpy nor the arena package; ``build_world`` would load numba.
_LAZY = {
    "Arena": "hexplan.arena", "load_arena": "hexplan.arena",
    **{name: "hexplan.components" for name in ("NO_CELL", "BeliefFilter", "Budget", "Decision", "EpisodeTask", "Executor",
                                              "Observation", "OptionValue", "Planner", "PredatorModel", "Problem", "Transition", "Transport")},
    **{name: "hexplan.errors" for name in ("ConfigError", "HexplanError", "Issue", "UnknownComponent")},
    "HexGrid": "hexplan.grid", "hookimpl": "hexplan.hookspecs", "Waiting": "hexplan.waiting",
    "World": "hexplan.world", "WorldArrays": "hexplan.world", "build_world": "hexplan.world",
}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'hexplan' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
