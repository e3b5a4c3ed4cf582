"""hexplan: real-time strategic planning in hexagonal predator-prey arenas.

The public API a plugin author may use is what this module names, with :mod:`hexplan.rng` and
:mod:`hexplan.rules` (for kernels) and :mod:`hexplan.testing` (contract checks for a plugin's tests);
everything else may move.
"""

from hexplan.arena import Arena, load_arena
from hexplan.components import (
    NO_CELL,
    BeliefFilter,
    Budget,
    Decision,
    EpisodeTask,
    Executor,
    Observation,
    OptionValue,
    Planner,
    PredatorModel,
    Problem,
    Transition,
    Transport,
)
from hexplan.errors import ConfigError, HexplanError, Issue, UnknownComponent
from hexplan.grid import HexGrid
from hexplan.hookspecs import hookimpl
from hexplan.waiting import Waiting
from hexplan.world import World, WorldArrays

__version__ = "0.1.0"

__all__ = [
    "Arena", "BeliefFilter", "Budget", "ConfigError", "Decision", "EpisodeTask", "Executor", "HexGrid",
    "HexplanError", "Issue", "NO_CELL", "Observation", "OptionValue", "Planner", "PredatorModel", "Problem", "Transition", "Transport",
    "UnknownComponent", "Waiting", "World", "WorldArrays", "build_world", "hookimpl", "load_arena",
]


def __getattr__(name: str):
    # build_world compiles numba kernels: importing hexplan (and so every command's start) does not load numba
    if name == "build_world":
        from hexplan.world import build_world

        return build_world
    raise AttributeError(f"module 'hexplan' has no attribute {name!r}")
