"""Putting an arena's components together: the problem a planner sees, and components by name."""

from __future__ import annotations

from typing import Any

from hexplan.arena.model import Arena
from hexplan.arena.params import build_params
from hexplan.components import Problem
from hexplan.plugins import registry
from hexplan.world import build_world


def make_component(kind: str, name: str, arena: Arena, *args: Any) -> Any:
    """Build component ``name`` of ``kind`` with its params from ``arena.plugins[name]``.

    The factory is called as ``factory(*args[:1], params, *args[1:])``: the problem (or arena) first,
    then the params, then anything else (a transport's options), as docs/plugins.md states.
    """
    component = registry().get(kind, name)
    params = build_params(component.params_type, arena.plugins.get(name), f"plugins.{name}", arena)
    return component.factory(*args[:1], params, *args[1:])


def make_problem(arena: Arena) -> Problem:
    """The world of ``arena`` and its predator's generative model (from the predator plugin)."""
    world = build_world(arena)
    predator = make_component("predator", arena.predator.plugin, arena, arena)
    return Problem(arena=arena, world=world, predator=predator)
