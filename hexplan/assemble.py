"""Putting an arena's components together: the problem a planner sees, and components by name."""

from __future__ import annotations

import warnings
from typing import Any

from hexplan.arena.model import Arena
from hexplan.arena.params import build_params
from hexplan.components import PredatorModel, Problem
from hexplan.errors import HexplanWarning, PluginError
from hexplan.plugins import registry
from hexplan.world import build_world


def make_component(kind: str, name: str, arena: Arena, *args: Any) -> Any:
    """Build component ``name`` of ``kind`` with its params from ``arena.plugins[name]``.

    The factory is called as ``factory(*args[:1], params, *args[1:])``: the problem (or arena) first,
    then the params, then anything else (a transport's options), as docs/plugins.md states.
    """
    from hexplan.plugins import REQUIRED_METHODS

    component = registry().get(kind, name)
    params = build_params(component.params_type, arena.plugins.get(name), f"plugins.{name}", arena)
    built = component.factory(*args[:1], params, *args[1:])
    # what the factory hands over is checked here, where a mistake can still be named after its plugin
    if kind == "predator" and not isinstance(built, PredatorModel):
        raise PluginError(f"{registry().describe(kind, name)}: its factory returned {type(built).__name__}, "
                          "not a hexplan.PredatorModel")
    missing = [m for m in REQUIRED_METHODS.get(kind, ()) if not callable(getattr(built, m, None))]
    if missing:
        raise PluginError(f"{registry().describe(kind, name)}: its factory returned {type(built).__name__}, "
                          f"which has no {', '.join(m + '()' for m in missing)} (docs/plugins.md)")
    return built


#: The arena's ``predator.*`` keys the core applies itself, whatever the plugin: through the world's
#: ``destination_cells`` and ``spawn_cells`` (see :class:`hexplan.WorldArrays`).
CORE_PREDATOR_KEYS = ("plugin", "candidates", "spawn")

#: The keys only the predator's own kernels can apply: a plugin says which it honours with
#: ``register(..., rules=(...))``.
PLUGIN_PREDATOR_KEYS = ("destinations", "speed", "randomness")


def ignored_predator_keys(arena: Arena, honoured: tuple[str, ...] | None) -> list[str]:
    """The ``predator.*`` keys ``arena`` sets away from its rule preset that a plugin honouring ``honoured``
    (None: it did not say) would ignore."""
    from dataclasses import fields

    from hexplan.arena.model import PredatorRule
    from hexplan.arena.presets import PRESETS

    preset = PRESETS.get(arena.rules, {}).get("predator", {})
    defaults = {f.name: f.default for f in fields(PredatorRule) if f.name in PLUGIN_PREDATOR_KEYS}
    honoured = honoured or ()
    return [k for k in PLUGIN_PREDATOR_KEYS
            if k not in honoured and getattr(arena.predator, k) != preset.get(k, defaults[k])]


def make_problem(arena: Arena, side: str = "model") -> Problem:
    """The world of ``arena`` and a predator's generative model (from the predator plugin).

    ``side``: ``"model"`` (the default), what planners and belief filters see: the predator of the
    arena's ``model:`` section (the world's own when it has none); or ``"world"``, what the world
    plays: ``arena.predator`` (simulators, the rig emulator, the fake habitat). The two are the same
    problem unless the arena declares a model apart (:attr:`Arena.model_differs`).

    A predator plugin gets the whole arena and reads its ``predator:`` rules itself; when the arena sets
    one the plugin has not declared it honours, a :class:`hexplan.errors.HexplanWarning` says so
    rather than let ``--set predator.speed=2`` pass silently.
    """
    if side not in ("model", "world"):
        raise ValueError(f"side must be 'model' or 'world', not {side!r}")
    if side == "model":
        arena = arena.model_arena()
    world = build_world(arena)
    name = arena.predator.plugin
    predator = make_component("predator", name, arena, arena)
    honoured = registry().get("predator", name).rules
    ignored = ignored_predator_keys(arena, honoured)
    if ignored:
        said = f"it honours {', '.join(honoured)} only" if honoured else \
            "it does not declare which it honours (register(..., rules=...))" if honoured is None else "it honours none"
        warnings.warn(HexplanWarning(
            f"the predator plugin {name!r} ignores {', '.join(f'predator.{k}={getattr(arena.predator, k)!r}' for k in ignored)}: "
            f"{said}"), stacklevel=2)
    return Problem(arena=arena, world=world, predator=predator)
