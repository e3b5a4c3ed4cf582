"""From episode-log records to what the viewer's page draws (the page data), record by record.

A ``hexplan run --log`` file (docs/episodes.md, "The log") is read leniently: the page must open on a
log cut short by a crash, written by another version, or holding no belief, and say what is missing.
So a record that cannot be drawn becomes a *note* (shown on the page and printed by ``hexplan view``),
never an error; only a file with no run header at all is refused. :class:`PageData` is fed one record
at a time, by :func:`read_log` from a file and by :class:`hexplan.view.LiveView` from a running agent,
and returns the page *events* each record makes (what a live page is sent).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hexplan.errors import InputError

#: The version of the page data (what ``view.js`` reads); independent of the log's version.
PAGE_FORMAT = 1

#: The log versions this module knows (``hexplan.agent.LOG_VERSION`` and before).
KNOWN_LOG_VERSIONS = (1,)

#: The largest log ``hexplan view`` reads (as ``hexplan render``: a thousand episodes of the lab's arena
#: log about 60 MB; docs/cli.md, "Input limits").
MAX_LOG_BYTES = 256 * 1024 * 1024

#: The most notes a page lists; the rest are counted.
MAX_NOTES = 40

#: The largest arena radius drawn (the arena DSL's own limit).
MAX_RADIUS = 100


def _is_int(value: Any, low: int, high: int) -> bool:
    """``value`` is an int (not a bool) with ``low <= value < high``."""
    return isinstance(value, int) and not isinstance(value, bool) and low <= value < high


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _scalars(mapping: Any, limit: int = 24) -> dict[str, Any]:
    """The short scalar fields of a mapping (a belief summary, faults): what a side panel lists."""
    if not isinstance(mapping, dict):
        return {}
    out = {}
    for k, v in list(mapping.items())[:limit]:
        if isinstance(v, bool) or v is None or (isinstance(v, (int, float)) and _is_number(v)) or (isinstance(v, str) and len(v) <= 80):
            out[str(k)[:40]] = v
    return out


def arena_geometry(arena: Any) -> tuple[dict[str, Any] | None, str | None]:
    """The arena of a run header as the page draws it, or ``(None, why not)``.

    Cell centres come from the grid (``hexplan.grid.HexGrid``: doubled coordinates, neighbours one
    spacing apart), in spacing units with y up, three decimals.
    """
    from hexplan.grid import HexGrid, cell_count

    if not isinstance(arena, dict):
        return None, "the run header has no arena"
    radius = arena.get("radius")
    if not _is_int(radius, 1, MAX_RADIUS + 1):
        return None, f"arena.radius: expected a whole number from 1 to {MAX_RADIUS}"
    n = cell_count(radius)
    problems = []
    cells: dict[str, Any] = {}
    for key in ("start", "goal"):
        value = arena.get(key)
        if _is_int(value, 0, n):
            cells[key] = value
        else:
            problems.append(f"arena.{key}")
            cells[key] = -1
    for key in ("obstacles", "lppo"):
        value = arena.get(key, [])
        if isinstance(value, list) and all(_is_int(c, 0, n) for c in value):
            cells[key] = sorted(set(value))
        else:
            problems.append(f"arena.{key}")
            cells[key] = []
    xy = np.round(HexGrid(radius, 1.0).positions, 3).ravel().tolist()
    geometry = {"name": str(arena.get("name", ""))[:200], "rules": str(arena.get("rules", ""))[:80], "radius": radius,
                "cells": n, "xy": xy, **cells}
    return geometry, ("not drawn: " + ", ".join(problems) + " (expected cell ids 0.." + str(n - 1) + ")") if problems else None


@dataclass
class PageData:
    """The page's data, built from log records in order (:meth:`add`); :meth:`to_dict` is what the page embeds.

    ``source`` names the log (shown on the page). ``episodes`` keeps, per episode index in order of
    first appearance, its steps (page form, below) and its end record. Each step of the page form:
    ``step``, ``prey``, ``predator`` (the true cell, -1 unknown), ``seen`` (the prey saw it),
    ``decision`` (the prey's next cell), ``option`` (the target the planner chose: its ``info.option``,
    else the move), ``options`` (``[[target, cell, visits, value], ...]``, ``Decision.options``),
    ``ms``, ``branches``, ``heat`` (the belief quantised as in ``hexplan.agent.belief_heat``: a string
    of levels 0..63 per cell, or None), ``belief`` (the filter's summary scalars), ``reason``
    (a forced move's), ``stale``, ``time``.
    """

    source: str = ""
    live: bool = False
    arena: dict[str, Any] | None = None
    run: dict[str, Any] | None = None
    episodes: dict[Any, dict[str, Any]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    _noted: dict[str, int] = field(default_factory=dict, repr=False)
    _seen: dict[str, bool] = field(default_factory=lambda: dict.fromkeys(("run", "step", "belief", "heat", "top", "options"), False),
                                   repr=False)

    # -- notes --------------------------------------------------------------------------------------

    def note(self, text: str, kind: str | None = None) -> list[dict[str, Any]]:
        """Add a note (once per ``kind``: later ones of the kind are counted, not listed); its event."""
        if kind is not None:
            self._noted[kind] = self._noted.get(kind, 0) + 1
            if self._noted[kind] > 1:
                return []
        if len(self.notes) >= MAX_NOTES:
            return []
        self.notes.append(text)
        return [{"kind": "note", "text": text}]

    def finish(self) -> list[dict[str, Any]]:
        """Notes about what the whole log lacked (no belief, no options, episodes without an end)."""
        events: list[dict[str, Any]] = []
        for kind, count in self._noted.items():
            if count > 1:
                events += self.note(f"({count - 1} more like the note on {kind.replace('-', ' ')})")
        if self.arena is None:
            return events + self.note("no arena to draw: nothing is shown")
        if not self._seen["step"]:
            events += self.note("no step records: the log holds no episode to replay")
            return events
        if not self._seen["belief"]:
            events += self.note("no belief in the log: no heat map is drawn")
        elif not self._seen["heat"]:
            events += self.note("belief: only its most probable cells (belief.top) are in the log, not the whole "
                                "belief (belief.heat): the heat map shows those cells")
        if not self._seen["options"]:
            events += self.note("no options in the log: the planner did not report the options it weighed (Decision.options), "
                                "or the log predates them")
        cut = [str(i) for i, e in self.episodes.items() if e["end"] is None]
        if cut and not self.live:
            events += self.note(f"no end record for episode{'s' if len(cut) > 1 else ''} {', '.join(cut[:10])}"
                                f"{', ...' if len(cut) > 10 else ''}: the log stops inside it (a run still going, killed, or cut short)")
        return events

    # -- records ------------------------------------------------------------------------------------

    def add(self, record: Any, where: str = "") -> list[dict[str, Any]]:
        """Take one log record (``where``: its line, for notes); the page events it makes."""
        at = f"{where}: " if where else ""
        if not isinstance(record, dict):
            return self.note(f"{at}not a log record (a JSON object): skipped", "bad-record")
        kind = record.get("type")
        if kind == "run":
            return self._add_run(record, at)
        if kind not in ("step", "end"):
            return []  # records of other kinds (a later version's) are not drawn
        if self.arena is None:
            return self.note(f"{at}an episode record with no drawable run header before it: skipped", "no-header")
        episode = record.get("episode")
        if not (isinstance(episode, (int, str)) and not isinstance(episode, bool)):
            return self.note(f"{at}episode: expected an episode index: record skipped", "bad-record")
        events = []
        if episode not in self.episodes:
            self.episodes[episode] = {"index": episode, "steps": [], "end": None}
            events.append({"kind": "episode", "index": episode})
        ep = self.episodes[episode]
        if kind == "step":
            step, problem = self._step(record)
            if step is None:
                return events + self.note(f"{at}{problem}: step skipped", "bad-step")
            ep["steps"].append(step)
            self._seen["step"] = True
            return events + [{"kind": "step", "episode": episode, "step": step}]
        end = self._end(record)
        ep["end"] = end
        return events + [{"kind": "end", "episode": episode, "end": end}]

    def _add_run(self, record: dict[str, Any], at: str) -> list[dict[str, Any]]:
        events: list[dict[str, Any]] = []
        self._seen["run"] = True
        version = record.get("version")
        if version not in KNOWN_LOG_VERSIONS:
            known = ", ".join(map(str, KNOWN_LOG_VERSIONS))
            events += self.note(f"{at}log version {json.dumps(version)[:20]}: this hexplan reads version {known}; "
                                "what it recognises is shown, the rest is ignored")
        if self.arena is not None:
            events += self.note(f"{at}a second run header: the log holds more than one run (appended logs); the first run's arena is drawn",
                                "second-header")
            return events
        arena, problem = arena_geometry(record.get("arena"))
        if arena is None:
            return events + self.note(f"{at}cannot draw the arena: {problem}")
        if problem:
            events += self.note(f"{at}{problem}")
        self.arena = arena
        budget = record.get("budget") if isinstance(record.get("budget"), dict) else {}
        self.run = {"planner": str(record.get("planner", ""))[:80], "filter": str(record.get("filter", ""))[:80],
                    "transport": str(record.get("transport", ""))[:80], "seed": record.get("seed") if _is_number(record.get("seed")) else None,
                    "branches": budget.get("branches") if _is_number(budget.get("branches")) else None,
                    "ms": budget.get("ms") if _is_number(budget.get("ms")) else None,
                    "started": str(record.get("started", ""))[:40], "version": version if _is_number(version) else None}
        return events + [{"kind": "run", "arena": self.arena, "run": self.run}]

    def _cell(self, value: Any, unknown: bool = True) -> int | None:
        """A cell id of the arena (or -1 when ``unknown`` is allowed), else None."""
        n = self.arena["cells"]  # type: ignore[index]
        return value if _is_int(value, -1 if unknown else 0, n) else None

    def _step(self, r: dict[str, Any]) -> tuple[dict[str, Any] | None, str]:
        from hexplan.agent import HEAT_ALPHABET, belief_heat

        n = self.arena["cells"]  # type: ignore[index]
        if not _is_int(r.get("step"), 0, 1 << 62):
            return None, "step: expected a step number"
        prey = self._cell(r.get("prey"), unknown=False)
        if prey is None:
            return None, f"prey: expected a cell id 0..{n - 1}"
        predator, seen = self._cell(r.get("predator", -1)), self._cell(r.get("seen", -1))
        if predator is None or seen is None:
            return None, f"predator/seen: expected a cell id 0..{n - 1} or -1"
        decision = self._cell(r.get("decision", -1))
        info = r.get("info") if isinstance(r.get("info"), dict) else {}
        option = self._cell(info.get("option"), unknown=False)
        step = {"step": r["step"], "prey": prey, "predator": predator if predator >= 0 else seen, "seen": seen >= 0,
                "decision": -1 if decision is None else decision,
                "option": option if option is not None else (-1 if decision is None else decision),
                "ms": r["ms"] if _is_number(r.get("ms")) else None,
                "branches": r["branches"] if _is_number(r.get("branches")) else None,
                "reason": str(info.get("reason") or info.get("hold") or "")[:80] or None,
                "stale": bool(r.get("stale", False)), "time": r["time"] if _is_number(r.get("time")) else None,
                "heat": None, "belief": {}, "options": []}
        belief = r.get("belief")
        if isinstance(belief, dict):
            self._seen["belief"] = True
            step["belief"] = _scalars({k: v for k, v in belief.items() if k not in ("top", "heat")})
            heat = belief.get("heat")
            levels = heat.get("levels") if isinstance(heat, dict) else None
            if isinstance(levels, str) and len(levels) <= n and all(c in HEAT_ALPHABET for c in levels):
                step["heat"] = levels
                self._seen["heat"] = True
            elif isinstance(belief.get("top"), list):
                p = np.zeros(n)
                for pair in belief["top"]:
                    if isinstance(pair, list) and len(pair) == 2 and _is_int(pair[0], 0, n) and _is_number(pair[1]) and pair[1] > 0:
                        p[pair[0]] = pair[1]
                step["heat"] = belief_heat(p)["levels"]
                self._seen["top"] = True
        options = r.get("options")
        if isinstance(options, list):
            good = [o for o in options[:32] if isinstance(o, list) and len(o) == 4 and _is_int(o[0], 0, n) and _is_int(o[1], 0, n)
                    and _is_int(o[2], 0, 1 << 62) and _is_number(o[3])]
            step["options"] = [[o[0], o[1], o[2], round(float(o[3]), 4)] for o in good]
            self._seen["options"] = self._seen["options"] or bool(good)
        return step, ""

    def _end(self, r: dict[str, Any]) -> dict[str, Any]:
        prey, predator = self._cell(r.get("prey", -1)), self._cell(r.get("predator", -1))
        return {"outcome": str(r.get("outcome", "unknown"))[:40], "steps": r["steps"] if _is_number(r.get("steps")) else None,
                "prey": -1 if prey is None else prey, "predator": -1 if predator is None else predator,
                "ms_p50": r["ms_p50"] if _is_number(r.get("ms_p50")) else None,
                "ms_p99": r["ms_p99"] if _is_number(r.get("ms_p99")) else None,
                "faults": {k: v for k, v in _scalars(r.get("faults")).items() if v}}

    @property
    def has_header(self) -> bool:
        """A run header was read (drawable or not)."""
        return self._seen["run"]

    def to_dict(self) -> dict[str, Any]:
        """The page data: what ``view.js`` draws (JSON-able)."""
        return {"format": PAGE_FORMAT, "source": self.source, "live": self.live, "arena": self.arena, "run": self.run,
                "episodes": list(self.episodes.values()), "notes": list(self.notes)}


def read_log(path: str | Path, episodes: list[int] | None = None, source: str | None = None) -> PageData:
    """The page data of the log at ``path`` (only ``episodes`` when given).

    Raises :class:`hexplan.errors.InputError` when the file cannot be read, is not UTF-8 text, holds no
    run header, or lacks an episode asked for; every other problem is a note on the page (see the
    module docstring).
    """
    from hexplan.io import read_regular_file

    data = read_regular_file(path, MAX_LOG_BYTES, "the log")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: the log is not UTF-8 text (byte {exc.start})") from None
    page = PageData(source=source if source is not None else Path(path).name)
    lines = text.splitlines()
    wanted = None if episodes is None else set(episodes)
    listed: dict[Any, None] = {}  # the episodes left out, for the error that names them
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError as exc:
            if number == len(lines):
                page.note(f"line {number} is cut short ({exc.msg}): the log ends mid-record (a run still writing, or killed); "
                          "the records before it are shown")
            else:
                page.note(f"line {number}: not a JSON line ({exc.msg}): skipped", "bad-line")
            continue
        except (RecursionError, ValueError):  # nested too deeply; an integer of more than 4300 digits
            page.note(f"line {number}: not a log record: skipped", "bad-line")
            continue
        if wanted is not None and isinstance(record, dict) and record.get("type") in ("step", "end") and record.get("episode") not in wanted:
            listed.setdefault(record.get("episode"), None)
            continue
        page.add(record, f"line {number}")
    if not page.has_header:
        raise InputError(f"{path}: not a `hexplan run --log` file: no run header (a record with \"type\": \"run\")")
    missing = sorted(wanted - set(page.episodes), key=str) if wanted is not None else []
    if missing:
        others = ", ".join(map(str, list(listed)[:20])) or "none"
        raise InputError(f"{path}: no episode {', '.join(map(str, missing))} in the log (its episodes: {others})")
    page.finish()
    return page
