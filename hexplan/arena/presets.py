"""Rule presets: the defaults a ``rules:`` key selects, each overridable key by key in the arena file.

``paper``: as Espinosa et al. describe the task. ``cellworld-2022``: as the lab's 2022 simulator
behaved (see the reference README). The paper does not give the robot's speed; ``paper`` uses the
lab's 2022 value (0.4 cells per prey step) so that the two presets differ only where the sources do.
``cellworld-2022`` also sees with the lab's tiles (``visibility.tiles: lab``) and computes the LPPO set
as its simulations did; ``LEGACY_CELLWORLD`` restores the rules that preset had before it matched the
simulator rule for rule (issue 9).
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
        # the LPPO set the 2022 simulations computed in memory (depth 3; the stored files are depth 1).
        # `forward` is hexplan's, not a rule of the lab's game: every cell keeps a way to the goal
        # through its options (issue 8); `lppo.forward: false` gives the lab's options graph as it was
        "lppo": {"centrality": "truncated", "depth": 3, "product": "absolute", "select": "top-k", "k": 33,
                 "endpoints": True, "options": "unblocked", "zero_products": "keep", "forward": True},
        # slow_10_randomness: the whole turn is random one time in ten; otherwise a destination the
        # robot sees (its own cell included), fixed for the turn, at 0.4 cells per prey step (exploring
        # and pursuing alike: the speeds are left at 0, which means `speed`, so --set predator.speed works)
        "predator": {"destinations": "visible", "candidates": "free", "own_cell": "included", "speed": 0.4,
                     "randomness": 0.1,
                     "randomness_per": "turn", "targeting": "turn",
                     "spawn": {"rule": "cellworld", "min_distance": 0.5}},
        # capture where the robot's turn ends (and after the prey's move), never mid-turn
        "capture": {"rule": "same-cell", "radius": 0.0, "line_of_sight": False, "checked": "turn"},
        "rewards": {"step": -0.1, "discount": 0.99, "capture": -10.0, "goal": 10.0, "timeout": -10.0},
        "episode": {"max_steps": 150},
    },
}

#: ``--set`` overrides that give ``cellworld-2022`` the rules it had before issue 9: randomness per
#: sub-step, re-targeting every sub-step, destinations among the open cells (its own excluded), capture
#: checked after each hop, and the model's LPPO defaults (zero products skipped).
LEGACY_CELLWORLD: tuple[str, ...] = (
    "predator.candidates=open", "predator.own_cell=excluded", "predator.randomness_per=step",
    "predator.targeting=step", "lppo.zero_products=skip", "capture.checked=hop",
)


def deep_merge(base: dict[str, Any], top: dict[str, Any]) -> dict[str, Any]:
    """``top`` over ``base``, recursively for nested mappings (lists and scalars replace)."""
    out = dict(base)
    for k, v in top.items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out
