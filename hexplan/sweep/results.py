"""The results file: JSON lines appended under an exclusive lock, read back complete and deduplicated."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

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


def read_results(path: str | Path) -> tuple[dict[str, Any] | None, list[dict[str, Any]], list[dict[str, Any]]]:
    """``(header, runs, episodes)`` of a results file; a torn last line is ignored.

    Several files (e.g. from different machines) can be summarised together by concatenating the
    episodes of each.
    """
    header: dict[str, Any] | None = None
    runs: list[dict[str, Any]] = []
    episodes: list[dict[str, Any]] = []
    path = Path(path)
    try:
        if path.suffix == ".gz":  # an archived results file (docs/results keeps one)
            import gzip

            lines = gzip.decompress(path.read_bytes()).decode().split("\n")
        else:
            lines = path.read_text().split("\n")
    except (OSError, EOFError, UnicodeDecodeError) as exc:
        raise SweepError(f"cannot read results file {path}: {getattr(exc, 'strerror', None) or exc}") from None
    torn_tail = lines and lines[-1] != ""
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            if torn_tail and n == len(lines):
                break  # written half way when the process died
            raise SweepError(f"{path}:{n}: not a JSON line of a sweep results file") from None
        kind = rec.get("record") if isinstance(rec, dict) else None
        if kind == "sweep" and header is None:
            header = rec
        elif kind == "run":
            runs.append(rec)
        elif kind == "episode":
            episodes.append(rec)
        else:
            raise SweepError(f"{path}:{n}: unexpected line (record {kind!r}); is this a sweep results file?")
    if (runs or episodes) and header is None:
        raise SweepError(f"{path}: no sweep header line")
    return header, runs, episodes


class ResultsWriter:
    """Appends JSON lines to a results file, each batch flushed and fsynced before returning."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._cut_torn_tail()
        self._file = open(self.path, "a", encoding="utf-8")

    def _cut_torn_tail(self) -> None:
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            with open(self.path, "r+b") as f:
                f.truncate(data.rfind(b"\n") + 1)

    def write(self, records: Iterable[dict[str, Any]]) -> None:
        text = "".join(json.dumps(r, separators=(",", ":")) + "\n" for r in records)
        self._file.write(text)
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> ResultsWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def iter_records(paths: Iterable[str | Path]) -> Iterator[dict[str, Any]]:
    """Episode records of several results files (their points merge in a summary)."""
    for p in paths:
        yield from read_results(p)[2]
