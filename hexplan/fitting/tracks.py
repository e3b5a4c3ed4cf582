"""Recorded episodes as tracks of cells, one entry per prey step, from the files a lab has.

A :class:`Track` is what fitting a predator (and scoring a prey) needs of an episode: the prey's cell
after each of its steps and the predator's cell at the same moments, with whether the prey saw it.
Three sources are read, every one bounded (a size cap, regular files only) and checked against the
arena it is fitted on:

- hexplan's own episode logs (``hexplan run --log``, ``sweep``, the rig and habitat transports): their
  step records already are prey steps;
- the lab's experiment files (the JSON its experiment service and ``cellworld.Experiment.save`` write):
  timed locations of ``prey`` and ``predator`` in canonical units, cut into prey steps here;
- a plain CSV, ``episode,time,agent`` and either ``cell`` or ``x,y`` (metres, the arena's centre at the
  origin, as :attr:`hexplan.grid.HexGrid.positions`), also cut into prey steps.

A timed track becomes prey steps by sampling it once per prey step (``step_s``: by default the time the
prey takes to cross one cell, the clock of the real-time transports): each animal's cell at a sample
is its last recorded one at or before it, so a prey that waits still makes steps.
Mistakes raise :class:`hexplan.errors.InputError` naming the file and its line or episode, before any
output is written.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from hexplan.errors import InputError
from hexplan.io import read_regular_file

#: The largest track file read (bytes): a day of the lab's 90 Hz tracking is about 60 MB of JSON.
MAX_TRACK_BYTES = 256 * 1024 * 1024

#: Recorded cell of a predator the prey did not see.
UNSEEN = -1


@dataclass(frozen=True)
class Track:
    """One episode: ``prey[t]``, ``predator[t]`` (-1 if not recorded) and ``seen[t]`` after prey step t.

    ``source`` names the file and episode (for messages); ``outcome`` is the episode's end as recorded
    (``goal``, ``capture``, ``timeout``, ``interrupted``, or ``""`` when the file does not say).
    """

    source: str
    prey: np.ndarray
    predator: np.ndarray
    seen: np.ndarray
    outcome: str = ""

    def __len__(self) -> int:
        return int(self.prey.shape[0])

    def observed(self, full: bool) -> np.ndarray:
        """The predator's cell per step as a fit reads it: the whole track, or only what the prey saw."""
        if full:
            return self.predator.astype(np.int32)
        return np.where(self.seen, self.predator, UNSEEN).astype(np.int32)


@dataclass(frozen=True)
class TrackWorld:
    """What reading a track needs of the arena: its identity and geometry."""

    name: str
    world_key: str
    radius: int
    free: np.ndarray        # bool per cell
    visible: Any            # visible[a, b]: line of sight between cells
    metres: np.ndarray      # (cells, 2) centres in metres, the arena's centre at the origin
    canonical: np.ndarray   # (cells, 2) centres in the lab's canonical units
    step_s: float           # seconds per prey step: one cell at the prey's speed

    @classmethod
    def of(cls, problem: Any) -> "TrackWorld":
        world = problem.world
        w = world.arrays()
        free = np.zeros(len(w.positions), dtype=bool)
        free[w.free_cells] = True
        return cls(problem.arena.name, world.key, problem.arena.radius, free, w.visible,
                   np.asarray(world.grid.positions), np.asarray(world.grid.canonical_positions),
                   problem.arena.spacing / problem.arena.prey.speed_mps)

    def nearest_free(self, xy: np.ndarray, centres: np.ndarray) -> np.ndarray:
        """The nearest free cell of each point (an obstacle's centre is never where an animal stands)."""
        ids = np.flatnonzero(self.free)
        d = ((xy[:, None, :] - centres[ids][None, :, :]) ** 2).sum(axis=2)
        return ids[np.argmin(d, axis=1)].astype(np.int32)


