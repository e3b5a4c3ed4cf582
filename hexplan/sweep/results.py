"""The results file: JSON lines appended under an exclusive lock, read back complete and deduplicated."""

from __future__ import annotations

import hashlib
import io
import json
import os
import stat
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from hexplan.errors import HexplanError
from hexplan.sweep.spec import SweepError, UnitKey

FORMAT_VERSION = 1


def record_key(record: dict[str, Any]) -> UnitKey:
    return (record["planner"], str(record["budget"]), record.get("variant", ""), int(record["index"]))



#: Arena keys declared after results files were written, each with the value that plays the game as
#: before it existed. At that value a key is left out of the fingerprint, so a sweep written before the
#: key was declared still resumes (``(path, value)``, the path into :meth:`Arena.to_dict`).
NEUTRAL_KEYS: tuple[tuple[tuple[str, ...], Any], ...] = (
    (("predator", "pursue_after_random_turn"), False),
)


def arena_fingerprint(arena_path: str, overrides: Sequence[tuple[str, str]] = ()) -> str:
    """A hash of the resolved arena (file, ``extends`` and presets applied, then ``overrides``), keys of
    :data:`NEUTRAL_KEYS` at their neutral values left out.

    Loading it also validates the arena and the overrides, so a typo fails before any worker starts.
    """
    return arena_fingerprints(arena_path, overrides)[0]


def arena_fingerprints(arena_path: str, overrides: Sequence[tuple[str, str]] = ()) -> list[str]:
    """:func:`arena_fingerprint`, then the hashes a results file written by an earlier hexplan may hold
    for the same game (every key kept: files written while a neutral key was hashed)."""
    from hexplan.arena.load import load_arena, parse_overrides

    plain = load_arena(arena_path, parse_overrides(f"{k}={v}" for k, v in overrides)).to_dict()
    full = _hash(plain)
    for path, value in NEUTRAL_KEYS:
        *parents, key = path
        holder = plain
        for name in parents:
            holder = holder.get(name, {}) if isinstance(holder, dict) else {}
        if isinstance(holder, dict) and key in holder and holder[key] == value:
            del holder[key]
    canonical = _hash(plain)
    return [canonical] + ([full] if full != canonical else [])


def _hash(plain: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(plain, sort_keys=True, default=list).encode()).hexdigest()[:16]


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


#: The longest line read (an episode record is about 1 KB; a step log is not kept in the results file).
MAX_LINE_BYTES = 16 << 20


def parse_results(data: bytes, where: str) -> Results:
    """The records of a results file's bytes (see :class:`Results`); ``where`` names it in errors.

    A line counts only when it is complete: valid JSON of a known record, an episode line with its
    unit key and outcome. Only the last line may be incomplete (a crash mid-write): it is ignored.
    A complete last line that lacks only its newline still counts.
    """
    return parse_lines(io.BytesIO(data), where)


def parse_lines(stream: BinaryIO, where: str, limit: int = MAX_RESULTS_BYTES) -> Results:
    """:func:`parse_results` of a binary stream read a line at a time: only the records are held, never
    the file's text (a 2 GiB file of anything else costs a line's memory). At most ``limit`` bytes are read."""
    out = Results()
    seen: set = set()
    n = total = 0
    while True:
        raw = stream.readline(MAX_LINE_BYTES + 1)
        if not raw:
            break
        n += 1
        total += len(raw)
        if total > limit:
            raise SweepError(f"{where}: more than the {limit:,} bytes a results file may hold")
        last = not raw.endswith(b"\n")  # no newline after it: the end of the file
        if len(raw) > MAX_LINE_BYTES:
            raise SweepError(f"{where}:{n}: a line longer than {MAX_LINE_BYTES:,} bytes; is this a sweep results file?")
        try:
            line = raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            if not last:
                raise SweepError(f"{where}:{n}: not UTF-8 text (byte {exc.start} of the line); is this a sweep results file?") from None
            out.torn = True  # a crash can cut a multi-byte character in the last line only: that line is torn
            break
        if not line.strip():
            continue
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


