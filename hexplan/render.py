"""Drawing an episode of a ``hexplan run --log`` file (.png or .gif): what ``hexplan render`` writes.

A frame shows the arena (obstacles, LPPO cells, start and goal), the predator belief the planner
decided on as a heat map (the log's most probable cells), and both trajectories so far: the prey's,
and the predator's true one (dotted where the prey did not see it). A .png is the last frame; a
.gif replays the episode one decision per frame. :func:`read_replay` checks the log as it reads it
(bounded size, every record's fields), so a damaged log is an input error, not a traceback.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hexplan.errors import ConfigError, HexplanError, InputError, Issue


FORMATS = (".png", ".gif")


@dataclass
class Replay:
    """One episode read back from a log: the run header, its step records and its end record."""

    header: dict[str, Any]
    episode: int
    steps: list[dict[str, Any]] = field(default_factory=list)
    end: dict[str, Any] | None = None

    @property
    def prey_path(self) -> list[int]:
        cells = [s["prey"] for s in self.steps]
        if self.end is not None and self.end.get("prey", -1) >= 0:
            cells.append(self.end["prey"])
        return cells

    @property
    def predator_path(self) -> list[int]:
        cells = [s["predator"] for s in self.steps]
        if self.end is not None and self.end.get("predator", -1) >= 0:
            cells.append(self.end["predator"])
        return cells

    @property
    def seen(self) -> list[bool]:
        return [s.get("seen", -1) >= 0 for s in self.steps] + ([False] if self.end is not None else [])


#: The largest episode log ``hexplan render`` reads (docs/cli.md, "Input limits"): a thousand
#: episodes of the paper's arena log about 60 MB.
MAX_LOG_BYTES = 256 * 1024 * 1024


def _int_in(value: Any, low: int, high: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and low <= value < high


def _check_header(path: Path, number: int, header: dict[str, Any]) -> None:
    """The arena of a run header as the painter uses it: radius, spacing, start, goal and cell lists."""
    from hexplan.arena.schema import MAX_RADIUS

    a = header.get("arena")
    problem = None
    if not isinstance(a, dict):
        problem = "arena", "expected a mapping"
    elif not _int_in(a.get("radius"), 1, MAX_RADIUS + 1):
        problem = "arena.radius", f"expected a whole number from 1 to {MAX_RADIUS}"
    elif isinstance(a.get("spacing"), bool) or not isinstance(a.get("spacing"), (int, float)) or not 0 < a["spacing"] < 1e6:
        problem = "arena.spacing", "expected a positive number of metres"
    else:
        n = 3 * a["radius"] * (a["radius"] + 1) + 1
        for key in ("start", "goal"):
            if not _int_in(a.get(key), 0, n):
                problem = f"arena.{key}", f"expected a cell id 0..{n - 1}"
        for key in ("obstacles", "lppo"):
            if not isinstance(a.get(key, []), list) or not all(_int_in(c, 0, n) for c in a.get(key, [])):
                problem = f"arena.{key}", f"expected a list of cell ids 0..{n - 1}"
    if problem is not None:
        raise ConfigError([Issue(str(path), number, 1, problem[0], f"{problem[1]} (not a `hexplan run --log` header)")])


def _check_record(path: Path, number: int, record: dict[str, Any], cells: int) -> None:
    """A step or end record as the painter uses it: cells in range, a belief of ``[cell, p]`` pairs."""
    problem = None
    if record["type"] == "step" and not _int_in(record.get("step"), 0, 1 << 62):
        problem = "step", "expected a step number"
    elif not _int_in(record.get("prey", -1 if record["type"] == "end" else None), -1, cells):
        problem = "prey", f"expected a cell id 0..{cells - 1}"
    elif not _int_in(record.get("predator", -1), -1, cells) or not _int_in(record.get("seen", -1), -1, cells):
        problem = "predator", f"expected a cell id 0..{cells - 1} or -1"
    elif record["type"] == "step" and record.get("prey", -1) < 0:
        problem = "prey", f"expected a cell id 0..{cells - 1}"
    else:
        belief = record.get("belief") or {}
        top = belief.get("top", []) if isinstance(belief, dict) else None
        if not isinstance(top, list) or not all(isinstance(t, list) and len(t) == 2 and _int_in(t[0], 0, cells)
                                                and isinstance(t[1], (int, float)) and not isinstance(t[1], bool)
                                                and math.isfinite(t[1]) for t in top):
            problem = "belief.top", "expected a list of [cell, probability] pairs"
    if problem is not None:
        raise ConfigError([Issue(str(path), number, 1, problem[0], problem[1])])


def read_replay(path: Path, episode: int | None = None) -> Replay:
    """Episode ``episode`` (default: the first in the file) of the log at ``path``."""
    from hexplan.io import read_regular_file

    data = read_regular_file(path, MAX_LOG_BYTES, "the log")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: the log is not UTF-8 text (byte {exc.start})") from None
    header = None
    chosen: Replay | None = None
    episodes: list[int] = []
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError as exc:
            if number == len(text.splitlines()):
                break  # a run killed mid-write leaves a partial last line: the rest is good
            raise ConfigError([Issue(str(path), number, exc.colno, "", f"not a JSON line: {exc.msg}")]) from None
        except (RecursionError, ValueError) as exc:  # nested too deeply; an integer of more than 4300 digits
            problem = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)
            raise ConfigError([Issue(str(path), number, 1, "", f"not a log record: {problem}")]) from None
        if not isinstance(record, dict):
            raise ConfigError([Issue(str(path), number, 1, "", "a log record is a JSON object")])
        kind = record.get("type")
        if kind == "run":
            _check_header(path, number, record)
            header = record
            continue
        if kind not in ("step", "end"):
            continue
        ep = record.get("episode")
        if ep not in episodes:
            episodes.append(ep)
        if chosen is None and (episode is None or ep == episode):
            if header is None:
                raise ConfigError([Issue(str(path), number, 1, "", "episode records before the run header: not a `hexplan run --log` file")])
            chosen = Replay(header, ep)
        if chosen is not None and ep == chosen.episode:
            radius = header["arena"]["radius"]  # type: ignore[index]
            _check_record(path, number, record, 3 * radius * (radius + 1) + 1)
            if kind == "step":
                chosen.steps.append(record)
            else:
                chosen.end = record
    if header is None:
        raise ConfigError([Issue(str(path), 1, 1, "", "no run header: not a `hexplan run --log` file")])
    if chosen is None or not chosen.steps:
        listed = ", ".join(map(str, episodes[:20])) or "none"
        which = f"episode {episode}" if episode is not None else "any episode"
        raise InputError(f"{path}: no steps of {which} in the log (episodes: {listed})")
    return chosen


def tile_polygons(positions: np.ndarray, spacing: float) -> np.ndarray:
    """``(N, 6, 2)`` pointy-top hexagon vertices around cell centres (circumradius spacing / sqrt 3)."""
    t = np.radians(60.0 * np.arange(6))
    r = spacing / math.sqrt(3.0)
    return positions[:, None, :] + r * np.column_stack((np.sin(t), np.cos(t)))[None, :, :]


class Painter:
    """Draws frames of a :class:`Replay` on one matplotlib figure (reused across frames)."""

    def __init__(self, replay: Replay, dpi: int = 100):
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.collections import PolyCollection

        from hexplan.grid import HexGrid

        self.replay = replay
        a = replay.header["arena"]
        self.grid = HexGrid(int(a["radius"]), float(a["spacing"]))
        pos = self.grid.positions
        self.pos = pos
        n = self.grid.size
        self.free = np.ones(n, dtype=bool)
        self.free[[c for c in a.get("obstacles", []) if 0 <= c < n]] = False
        self.cmap = plt.get_cmap("YlOrRd")
        self.fig, self.ax = plt.subplots(figsize=(7.5, 6.6), dpi=dpi)
        self.ax.set_aspect("equal")
        self.ax.axis("off")
        self.tiles = PolyCollection(tile_polygons(pos, self.grid.spacing), edgecolors="#d0d0d0", linewidths=0.4)
        self.ax.add_collection(self.tiles)
        pad = self.grid.spacing
        self.ax.set_xlim(pos[:, 0].min() - pad, pos[:, 0].max() + pad)
        self.ax.set_ylim(pos[:, 1].min() - pad, pos[:, 1].max() + 2 * pad)
        lppo = [c for c in a.get("lppo", []) if 0 <= c < n]
        self.ax.scatter(pos[lppo, 0], pos[lppo, 1], s=16, facecolors="none", edgecolors="#2a9d8f", linewidths=1.0, label="LPPO", zorder=3)
        start, goal = int(a["start"]), int(a["goal"])
        self.ax.scatter(*pos[start], marker="s", s=60, color="#264653", zorder=4, label="start")
        self.ax.scatter(*pos[goal], marker="*", s=140, color="#e9c46a", edgecolors="#6b5300", zorder=4, label="goal")
        (self.prey_line,) = self.ax.plot([], [], "-", color="#1d4ed8", lw=2.0, zorder=5, label="prey")
        (self.pred_line,) = self.ax.plot([], [], ":", color="#dc2626", lw=1.6, zorder=5, label="predator (true)")
        self.pred_seen = self.ax.scatter([], [], s=18, color="#dc2626", zorder=6, label="predator seen")
        (self.prey_dot,) = self.ax.plot([], [], "o", color="#1d4ed8", ms=8, zorder=7)
        (self.pred_dot,) = self.ax.plot([], [], "o", color="#dc2626", ms=8, zorder=7)
        self.title = self.ax.set_title("", fontsize=9)
        self.ax.legend(loc="upper left", fontsize=7, frameon=False, ncol=3)
        h = replay.header
        b = h.get("budget") or {}
        budget = " + ".join(x for x in (f"{b['branches']} branches" if b.get("branches") else "", f"{b['ms']} ms" if b.get("ms") else "") if x)
        self.caption = f"{a.get('name', '')} ({a.get('rules', '')})  {h.get('planner', '')} {budget}  filter {h.get('filter', '')}  episode {replay.episode}"

    def frame(self, t: int) -> None:
        """Draw the state at step index ``t`` (``len(steps)``: after the last move)."""
        r = self.replay
        steps = r.steps
        t = min(t, len(steps))
        belief_at = steps[min(t, len(steps) - 1)]
        p = np.zeros(self.grid.size)
        for cell, prob in (belief_at.get("belief") or {}).get("top", []):
            if 0 <= cell < self.grid.size:
                p[int(cell)] = prob
        peak = p.max() if p.max() > 0 else 1.0
        colours = self.cmap(0.15 + 0.75 * p / peak)
        colours[self.free & (p == 0)] = (0.97, 0.97, 0.97, 1.0)
        colours[~self.free] = (0.2, 0.22, 0.25, 1.0)
        self.tiles.set_facecolors(colours)
        prey = r.prey_path[: t + 1]
        pred = r.predator_path[: t + 1]
        seen = r.seen[: t + 1]
        self.prey_line.set_data(self.pos[prey, 0], self.pos[prey, 1])
        self.pred_line.set_data(self.pos[pred, 0], self.pos[pred, 1])
        seen_cells = [c for c, s in zip(pred, seen) if s]
        self.pred_seen.set_offsets(self.pos[seen_cells] if seen_cells else np.empty((0, 2)))
        self.prey_dot.set_data([self.pos[prey[-1], 0]], [self.pos[prey[-1], 1]])
        self.pred_dot.set_data([self.pos[pred[-1], 0]], [self.pos[pred[-1], 1]])
        outcome = f"  {r.end['outcome']}" if (r.end is not None and t >= len(steps)) else ""
        step = steps[t]["step"] if t < len(steps) else (r.end or {}).get("steps", len(steps))
        belief = belief_at.get("belief") or {}
        self.title.set_text(f"{self.caption}\nstep {step}{outcome}   belief: MAP cell {belief.get('map', '?')} p={belief.get('p_map', '?')}")

    def image(self) -> np.ndarray:
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        import matplotlib.pyplot as plt

        plt.close(self.fig)


def render(log: Path, out: Path, episode: int | None = None, fps: float = 6.0, dpi: int = 100) -> int:
    """Write ``out`` (.png: last frame; .gif: every step) for an episode of ``log``; the number of frames."""
    suffix = out.suffix.lower()
    if not 0.1 <= fps <= 100:  # click's range lets nan through
        raise ConfigError([Issue("--fps", 0, 0, "", f"must be within [0.1, 100], got {fps}")])
    if suffix not in FORMATS:
        raise ConfigError([Issue("--out", 0, 0, "", f"{out}: the format is chosen by the suffix: one of {', '.join(FORMATS)}")])
    replay = read_replay(log, episode)
    painter = Painter(replay, dpi)
    try:
        if suffix == ".png":
            painter.frame(len(replay.steps))
            painter.fig.savefig(out, dpi=dpi)
            return 1
        from PIL import Image

        frames = []
        for t in range(len(replay.steps) + 1):
            painter.frame(t)
            frames.append(Image.fromarray(painter.image()).convert("P", palette=Image.ADAPTIVE, colors=128))
        duration = int(round(1000.0 / max(fps, 0.1)))
        frames[0].save(out, save_all=True, append_images=frames[1:], duration=[duration] * (len(frames) - 1) + [duration * 6], loop=0, optimize=False)
        return len(frames)
    except OSError as exc:
        raise HexplanError(f"{out}: cannot write: {exc.strerror or exc}") from None
    finally:
        painter.close()
