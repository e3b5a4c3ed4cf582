"""What a set of trajectories did, measured the same way whoever played them (a mouse, a robot, a planner).

Per track (:func:`measure`), on the arena's own world (its hop distances, lines of sight and LPPOs):

- ``survived``: from the track's outcome when the file records it (``goal``: True; ``capture``,
  ``timeout``: False); when it does not, True if the track ends on the goal cell, else unknown (None).
- ``steps``: prey steps (moves, waits included); ``hops``: the moves that changed cell; ``detour``:
  ``hops`` over the shortest path's hops between the track's first and last cells (1: no detour).
- ``seen``: the share of steps with the predator in the prey's view; ``sighting_hops``: the hop
  distance between the two at each such step.
- ``waits``: steps the prey stayed in its cell, and the cells where it did; ``longest_wait``: the longest run.
- ``lppo_steps``: steps spent on an LPPO (start and goal excepted); ``lppos``: the distinct LPPOs visited.

:func:`summarise` pools a set; :func:`departures` lists, from a :class:`hexplan.scoring.ScoreResult`,
the steps whose move is not the planner's most likely one, and :func:`plot_departures` draws them.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from hexplan.stats import wilson_interval


@dataclass(frozen=True)
class TrackBehaviour:
    source: str
    outcome: str
    survived: bool | None
    steps: int
    hops: int
    shortest: int
    seen: float
    sighting_hops: list[int]
    waits: int
    wait_cells: list[int]
    longest_wait: int
    lppo_steps: int
    lppos: int

    @property
    def detour(self) -> float | None:
        return self.hops / self.shortest if self.shortest > 0 else None


def measure(track: Any, world: Any) -> TrackBehaviour:
    """The measures of one :class:`hexplan.fitting.Track` on ``world`` (see the module docstring)."""
    prey = np.asarray(track.prey, dtype=np.int64)
    predator = np.asarray(track.predator, dtype=np.int64)
    seen = np.asarray(track.seen, dtype=bool)
    outcome = getattr(track, "outcome", "") or ""
    survived: bool | None = {"goal": True, "capture": False, "timeout": False}.get(outcome)
    if survived is None and int(prey[-1]) == int(world.goal):
        survived = True
    stay = prey[1:] == prey[:-1]
    run = longest = 0
    for s in stay:
        run = run + 1 if s else 0
        longest = max(longest, run)
    special = {int(world.start), int(world.goal)}
    lppo = np.zeros(len(world.free), dtype=bool)
    lppo[[c for c in np.asarray(world.lppo).tolist() if c not in special]] = True
    distance = world.distance
    sighting = [int(distance[a, b]) for a, b in zip(prey[seen].tolist(), predator[seen].tolist())]
    return TrackBehaviour(
        source=track.source, outcome=outcome, survived=survived, steps=len(prey) - 1, hops=int((~stay).sum()),
        shortest=int(distance[int(prey[0]), int(prey[-1])]), seen=float(seen.mean()), sighting_hops=sighting,
        waits=int(stay.sum()), wait_cells=prey[:-1][stay].tolist(), longest_wait=longest,
        lppo_steps=int(lppo[prey].sum()), lppos=int(np.unique(prey[lppo[prey]]).size))


@dataclass
class Summary:
    """A set of tracks' measures pooled (see :func:`summarise`)."""

    name: str
    tracks: int
    known: int                  # tracks whose survival is known
    survived: int
    steps_mean: float
    detour_mean: float | None
    seen_mean: float
    sighting_hops_median: float | None
    sighting_hops_mean: float | None
    sightings: int
    waits_per_step: float
    longest_wait: int
    wait_cells: list[tuple[int, int]]  # (cell, waits) most waited first
    lppo_steps_per_step: float
    lppos_mean: float
    departures: dict[str, Any] | None = field(default=None)

    @property
    def survival(self) -> float | None:
        return self.survived / self.known if self.known else None

    def to_dict(self) -> dict[str, Any]:
        lo, hi = wilson_interval(self.survived, self.known) if self.known else (None, None)
        return {"name": self.name, "tracks": self.tracks, "survival": self.survival, "survival_interval": [lo, hi],
                "survival_known": self.known, "steps_mean": self.steps_mean, "detour_mean": self.detour_mean,
                "seen_mean": self.seen_mean, "sightings": self.sightings, "sighting_hops_median": self.sighting_hops_median,
                "sighting_hops_mean": self.sighting_hops_mean, "waits_per_step": self.waits_per_step,
                "longest_wait": self.longest_wait, "wait_cells": [list(x) for x in self.wait_cells],
                "lppo_steps_per_step": self.lppo_steps_per_step, "lppos_mean": self.lppos_mean, "departures": self.departures}