def _open_regular(path: Path) -> BinaryIO:
    """``path`` opened for reading, checked on its descriptor: a regular file of at most :data:`MAX_RESULTS_BYTES`."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise SweepError(f"{path}: cannot read results file: {exc.strerror or exc}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise SweepError(f"{path}: results file is not a regular file")
        if info.st_size > MAX_RESULTS_BYTES:
            raise SweepError(f"{path}: results file is {info.st_size:,} bytes, more than the {MAX_RESULTS_BYTES:,} allowed")
    except BaseException:
        os.close(fd)
        raise
    return os.fdopen(fd, "rb", buffering=1 << 20)


def iter_lines(path: str | Path) -> Iterator[bytes]:
    """The lines of a results file of any record kind (a sweep's, ``bench arenas``'), read as a stream from
    a checked regular file; a ``.gz`` archive unpacked as it is read."""
    path = Path(path)
    with _open_regular(path) as f:
        try:
            if path.suffix != ".gz":
                yield from f
            else:
                import gzip

                with gzip.GzipFile(fileobj=f) as archive:
                    yield from archive
        except (OSError, EOFError) as exc:  # a damaged archive, a read error
            raise SweepError(f"cannot read results file {path}: {getattr(exc, 'strerror', None) or exc}") from None


def read_results(path: str | Path) -> tuple[dict[str, Any] | None, list[dict[str, Any]], list[dict[str, Any]]]:
    """``(header, runs, episodes)`` of a results file: complete records only, one per unit key.

    A torn last line is ignored; an episode whose unit key came before is left out (see
    :func:`parse_results`). Several files (e.g. from different machines) can be summarised together
    by concatenating the episodes of each. The file is read a line at a time (:func:`parse_lines`);
    a ``.gz`` archive is unpacked as it is read, to at most :data:`MAX_RESULTS_BYTES`.
    """
    path = Path(path)
    with _open_regular(path) as f:
        try:
            if path.suffix != ".gz":
                got = parse_lines(f, str(path))
            else:
                import gzip

                with gzip.GzipFile(fileobj=f) as archive:
                    got = parse_lines(archive, str(path))
        except (OSError, EOFError) as exc:  # a damaged archive, a read error
            raise SweepError(f"cannot read results file {path}: {getattr(exc, 'strerror', None) or exc}") from None
    return got.header, got.runs, got.episodes


#: Folders whose "regular files" are the kernel's (process memory, settings): never a results file.
_NOT_FILES = (Path("/proc"), Path("/sys"), Path("/dev"))


class ResultsWriteError(HexplanError):
    """Appending to the results file failed (exit status 1: the machine's failure; what was written stays)."""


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
        if any(self.path.resolve().is_relative_to(p) for p in _NOT_FILES):
            raise SweepError(f"{self.path}: a results file must be a file on disk, not an entry of /{self.path.resolve().parts[1]}")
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
        """The file's records (:func:`parse_lines`), read under the lock a line at a time; :meth:`mend` then
        fixes its end."""
        size = os.fstat(self._fd).st_size
        if size > MAX_RESULTS_BYTES:
            raise SweepError(f"{self.path}: results file is {size:,} bytes, more than the {MAX_RESULTS_BYTES:,} allowed")
        try:
            with os.fdopen(os.dup(self._fd), "rb", buffering=1 << 20) as f:
                f.seek(0)
                got = parse_lines(f, str(self.path))
                # where the last line starts when it lacks its newline (mend cuts or ends it)
                self._tail = None
                if size:
                    f.seek(size - 1)
                    if f.read(1) != b"\n":
                        start = max(0, size - MAX_LINE_BYTES - 1)
                        f.seek(start)
                        self._tail = start + f.read(size - start).rfind(b"\n") + 1
        except OSError as exc:
            raise SweepError(f"cannot read results file {self.path}: {exc.strerror or exc}") from None
        return got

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
        try:
            while view:
                view = view[os.write(self._fd, view):]
            os.fsync(self._fd)
        except OSError as exc:  # a full disk, or a file that takes no writes (/proc/self/mem)
            raise ResultsWriteError(f"cannot write results file {self.path}: {exc.strerror or exc}") from None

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