def read_tracks(paths: Sequence[str | Path], world: TrackWorld, kind: str = "auto", step_s: float | None = None) -> list[Track]:
    """Every episode of ``paths`` as a :class:`Track` of ``world``; ``kind``: auto, log, lab or csv.

    ``step_s``: seconds per prey step for timed tracks (the lab's files, CSV); default the arena's own,
    one cell at the prey's speed (``spacing / prey.speed_mps``, 0.144 s in the lab's arena).
    """
    step = world.step_s if step_s is None else float(step_s)
    if not step > 0:
        raise InputError(f"seconds per prey step must be > 0, got {step_s}")
    tracks: list[Track] = []
    for path in paths:
        text = _text(path)
        k = kind if kind != "auto" else _guess(path, text)
        if k == "log":
            tracks += _from_log(str(path), text, world)
        elif k == "lab":
            tracks += _from_lab(str(path), text, world, step)
        elif k == "csv":
            tracks += _from_csv(str(path), text, world, step)
        else:
            raise InputError(f"{path}: unknown track format {k!r} (log, lab or csv)")
    if not tracks:
        raise InputError(f"{', '.join(map(str, paths))}: no episode with at least two prey steps")
    return tracks


def _text(path: str | Path) -> str:
    raw = read_regular_file(path, MAX_TRACK_BYTES, "track file")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start})") from None


def _guess(path: str | Path, text: str) -> str:
    head = text.lstrip()[:4096]
    if str(path).lower().endswith(".csv"):
        return "csv"
    if head.startswith("{") and '"type"' in head.split("\n", 1)[0]:
        return "log"
    if head.startswith("{") and '"episodes"' in head:
        return "lab"
    if head.startswith("{"):
        return "log"
    return "csv"


def _cell(value: Any, world: TrackWorld, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"{where}: expected a cell id, got {value!r}")
    if not 0 <= value < len(world.free):
        raise InputError(f"{where}: cell {value} is off the arena ({len(world.free)} cells, radius {world.radius})")
    if not world.free[value]:
        raise InputError(f"{where}: cell {value} is an obstacle of {world.name}")
    return value


def _track(source: str, prey: list[int], predator: list[int], world: TrackWorld, outcome: str = "") -> Track:
    p = np.asarray(prey, dtype=np.int32)
    q = np.asarray(predator, dtype=np.int32)
    seen = np.array([b >= 0 and bool(world.visible[a, b]) for a, b in zip(p.tolist(), q.tolist())], dtype=bool)
    return Track(source, p, q, seen, outcome)


# -- hexplan's logs ------------------------------------------------------------------------------------

def _from_log(path: str, text: str, world: TrackWorld) -> list[Track]:
    steps: dict[int, list[tuple[int, int, int]]] = {}
    ends: dict[int, dict[str, Any]] = {}
    header_seen = False
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        where = f"{path}:{number}"
        try:
            record = json.loads(line)
        except json.JSONDecodeError as exc:
            raise InputError(f"{where}: not a JSON record ({exc.msg}); a truncated log?") from None
        if not isinstance(record, dict):
            raise InputError(f"{where}: not a log record")
        kind = record.get("type")
        if kind == "run":
            header_seen = True
            arena = record.get("arena") or {}
            key = arena.get("world_key")
            if key is not None and key != world.world_key:
                raise InputError(f"{where}: the log is of another world: world key {key} (arena {arena.get('name')!r}, "
                                 f"radius {arena.get('radius')}), not {world.world_key} ({world.name!r}, radius {world.radius})")
        elif kind == "step":
            if not header_seen:
                raise InputError(f"{where}: a step before the log's run header")
            ep = record.get("episode")
            step = record.get("step")
            got = steps.setdefault(ep, [])
            if not isinstance(step, int) or (got and step != got[-1][0] + 1) or (not got and step != 0):
                raise InputError(f"{where}: episode {ep}: step {step!r} out of order (interleaved or cut logs?)")
            got.append((step, _cell(record.get("prey"), world, f"{where}: prey"),
                        _cell(record.get("predator"), world, f"{where}: predator")))
        elif kind == "end":
            ends[record.get("episode")] = record
    tracks = []
    for ep, got in steps.items():
        end = ends.get(ep)
        prey = [p for _, p, _ in got]
        predator = [q for _, _, q in got]
        outcome = ""
        if end is not None:
            outcome = str(end.get("outcome", ""))
            # the end record holds the cells after the last step; a capture or goal ends mid-turn: not kept
            if outcome in ("timeout",) and isinstance(end.get("prey"), int) and isinstance(end.get("predator"), int):
                prey.append(_cell(end["prey"], world, f"{path}: episode {ep}: end prey"))
                predator.append(_cell(end["predator"], world, f"{path}: episode {ep}: end predator"))
        if len(prey) >= 2:
            tracks.append(_track(f"{path} episode {ep}", prey, predator, world, outcome))
    if not header_seen:
        raise InputError(f"{path}: not a hexplan episode log (no run header)")
    return tracks


