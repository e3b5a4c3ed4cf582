"""Tracking frames judged on sense, not only on their numbers (docs/habitat.md, "Frames").

A frame is *accepted* when it follows the last accepted frame of its agent plausibly: a frame number
a little ahead (at most ``max_fps`` frames per habitat second since the last one arrived, plus a few),
a time stamp that does not run back nor ahead of the time it took to arrive, and a position on the arena (inside a free cell's hexagon) that
the agent could have reached at ``max_speed_mps``. A frame a few numbers behind, or with a time stamp at
most ``slack_s`` behind, is *old* (overtaken on its way, dropped). Anything else is *rejected* and counted: one bad frame never moves the agent's idea of where
it is, and never ends an episode.

Rejected frames are kept as a candidate track. When ``resync_frames`` of them in a row follow each
other plausibly while no frame of the old track comes, the tracker has restarted (numbers going back)
or jumped: the candidate becomes the track (*resynchronised*, counted), and the episode's clock goes
on from where it was. A jump on the tracker's own clock (time stamps going on, as when the prey is put
back at the start) keeps that clock, and the frames it skipped are counted lost. A restart's new time
stamps are shifted so that its first frame came undelayed: an error there can only make a later frame
look early, which lowers the baseline; shifting by the arrivals alone would hand a late last frame's
lateness to every frame after it, for good.

Delay: frame time against arrival time. The tracker's clock and this process's are not the same
clock, so what is measured is how much later than the least delayed frame (the baseline) a frame
arrives; the baseline may rise by ``DRIFT`` seconds per second, the two clocks' drift. A delay that
is already there at the very first frame cannot be seen this way (docs/habitat.md, pre-flight).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

DRIFT = 2e-4  # seconds per second the delay's baseline may rise (two quartz clocks drift far less)
REORDER_FRAMES = 5  # a frame this many numbers behind the last is overtaken, not a restart
JITTER_M = 0.06  # metres a tracked position may wander between two frames beyond the speed bound


@dataclass(frozen=True)
class FrameBounds:
    """What a frame may plausibly do (each a declared parameter of the ``habitat`` transport)."""

    max_speed_mps: float = 2.0
    max_fps: float = 200.0
    resync_frames: int = 3
    slack_s: float = 0.5  # how far a frame's time may run ahead of the time it took to arrive


@dataclass
class Track:
    """One agent's accepted frames: the last one, the episode clock's offset, the delay's baseline."""

    last: dict[str, Any] | None = None
    offset: float = 0.0  # episode clock = time stamp + offset
    baseline: float | None = None  # least (arrival - episode clock) seen, habitat seconds
    baseline_wall: float = 0.0
    candidates: list[dict[str, Any]] = field(default_factory=list)


PREY_KEYS = {"lost": "frames_lost", "rejected": "rejected", "old": "old", "resyncs": "resyncs", "restarts": "tracker_restarts"}
PREDATOR_KEYS = {"lost": "predator_frames_lost", "rejected": "predator_rejected", "old": "old", "resyncs": "predator_resyncs",
                 "restarts": "predator_resyncs"}


