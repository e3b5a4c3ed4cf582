"""The results file: JSON lines appended under an exclusive lock, read back complete and deduplicated."""

from __future__ import annotations

import hashlib
import json
import os
import stat
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hexplan.errors import HexplanError
from hexplan.sweep.spec import SweepError, UnitKey

FORMAT_VERSION = 1


def record_key(record: dict[str, Any]) -> UnitKey:
    return (record["planner"], str(record["budget"]), record.get("variant", ""), int(record["index"]))



def arena_fingerprint(arena_path: str, overrides: Sequence[tuple[str, str]] = ()) -> str:
    """A hash of the resolved arena (file, ``extends`` and presets applied, then ``overrides``).

    Loading it also validates the arena and the overrides, so a typo fails before any worker starts.
    """
    from hexplan.arena.load import load_arena, parse_overrides

    arena = load_arena(arena_path, parse_overrides(f"{k}={v}" for k, v in overrides))
    blob = json.dumps(arena.to_dict(), sort_keys=True, default=list).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


#: The largest results file read (and, for ``.gz`` archives, the most it may unpack to).
MAX_RESULTS_BYTES = 2 << 30


@dataclass
class Results:
    """What a results file holds: its header, run lines and episode records (one per unit key).

    ``duplicates``: episode lines whose unit key came earlier in the file (the first one counts);
    ``torn``: whether the last line was cut off mid-write (and is ignored).
    """

    header: dict[str, Any] | None = None
    runs: list[dict[str, Any]] = field(default_factory=list)
    episodes: list[dict[str, Any]] = field(default_factory=list)
    duplicates: int = 0
    torn: bool = False


def _complete_episode(rec: dict[str, Any]) -> bool:
    try:
        key = record_key(rec)
    except (KeyError, TypeError, ValueError):
        return False
    return all(type(k) is str for k in key[:3]) and "outcome" in rec


def parse_results(data: bytes, where: str) -> Results:
    """The records of a results file's bytes (see :class:`Results`); ``where`` names it in errors.

    A line counts only when it is complete: valid JSON of a known record, an episode line with its
    unit key and outcome. Only the last line may be incomplete (a crash mid-write): it is ignored.
    A complete last line that lacks only its newline still counts.
    """
    out = Results()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        if data.find(b"\n", exc.start) != -1:
            raise SweepError(f"{where}: not UTF-8 text (byte {exc.start}); is this a sweep results file?") from None
        # a crash can cut a multi-byte character in the last line only: that line is torn
        text, out.torn = data[: data.rfind(b"\n", 0, exc.start) + 1].decode("utf-8"), True
    lines = text.split("\n")
    seen: set = set()
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        last = n == len(lines)  # no newline after it
        try:
            rec = json.loads(line)
        except (json.JSONDecodeError, RecursionError):
            rec = None
        kind = rec.get("record") if isinstance(rec, dict) else None
        complete = kind in ("sweep", "run") or (kind == "episode" and _complete_episode(rec))
        if not complete:
            if last:
                out.torn = True  # written half way when the process died
                break
            if rec is None:
                raise SweepError(f"{where}:{n}: not a JSON line of a sweep results file")
            if kind == "episode":
                raise SweepError(f"{where}:{n}: an episode record without its unit key or outcome")
            raise SweepError(f"{where}:{n}: unexpected line (record {kind!r}); is this a sweep results file?")
        if kind == "sweep":
            if out.header is None:
                out.header = rec
        elif kind == "run":
            out.runs.append(rec)
        else:
            key = record_key(rec)
            if key in seen:
                out.duplicates += 1
                continue
            seen.add(key)
            out.episodes.append(rec)
    if (out.runs or out.episodes) and out.header is None:
        raise SweepError(f"{where}: no sweep header line")
    return out