def summarise(name: str, measures: Sequence[TrackBehaviour], top: int = 5) -> Summary:
    """Pool the measures of a set of tracks; ``top``: how many of the most waited-in cells to keep."""
    known = [m for m in measures if m.survived is not None]
    steps = sum(m.steps for m in measures)
    detours = [m.detour for m in measures if m.detour is not None]
    sightings = [d for m in measures for d in m.sighting_hops]
    waits = Counter(c for m in measures for c in m.wait_cells)
    return Summary(
        name=name, tracks=len(measures), known=len(known), survived=sum(bool(m.survived) for m in known),
        steps_mean=steps / len(measures), detour_mean=float(np.mean(detours)) if detours else None,
        seen_mean=float(np.mean([m.seen for m in measures])),
        sighting_hops_median=float(np.median(sightings)) if sightings else None,
        sighting_hops_mean=float(np.mean(sightings)) if sightings else None, sightings=len(sightings),
        waits_per_step=sum(m.waits for m in measures) / steps if steps else 0.0,
        longest_wait=max((m.longest_wait for m in measures), default=0),
        wait_cells=sorted(waits.items(), key=lambda kv: (-kv[1], kv[0]))[:top],
        lppo_steps_per_step=sum(m.lppo_steps for m in measures) / (steps + len(measures)),
        lppos_mean=float(np.mean([m.lppos for m in measures])))


def departures(result: Any) -> list[dict[str, Any]]:
    """Every scored step of ``result`` (a :class:`~hexplan.scoring.ScoreResult`) whose move is not the
    planner's most likely move: track, step, cell, the move taken, the planner's, and both probabilities."""
    out = []
    for ts in result.tracks:
        for i in ts.departures().tolist():
            legal = ts.moves[i]
            n = ts.counts[i]
            mode_p = float(n[int(np.flatnonzero(legal == ts.mode[i])[0])]) / result.repeats
            out.append({"track": ts.source, "step": int(ts.step[i]), "cell": int(ts.cell[i]), "moved": int(ts.moved[i]),
                        "planner": int(ts.mode[i]), "p_moved": float(ts.p[i]), "planner_share": mode_p})
    return out


def departure_summary(result: Any) -> dict[str, Any]:
    """How often and where the moves depart from ``result``'s planner's most likely move."""
    rows = departures(result)
    cells = Counter(r["cell"] for r in rows)
    return {"planner": result.label, "steps": result.steps, "departures": len(rows),
            "share": len(rows) / result.steps if result.steps else None,
            "cells": sorted(cells.items(), key=lambda kv: (-kv[1], kv[0]))[:10]}


def behaviour_of_sets(arena: Any, world: Any, groups: Sequence[tuple[str, Sequence[Any]]], planner: str | None = None,
                      budget: Any = 100, *, repeats: int = 20, seed: int = 0,
                      on_score: Callable[[str, Any], None] | None = None) -> tuple[list[Summary], list[tuple[str, Any]]]:
    """The :class:`Summary` of each ``(name, tracks)`` set, with its departures from ``planner`` at
    ``budget`` when one is named; and the ``(name, ScoreResult)`` pairs for :func:`plot_departures`."""
    from hexplan.scoring.score import score_tracks

    summaries, panels = [], []
    for name, tracks in groups:
        s = summarise(name, [measure(t, world) for t in tracks])
        if planner is not None:
            result = score_tracks(arena, tracks, planner, budget, repeats=repeats, seed=seed, bootstrap=1)
            s.departures = departure_summary(result)
            panels.append((name, result))
            if on_score is not None:
                on_score(name, result)
        summaries.append(s)
    return summaries, panels