class FrameJudge:
    """Judges one agent's frames (:meth:`judge`); ``counts[keys[...]]`` count the frames ``lost`` within a
    track, ``rejected``, ``old``, and the ``resyncs`` and tracker ``restarts`` (:data:`PREY_KEYS`)."""

    def __init__(self, cells: Any, bounds: FrameBounds, scale: float, counts: dict[str, int], keys: dict[str, str] = PREY_KEYS):
        self.cells, self.bounds, self.scale = cells, bounds, float(scale)
        self.counts, self.keys = counts, keys
        self.track = Track()
        # a point farther than this from every free cell's centre is off the arena or inside an occlusion
        self.reach = cells.spacing / math.sqrt(3.0) * 1.05
        self.metres = cells.metres

    def on_arena(self, step: dict[str, Any]) -> bool:
        return self.cells.nearest_distance(step["x"], step["y"]) <= self.reach

    def _follows(self, a: dict[str, Any], b: dict[str, Any]) -> bool:
        """``b`` can be the frame after ``a`` of the same track."""
        bounds = self.bounds
        waited = max(0.0, (b["wall"] - a["wall"]) * self.scale)  # habitat seconds between their arrivals
        ahead = b["frame"] - a["frame"]
        elapsed = b["time_stamp"] - a["time_stamp"]
        if not self._same_clock(a, b):
            return False
        if not 0 < ahead <= bounds.max_fps * max(waited, elapsed) + REORDER_FRAMES:
            return False
        moved = math.hypot(b["x"] - a["x"], b["y"] - a["y"]) * self.metres
        return moved <= bounds.max_speed_mps * max(elapsed, ahead / bounds.max_fps) + JITTER_M

    def _same_clock(self, a: dict[str, Any], b: dict[str, Any]) -> bool:
        """``b``'s time stamp can follow ``a``'s on one tracker clock: not back, and ahead of the time
        between their arrivals by at most slack_s (frames held up on the way, then a burst) plus as much
        as ``a`` itself came late (a late frame, then an on-time one)."""
        waited = max(0.0, (b["wall"] - a["wall"]) * self.scale)
        elapsed = b["time_stamp"] - a["time_stamp"]
        return 0.0 <= elapsed <= waited + a.get("delay", 0.0) + self.bounds.slack_s

    def judge(self, step: dict[str, Any]) -> str:
        """``accept``, ``resync`` (accepted as the start of a new track), ``old`` or ``rejected``.

        An accepted frame gets ``t``, its time on the episode's clock, and ``delay``, its arrival's
        lateness over the baseline (habitat seconds)."""
        track = self.track
        if not self.on_arena(step):
            self.counts[self.keys["rejected"]] += 1
            return "rejected"
        last = track.last
        if last is None:
            self._accept(step)
            return "accept"
        behind = last["frame"] - step["frame"]
        if behind >= 0 and (behind <= REORDER_FRAMES or 0 <= last["time_stamp"] - step["time_stamp"] <= self.bounds.slack_s):
            self.counts[self.keys["old"]] += 1  # overtaken on its way (a relay that reorders), or the same frame twice
            return "old"
        if self._follows(last, step):
            self.counts[self.keys["lost"]] += step["frame"] - last["frame"] - 1
            track.candidates.clear()
            self._accept(step)
            return "accept"
        self.counts[self.keys["rejected"]] += 1
        if track.candidates and not self._follows(track.candidates[-1], step):
            track.candidates.clear()
        track.candidates.append(step)
        if len(track.candidates) < self.bounds.resync_frames:
            return "rejected"
        # a new track: a restarted tracker (numbers back) or a jump the old track cannot explain
        first = track.candidates[0]
        restart = first["frame"] < last["frame"]
        self.counts[self.keys["restarts" if restart else "resyncs"]] += 1
        self.counts[self.keys["rejected"]] -= len(track.candidates)  # they were the track after all
        if not restart and self._same_clock(last, first):
            self.counts[self.keys["lost"]] += first["frame"] - last["frame"] - 1  # the same clock: a jump
        else:
            track.offset = first["wall"] * self.scale - self._baseline(first["wall"]) - first["time_stamp"]
        previous = first
        for later in track.candidates:
            if later is not first:
                self.counts[self.keys["lost"]] += later["frame"] - previous["frame"] - 1
            self._accept(later)
            previous = later
        track.candidates.clear()
        return "resync"

    def _accept(self, step: dict[str, Any]) -> None:
        track = self.track
        step["t"] = step["time_stamp"] + track.offset
        lateness = step["wall"] * self.scale - step["t"]
        track.baseline = lateness if track.baseline is None else min(lateness, self._baseline(step["wall"]))
        track.baseline_wall = step["wall"]
        step["delay"] = max(0.0, lateness - track.baseline)
        track.last = step

    def _baseline(self, wall: float) -> float:
        """The delay's baseline at arrival time ``wall``, risen by the clocks' drift since it was set."""
        track = self.track
        return track.baseline + DRIFT * (wall - track.baseline_wall) * self.scale