# -- timed tracks (the lab's files, CSV) ----------------------------------------------------------------

def prey_steps(source: str, times: dict[str, np.ndarray], cells: dict[str, np.ndarray], step_s: float,
               world: TrackWorld, outcome: str = "") -> Track | None:
    """A timed episode sampled every ``step_s`` seconds (one prey step), from the prey's first record to
    the last record of either animal: each animal's cell at a sample is its last recorded one at or
    before it. None when fewer than two samples carry both animals."""
    for agent in ("prey", "predator"):
        if agent not in times or not len(times[agent]):
            raise InputError(f"{source}: no {agent} track")
    sampled = {}
    t0 = float(times["prey"].min())
    t1 = float(max(times["prey"].max(), times["predator"].max()))
    grid = t0 + step_s * np.arange(int(np.floor((t1 - t0) / step_s + 1e-9)) + 1)
    for agent in ("prey", "predator"):
        order = np.argsort(times[agent], kind="stable")
        t, c = times[agent][order], cells[agent][order]
        idx = np.searchsorted(t, grid + 1e-9 * step_s, side="right") - 1
        sampled[agent] = np.where(idx >= 0, c[np.maximum(idx, 0)], -1)
    keep = (sampled["prey"] >= 0) & (sampled["predator"] >= 0)
    first = int(np.argmax(keep)) if keep.any() else len(keep)
    prey, predator = sampled["prey"][first:], sampled["predator"][first:]
    if len(prey) < 2:
        return None
    return _track(source, prey.tolist(), predator.tolist(), world, outcome)


def _from_lab(path: str, text: str, world: TrackWorld, step_s: float) -> list[Track]:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}:{exc.lineno}:{exc.colno}: not JSON ({exc.msg}); a truncated experiment file?") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("episodes"), list):
        raise InputError(f"{path}: not a lab experiment file (no 'episodes' list)")
    occlusions = doc.get("occlusions")
    if isinstance(occlusions, str) and occlusions and not world.name.endswith(occlusions) and occlusions not in world.name:
        raise InputError(f"{path}: the experiment was run in world {occlusions!r}; the arena is {world.name!r}")
    tracks = []
    for e, episode in enumerate(doc["episodes"]):
        where = f"{path}: episode {e}"
        steps = episode.get("trajectories") if isinstance(episode, dict) else None
        if not isinstance(steps, list):
            raise InputError(f"{where}: no trajectories")
        by: dict[str, tuple[list[float], list[tuple[float, float]]]] = {}
        for s, step in enumerate(steps):
            try:
                agent = str(step["agent_name"])
                t = float(step["time_stamp"])
                x, y = float(step["location"]["x"]), float(step["location"]["y"])
            except (KeyError, TypeError, ValueError):
                raise InputError(f"{where}: step {s}: expected agent_name, time_stamp and location {{x, y}}") from None
            if not all(np.isfinite((t, x, y))):
                raise InputError(f"{where}: step {s}: a non-finite time or location")
            ts, xy = by.setdefault(agent, ([], []))
            ts.append(t)
            xy.append((x, y))
        times, cells = {}, {}
        for agent, (ts, xy) in by.items():
            pts = np.asarray(xy, dtype=np.float64)
            _on_arena(pts, world.canonical, f"{where}: {agent}", world)
            times[agent] = np.asarray(ts)
            cells[agent] = world.nearest_free(pts, world.canonical)
        outcome = "capture" if episode.get("captures") else ""
        track = prey_steps(where, times, cells, step_s, world, outcome)
        if track is not None:
            tracks.append(track)
    return tracks


