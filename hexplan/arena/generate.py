"""Seeded suites of arena documents built from the DSL's own primitives (for ``hexplan bench arenas``).

Each arena is a plain mapping that an arena file could hold: a layout of radius 5 to 20, obstacles
from one *family* (``fill``, ``walls``, ``rings``, ``maze``, ``blobs``) topped up to a target density
by the ``random`` primitive, one of the two rule presets, a predator speed, and one of the LPPO
variants a user can declare (centrality, selection rule, options rule). The same ``seed`` gives the
same suite on every machine: every random choice is drawn from one ``numpy.random.Generator``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

FAMILIES = ("fill", "walls", "rings", "maze", "blobs")
PRESETS = ("paper", "cellworld-2022")
CENTRALITIES = ("truncated", "eigenvector")
SELECTIONS = ("top-k", "percent", "threshold")
OPTIONS = ("unblocked", "visible")


@dataclass(frozen=True)
class SuiteArena:
    """One generated arena: its document and what it was drawn from."""

    name: str
    family: str
    density: float  # the target share of obstacle cells (all cells counted)
    doc: dict[str, Any] = field(hash=False)


def _cell(x: int, y: int, radius: int) -> list[int]:
    """The cell ``[x, y]`` (doubled coordinates) moved inside the hexagon and onto the lattice."""
    y = int(np.clip(y, -radius, radius))
    limit = 2 * radius - abs(y)
    x = int(np.clip(x, -limit, limit))
    if (x + y) % 2:
        x += -1 if x > 0 else 1
    return [x, y]


def _walls(rng: np.random.Generator, r: int) -> list[Any]:
    """Two to four straight screens across the arena, each with a gap."""
    items: list[Any] = []
    for _ in range(int(rng.integers(2, 5))):
        x = int(rng.integers(-r + 2, r - 1))
        y0 = int(rng.integers(-r, 0))
        y1 = int(rng.integers(1, r + 1))
        lean = int(rng.integers(-2, 3))
        items.append({"line": [_cell(x - lean, y0, r), _cell(x + lean, y1, r)]})
    return items


def _rings(rng: np.random.Generator, r: int) -> list[Any]:
    """Concentric rings 3 to 4 apart, each opened at one of its six corners."""
    items: list[Any] = []
    corners = [(2, 0), (-2, 0), (1, 1), (-1, 1), (1, -1), (-1, -1)]
    gaps: list[Any] = []
    ring = int(rng.integers(2, 4))
    while ring <= r - 2:
        items.append({"ring": {"center": [0, 0], "radius": ring}})
        dx, dy = corners[int(rng.integers(len(corners)))]
        gaps.append([dx * ring, dy * ring])
        ring += int(rng.integers(3, 5))
    if gaps:
        items.append({"clear": gaps})
    return items


def _maze(rng: np.random.Generator, r: int) -> list[Any]:
    """Walls alternately from the south and the north edge, leaving a winding corridor."""
    items: list[Any] = []
    count = max(2, r // 4)
    gap = 2 * int(rng.integers(1, max(2, r // 4) + 1))
    for k in range(count):
        x = int(round(-r + (k + 0.5) * 2 * r / count))
        if (x + r) % 2:
            x += 1
        if k % 2 == 0:
            items.append({"line": [[x, -r], [x, r - gap]]})
        else:
            items.append({"line": [[x, r], [x, -r + gap]]})
    return items


def _blobs(rng: np.random.Generator, r: int) -> list[Any]:
    """Several blobs of radius 1 or 2 at random places."""
    items: list[Any] = []
    for _ in range(int(rng.integers(2, 3 + r // 3))):
        y = int(rng.integers(-r + 1, r))
        x = int(rng.integers(-2 * r + abs(y) + 2, 2 * r - abs(y) - 1))
        items.append({"blob": {"center": _cell(x, y, r), "radius": int(rng.integers(1, 3))}})
    return items


_STRUCTURE = {"fill": lambda rng, r: [], "walls": _walls, "rings": _rings, "maze": _maze, "blobs": _blobs}


def suite(count: int = 60, seed: int = 0) -> list[SuiteArena]:
    """``count`` arena documents drawn from ``seed``: families, presets and LPPO variants in turn.

    Families, rule presets, centralities, selection rules and options rules cycle with co-prime
    periods (5, 2, 2, 3, 2), so that 60 arenas hold every combination of family and preset and every
    LPPO variant several times; radius, density, predator speed and the obstacles' places are drawn.
    A threshold is left at 0 here: a useful one depends on the arena's products (see :func:`threshold_for`).
    """
    rng = np.random.default_rng(seed)
    out: list[SuiteArena] = []
    for i in range(count):
        family = FAMILIES[i % 5]
        radius = int(rng.integers(5, 21))
        density = float(np.round(rng.uniform(0.05, 0.40), 3))
        speed = float(np.round(rng.uniform(0.4, 1.5), 1))
        rules = PRESETS[(i // 5) % 2]
        centrality = CENTRALITIES[(i // 10) % 2]
        select = SELECTIONS[i % 3]
        options = OPTIONS[(i // 3) % 2]
        lppo: dict[str, Any] = {"centrality": centrality, "select": select, "options": options}
        if select == "top-k":
            lppo["k"] = int(rng.integers(8, 41))
        elif select == "percent":
            lppo["percent"] = float(np.round(rng.uniform(5.0, 20.0), 1))
        else:
            lppo["threshold"] = 0.0  # a placeholder: the bench sets it from the arena's products (threshold_for)
        obstacles = _STRUCTURE[family](rng, radius)
        obstacles.append({"random": {"density": density, "seed": int(rng.integers(0, 2**31 - 1))}})
        name = f"bench-{i:03d}-{family}"
        doc = {
            "name": name,
            "description": f"generated by hexplan bench arenas (suite seed {seed}): {family}, target density {density}",
            "rules": rules,
            "layout": {"radius": radius},
            "obstacles": obstacles,
            "predator": {"speed": speed},
            "lppo": lppo,
        }
        out.append(SuiteArena(name, family, density, doc))
    return out


def threshold_for(products: np.ndarray, free: np.ndarray, quantile: float) -> float:
    """A ``lppo.threshold`` that selects about ``1 - quantile`` of the free cells: what a user reads off
    ``hexplan lppo --json`` (a threshold of 0 instead selects every cell)."""
    values = products[free]
    return float(np.quantile(values, quantile)) if len(values) else 0.0
