"""Warnings about valid arenas on which a run will likely go wrong, located like errors.

An arena can pass every check of :func:`hexplan.load_arena` and still make a poor experiment: a
predator that may spawn within reach of the entrance, spawn cells walled off from the prey, an LPPO
rule that selects no cell or every cell, an options graph from which some cells cannot reach the
goal, an eigenvector centrality that lives in one compartment. :func:`arena_warnings` finds these
(and whatever plugins add through the ``arena_warnings`` hook) as :class:`~hexplan.errors.Issue`
objects of level ``"warning"``: ``file:line:col: key: warning: message``.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from hexplan.arena.model import Arena
from hexplan.arena.yaml_positions import make_issue
from hexplan.errors import Issue
from hexplan.world.model import World

#: Cells listed in a message before "and N more".
SHOWN = 12
#: Eigenvector centrality below this share of its peak counts as "none" (see :func:`_centrality`).
FAINT = 1e-3

Warn = Callable[[str, str], None]


def cell_list(cells, shown: int = SHOWN) -> str:
    """``3, 5, 8`` or ``3, 5, 8, ... and 40 more``."""
    cells = [int(c) for c in cells]
    head = ", ".join(str(c) for c in cells[:shown])
    return head + (f" and {len(cells) - shown} more" if len(cells) > shown else "")


def arena_warnings(arena: Arena, world: World, plugins: bool = True) -> list[Issue]:
    """Every warning about ``arena`` (with its ``world``), core checks first, then the plugins' hook."""
    found: list[Issue] = []

    def warn(path: str, message: str) -> None:
        file, line, col = arena.where(path)
        if file.startswith("(preset") or (not line and file != "--set"):
            # a key the file does not set: point at what chose its value, the preset or the file itself
            file, line, col = arena.where("rules") if "rules" in arena.locations else (arena.source or "<arena>", 1, 1)
        issue = make_issue(file, line, col, path, message, level="warning")
        if issue not in found:
            found.append(issue)

    _spawn(arena, world, warn)
    _selection(arena, world, warn)
    _centrality(arena, world, warn)
    forward = world.forward_options
    options_warning(world, world.options_ptr, world.options_idx, forward, arena.lppo.options, arena.lppo.forward,
                    "lppo.options", warn)
    if plugins:
        from hexplan.plugins import registry

        registry().manager.hook.arena_warnings(arena=arena, world=world, warn=warn)
    return found


def _spawn(arena: Arena, world: World, warn: Warn) -> None:
    from hexplan.rules import capture_args, capture_mask

    spawn = np.asarray(world.spawn_cells)
    start = int(world.start)
    if len(spawn) == 0:
        warn("predator.spawn", f"no cell satisfies the spawn rule {arena.predator.spawn.rule}: the predator has nowhere "
                               "to start (the built-in reactive predator then starts on any free cell, the start included)")
        return
    if arena.predator.spawn.rule == "hidden-far-third" and world.visible[start, spawn].all():
        warn("predator.spawn", f"no cell of the far third is hidden from the start cell {start}: the predator "
                               f"spawns in view of the entrance ({len(spawn)} cells of the far third)")
    if start in spawn:
        warn("predator.spawn", f"the predator may spawn on the start cell {start}")
    code, radius, los = capture_args(arena.capture)
    near = spawn[capture_mask(world.arrays(), start, code, radius, los)[spawn] & (spawn != start)]
    if len(near):
        warn("predator.spawn", f"{len(near)} of {len(spawn)} spawn cells are within capture of the start cell "
                               f"{start} ({cell_list(near)}): the prey can be caught on its first step")
    walled = spawn[world.distance[start, spawn] < 0]
    if len(walled):
        warn("predator.spawn", f"{len(walled)} of {len(spawn)} spawn cells cannot reach the prey's region "
                               f"({cell_list(walled)}): a predator spawned there never meets the prey")


def _selection(arena: Arena, world: World, warn: Warn) -> None:
    rule = arena.lppo
    free = world.free_cells
    ends = {int(world.start), int(world.goal)} if rule.endpoints else set()
    inner = [int(c) for c in world.lppo if int(c) not in ends]
    candidates = len(free) - len(ends & set(free.tolist()))
    how = {"top-k": f"top-k (k {rule.k})", "percent": f"percent ({rule.percent}%)", "threshold": f"threshold {rule.threshold:g}"}[rule.select]
    products = world.derivative_product[free]
    if not inner:
        warn("lppo.select", f"the rule {how} selects no cell besides start and goal: TLPPO has nothing to branch at "
                            f"and walks the shortest path (products range {products.min():.3g} to {products.max():.3g}; "
                            "see hexplan lppo --json)")
    elif len(inner) >= candidates:
        warn("lppo.select", f"the rule {how} selects all {len(free)} free cells: TLPPO branches at every cell, "
                            f"as a search over every move would (products range {products.min():.3g} to "
                            f"{products.max():.3g}; see hexplan lppo --json)")
    if rule.select != "threshold" and rule.zero_products == "skip":
        want = rule.k if rule.select == "top-k" else int(np.ceil(rule.percent / 100.0 * len(free)))
        nonzero = int((products > 0).sum()) if rule.product == "absolute" else int((products != 0).sum())
        if 0 < nonzero < min(want, len(free)) and len(inner) <= nonzero:
            warn("lppo.select", f"only {nonzero} free cells have a non-zero derivative product, fewer than the {want} "
                                f"asked for: {nonzero} selected, the {len(free) - nonzero} cells tied at 0 skipped "
                                "(lppo.zero_products: keep selects them all)")