def plot_departures(world: Any, panels: Sequence[tuple[str, Any]], path: str | Path, title: str = "") -> None:
    """A PNG of the arena's hexagons per ``(name, ScoreResult)`` panel: each visited cell coloured by the
    share of its scored steps whose move departed from the planner's most likely move; an arrow from a
    cell to the move taken instead (red) and to the planner's (blue) at each departure (a ring: a wait)."""
    import math

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from matplotlib.colors import Normalize

    grid = world.grid
    centres = np.asarray(grid.positions) / grid.spacing
    t = np.radians(60.0 * np.arange(6))
    tile = np.column_stack((np.sin(t), np.cos(t))) / math.sqrt(3.0)  # pointy-top, as the layout (lppo's plot)
    polys = centres[:, None, :] + tile[None, :, :]
    free = np.asarray(world.free, dtype=bool)
    fig, axes = plt.subplots(1, len(panels), figsize=(6.2 * len(panels), 6.0), constrained_layout=True, squeeze=False)
    for ax, (name, result) in zip(axes[0], panels):
        visits = np.zeros(len(free))
        departed = np.zeros(len(free))
        for ts in result.tracks:
            np.add.at(visits, ts.cell, 1)
            np.add.at(departed, ts.cell[ts.departures()], 1)
        share = np.where(visits > 0, departed / np.maximum(visits, 1), np.nan)
        coll = PolyCollection(polys, edgecolors="white", linewidths=0.3)
        coll.set_array(np.ma.masked_invalid(np.where(free, share, np.nan)))
        cmap = matplotlib.colormaps["Oranges"].copy()
        cmap.set_bad("#f2f2f2")
        coll.set_cmap(cmap)
        coll.set_norm(Normalize(0.0, 1.0))
        ax.add_collection(coll)
        ax.add_collection(PolyCollection(polys[~free], facecolors="#303030", edgecolors="white", linewidths=0.3))
        for ts in result.tracks:
            for i in ts.departures().tolist():
                a = centres[ts.cell[i]]
                for target, colour in ((ts.moved[i], "#d62728"), (ts.mode[i], "#1f77b4")):
                    b = centres[target]
                    if target == ts.cell[i]:
                        ax.scatter(*a, s=60, facecolors="none", edgecolors=colour, linewidths=1.0, zorder=3)
                    else:
                        ax.annotate("", xy=a + 0.7 * (b - a), xytext=a, zorder=3,
                                    arrowprops={"arrowstyle": "->", "color": colour, "lw": 0.9, "alpha": 0.7})
        ends = [int(world.start), int(world.goal)]
        ax.scatter(centres[ends, 0], centres[ends, 1], s=70, c="#2ca02c", marker="*", zorder=4)
        lp = [c for c in np.asarray(world.lppo).tolist() if c not in ends]
        ax.scatter(centres[lp, 0], centres[lp, 1], s=6, c="#555555", zorder=2)
        ax.set_xlim(centres[:, 0].min() - 1, centres[:, 0].max() + 1)
        ax.set_ylim(centres[:, 1].min() - 1, centres[:, 1].max() + 1)
        ax.set_aspect("equal")
        ax.set_axis_off()
        n = sum(ts.departures().size for ts in result.tracks)
        ax.set_title(f"{name}\nunder {result.label}: {n} of {result.steps} moves depart", fontsize=10)
        fig.colorbar(coll, ax=ax, shrink=0.6, label="share of the cell's moves that depart")
    fig.suptitle(title or "departures: red the move taken, blue the planner's most likely (a ring: stay); grey dots LPPOs")
    fig.savefig(path, dpi=110)
    plt.close(fig)