def read_results_bytes(path: Path) -> bytes:
    """The bytes of a results file, bounded and checked; a ``.gz`` archive unpacked (bounded too)."""
    from hexplan.io import read_regular_file

    try:
        data = read_regular_file(path, MAX_RESULTS_BYTES, "results file")
    except HexplanError as exc:
        raise SweepError(str(exc)) from None
    if path.suffix != ".gz":
        return data
    import gzip
    import io

    try:
        with gzip.GzipFile(fileobj=io.BytesIO(data)) as archive:
            unpacked = archive.read(MAX_RESULTS_BYTES + 1)
    except (OSError, EOFError) as exc:
        raise SweepError(f"cannot read results file {path}: {exc}") from None
    if len(unpacked) > MAX_RESULTS_BYTES:
        raise SweepError(f"{path}: unpacks to more than {MAX_RESULTS_BYTES:,} bytes")
    return unpacked


def read_results(path: str | Path) -> tuple[dict[str, Any] | None, list[dict[str, Any]], list[dict[str, Any]]]:
    """``(header, runs, episodes)`` of a results file: complete records only, one per unit key.

    A torn last line is ignored; an episode whose unit key came before is left out (see
    :func:`parse_results`). Several files (e.g. from different machines) can be summarised together
    by concatenating the episodes of each.
    """
    path = Path(path)
    got = parse_results(read_results_bytes(path), str(path))
    return got.header, got.runs, got.episodes


class ResultsLocked(SweepError):
    """Another process holds the results file's lock: a second sweep on one file refuses (exit 2)."""


class ResultsWriter:
    """A results file opened for appending under an exclusive lock, each batch fsynced before returning.

    The lock (``flock``, held until :meth:`close`) makes a second writer of the same file refuse at
    once with :class:`ResultsLocked` rather than wait: a sweep may run for hours, and two sweeps
    appending to one file would both run every unit. :meth:`read` returns what the file holds, read
    under the lock; :meth:`mend` fixes its end before anything is appended.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.exists() and not self.path.is_file():
            raise SweepError(f"{self.path}: a results file must be a regular file")
        flags = os.O_RDWR | os.O_CREAT | os.O_APPEND | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
        try:
            self._fd = os.open(self.path, flags, 0o644)
        except OSError as exc:
            raise SweepError(f"cannot open results file {self.path}: {exc.strerror or exc}") from None
        try:
            if not stat.S_ISREG(os.fstat(self._fd).st_mode):
                raise SweepError(f"{self.path}: a results file must be a regular file")
            self._lock()
        except BaseException:
            os.close(self._fd)
            raise

    def _lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # no flock on this platform: one sweep per file is then up to the user
            return
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ResultsLocked(f"{self.path} is being written by another sweep right now (it holds the file's lock): "
                                "wait for that sweep to finish, or give this one another --out") from None

    def read(self) -> Results:
        """The file's records (:func:`parse_results`), read under the lock; :meth:`mend` then fixes its end."""
        size = os.fstat(self._fd).st_size
        if size > MAX_RESULTS_BYTES:
            raise SweepError(f"{self.path}: results file is {size:,} bytes, more than the {MAX_RESULTS_BYTES:,} allowed")
        data = os.pread(self._fd, size, 0) if size else b""
        self._tail = None if not data or data.endswith(b"\n") else data.rfind(b"\n") + 1
        return parse_results(data, str(self.path))

    def mend(self, got: Results) -> None:
        """Before appending to what :meth:`read` returned: a torn last line is cut off, a complete one
        that lacks only its newline gets it (it stays a record)."""
        if getattr(self, "_tail", None) is None:
            return
        if got.torn:
            os.ftruncate(self._fd, self._tail)
        else:
            os.write(self._fd, b"\n")
        self._tail = None

    def write(self, records: Iterable[dict[str, Any]]) -> None:
        data = "".join(json.dumps(r, separators=(",", ":")) + "\n" for r in records).encode()
        view = memoryview(data)
        while view:
            view = view[os.write(self._fd, view):]
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)  # releases the lock
            self._fd = -1

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def iter_records(paths: Iterable[str | Path]) -> Iterator[dict[str, Any]]:
    """Episode records of several results files (their points merge in a summary)."""
    for p in paths:
        yield from read_results(p)[2]