def _centrality(arena: Arena, world: World, warn: Warn) -> None:
    if arena.lppo.centrality != "eigenvector":
        return
    c = world.centrality[world.free_cells]
    if len(c) == 0 or c.max() <= 0:
        return
    faint = int((c < FAINT * c.max()).sum())
    if faint > 0.25 * len(c):
        warn("lppo.centrality", f"eigenvector centrality concentrates on one part of the arena: {faint} of {len(c)} "
                                f"free cells have less than {FAINT:g} of its peak, so their derivative products are "
                                "about 0 and LPPOs there come from ties (the truncated centrality does not concentrate)")


def options_dead_ends(world: World, ptr: np.ndarray, idx: np.ndarray, left_out: np.ndarray | None = None) -> np.ndarray:
    """Free cells that can reach the goal by moving but not by following options, ``left_out`` pairs removed.

    The options graph has an edge ``c -> o`` for each option ``o`` of ``c``; a cell reaches the goal when a
    chain of options ends there. ``left_out`` is a (K, 2) array of ``(cell, option)`` pairs to ignore
    (to judge the graph as the options rule made it, before :func:`hexplan.world.lppo.forward_options`).
    """
    n = world.size
    counts = np.diff(ptr)
    src = np.repeat(np.arange(n), counts)
    dst = np.asarray(idx, dtype=np.int64)
    keep = src != dst
    if left_out is not None and len(left_out):
        dropped = set(map(tuple, np.asarray(left_out).tolist()))
        keep &= np.array([(int(a), int(b)) not in dropped for a, b in zip(src, dst)], dtype=bool)
    src, dst = src[keep], dst[keep]
    order = np.argsort(dst, kind="stable")
    src, dst = src[order], dst[order]
    starts = np.searchsorted(dst, np.arange(n + 1))
    goal = int(world.goal)
    reached = np.zeros(n, dtype=bool)
    reached[goal] = True
    frontier = [goal]
    while frontier:  # backwards from the goal over option edges
        nxt: list[int] = []
        for o in frontier:
            for c in src[starts[o]:starts[o + 1]]:
                if not reached[c]:
                    reached[c] = True
                    nxt.append(int(c))
        frontier = nxt
    can_move = world.free & (world.distance[:, goal] >= 0)
    return np.flatnonzero(can_move & ~reached).astype(np.int32)


def options_warning(world: World, ptr: np.ndarray, idx: np.ndarray, forward: np.ndarray, rule: str, repaired: bool,
                    path: str, warn: Warn) -> None:
    """Warn at ``path`` when the options graph of ``rule`` leaves cells with no way to the goal.

    ``forward`` holds the pairs :func:`hexplan.world.lppo.forward_options` added (``repaired``) or
    would add; the message says which cells are dead ends as the rule made the graph, and what was done.
    """
    dead = options_dead_ends(world, ptr, idx, forward if repaired else None)
    if not len(dead):
        return
    cells = f"{len(dead)} cells with no way to the goal through their options ({cell_list(dead)})"
    if repaired:
        fixed = np.unique(np.asarray(forward)[:, 0]) if len(forward) else np.zeros(0, np.int32)
        warn(path, f"the options rule {rule} leaves {cells}; lppo.forward added the first LPPO on the shortest "
                   f"path to the goal (or the goal) as an option at {len(fixed)} cells ({cell_list(fixed)})")
    else:
        warn(path, f"the options rule {rule} leaves {cells}: TLPPO cannot make progress there "
                   "(lppo.forward: true adds a way forward)")


def check_arena_file(path, overrides=(), warnings: bool = True,
                     on_slow_world: Callable[[], object] | None = None) -> dict:
    """What ``hexplan validate`` finds in one file, as plain data: ``{"file", "ok", "issues"}`` for an invalid
    arena; ``{"file", "ok", "name", "cells", "obstacles", "obstacle_set", "rules", "warnings"}`` for a valid
    one (``radius`` too), ``warnings`` from :func:`arena_warnings` (which builds the world) when asked. ``issues`` and
    ``warnings`` are :class:`~hexplan.errors.Issue` lists. ``on_slow_world()``: a context manager entered
    around the world's building (the CLI says there that a large world is still being computed).
    """
    import contextlib

    from hexplan.arena.load import load_arena
    from hexplan.errors import ConfigError

    try:
        arena = load_arena(path, list(overrides))
    except ConfigError as exc:
        return {"file": str(path), "ok": False, "issues": list(exc.issues)}
    found: list[Issue] = []
    if warnings:
        from hexplan.world import build_world  # numba: only when the warnings need the world

        with on_slow_world() if on_slow_world is not None else contextlib.nullcontext():
            found = arena_warnings(arena, build_world(arena))
    return {"file": str(path), "ok": True, "name": arena.name, "radius": arena.radius, "cells": 3 * arena.radius * (arena.radius + 1) + 1,
            "obstacles": len(arena.obstacles), "obstacle_set": arena.obstacle_set, "rules": arena.rules, "warnings": found}
