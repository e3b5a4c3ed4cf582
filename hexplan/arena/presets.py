"""Rule presets: the defaults a ``rules:`` key selects, each overridable key by key in the arena file.

``paper``: as Espinosa et al. describe the task. ``cellworld-2022``: as the lab's 2022 simulator
behaved (see the reference README). The paper does not give the robot's speed; ``paper`` uses the
lab's 2022 value (0.4 cells per prey step) so that the two presets differ only where the sources do.
``cellworld-2022`` also sees with the lab's tiles (``visibility.tiles: lab``), as its simulator did.
Keys a preset does not name take the defaults of :mod:`hexplan.arena.model`.
"""

from __future__ import annotations

from typing import Any

PRESETS: dict[str, dict[str, Any]] = {
    "paper": {
        "predator": {"destinations": "hidden", "candidates": "free", "speed": 0.4, "randomness": 0.0,
                     "spawn": {"rule": "hidden-far-third"}},
        "capture": {"rule": "radius", "radius": 2.5, "line_of_sight": True},
        "rewards": {"step": -0.1, "discount": 0.99, "capture": -10.0, "goal": 10.0, "timeout": -10.0},
        "episode": {"max_steps": 150},
    },
    "cellworld-2022": {
        "visibility": {"tiles": "lab"},
        "predator": {"destinations": "visible", "candidates": "open", "speed": 0.4, "randomness": 0.1,
                     "spawn": {"rule": "cellworld", "min_distance": 0.5}},
        "capture": {"rule": "same-cell", "radius": 0.0, "line_of_sight": False},
        "rewards": {"step": -0.1, "discount": 0.99, "capture": -10.0, "goal": 10.0, "timeout": -10.0},
        "episode": {"max_steps": 150},
    },
}


def deep_merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    """``top`` over ``base``, recursively for nested mappings (lists and scalars replace)."""
    out = dict(base)
    for k, v in top.items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out