def _on_arena(points: np.ndarray, centres: np.ndarray, where: str, world: TrackWorld) -> None:
    """Refuse points farther than one spacing outside the arena's cells."""
    spacing = float(np.min(np.hypot(*(centres[1:] - centres[0]).T)))
    nearest = np.sqrt(((points[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2).min(axis=1))
    bad = np.flatnonzero(nearest > 1.5 * spacing)
    if bad.size:
        x, y = points[bad[0]]
        raise InputError(f"{where}: location ({x:.4g}, {y:.4g}) is off the arena ({world.name!r}, radius {world.radius}); "
                         f"{bad.size} such")


CSV_COLUMNS = ("episode", "time", "agent")


def _from_csv(path: str, text: str, world: TrackWorld, step_s: float) -> list[Track]:
    reader = csv.DictReader(io.StringIO(text))
    columns = set(reader.fieldnames or ())
    missing = [c for c in CSV_COLUMNS if c not in columns]
    if missing or not ({"cell"} <= columns or {"x", "y"} <= columns):
        need = ", ".join(missing) if missing else "cell, or x and y"
        raise InputError(f"{path}:1: missing column(s) {need}; expected episode,time,agent and cell or x,y "
                         f"(got {', '.join(reader.fieldnames or ()) or 'none'})")
    by_cell = "cell" in columns
    episodes: dict[str, dict[str, tuple[list[float], list[Any]]]] = {}
    for number, row in enumerate(reader, 2):
        where = f"{path}:{number}"
        try:
            t = float(row["time"])
            agent = row["agent"].strip()
            if by_cell:
                value: Any = int(row["cell"])
            else:
                value = (float(row["x"]), float(row["y"]))
        except (TypeError, ValueError, AttributeError):
            raise InputError(f"{where}: expected a number in time and {'cell' if by_cell else 'x, y'}") from None
        if not np.isfinite(t) or (not by_cell and not all(np.isfinite(value))):
            raise InputError(f"{where}: a non-finite number")
        if agent not in ("prey", "predator"):
            raise InputError(f"{where}: agent must be prey or predator, got {agent!r}")
        if by_cell:
            _cell(value, world, where)
        ts, vs = episodes.setdefault(row["episode"], {}).setdefault(agent, ([], []))
        ts.append(t)
        vs.append(value)
    tracks = []
    for ep, agents in episodes.items():
        where = f"{path}: episode {ep}"
        times, cells = {}, {}
        for agent, (ts, vs) in agents.items():
            times[agent] = np.asarray(ts)
            if by_cell:
                cells[agent] = np.asarray(vs, dtype=np.int32)
            else:
                pts = np.asarray(vs, dtype=np.float64)
                _on_arena(pts, world.metres, f"{where}: {agent}", world)
                cells[agent] = world.nearest_free(pts, world.metres)
        track = prey_steps(where, times, cells, step_s, world)
        if track is not None:
            tracks.append(track)
    return tracks


def tracks_to_csv(tracks: Iterable[Track]) -> str:
    """The tracks as the CSV this module reads (``episode,time,agent,cell``; time in prey steps: read it
    back with ``step_s=1``)."""
    out = ["episode,time,agent,cell"]
    for e, t in enumerate(tracks):
        for s in range(len(t)):
            out.append(f"{e},{s},prey,{int(t.prey[s])}")
            out.append(f"{e},{s},predator,{int(t.predator[s])}")
    return "\n".join(out) + "\n"
