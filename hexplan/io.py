"""Bounded reads of regular files: nothing hexplan reads can be a device, a FIFO or unbounded.

And writes that cannot hang: :func:`open_for_writing`.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import IO

from hexplan.errors import InputError


def read_regular_file(path: str | Path, max_bytes: int, what: str = "file") -> bytes:
    """The bytes of ``path``, which must be a regular file of at most ``max_bytes``; else :class:`InputError`.

    Opened without blocking (a FIFO cannot hang the caller) and checked on the open descriptor, so
    a file swapped for a device between a check and the read is still refused.
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise InputError(f"{path}: {what} is not a regular file")
        if info.st_size > max_bytes:
            raise InputError(f"{path}: {what} is {info.st_size:,} bytes, more than the {max_bytes:,} allowed")
        chunks, size = [], 0
        while True:
            chunk = os.read(fd, min(1 << 20, max_bytes + 1 - size))
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
            if size > max_bytes:  # grew while being read
                raise InputError(f"{path}: {what} is more than the {max_bytes:,} bytes allowed")
        return b"".join(chunks)
    except OSError as exc:
        raise InputError(f"{path}: cannot read {what}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


def open_for_writing(path: str | Path) -> IO[str]:
    """``open(path, "w", encoding="utf-8")`` that cannot hang: a FIFO without a reader is an ``OSError``
    (ENXIO) instead of a wait forever. Devices such as ``/dev/null`` still work."""
    import fcntl

    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0), 0o666)
    try:
        fcntl.fcntl(fd, fcntl.F_SETFL, fcntl.fcntl(fd, fcntl.F_GETFL) & ~os.O_NONBLOCK)
        return os.fdopen(fd, "w", encoding="utf-8")
    except BaseException:
        os.close(fd)
        raise


def set_aside(path: Path) -> str:
    """Move a cache file that failed to load to ``<name>.bad`` (deleted if that fails); what was done, for a warning.

    The next run then builds afresh instead of failing on the same file, and the bad copy stays to look at.
    """
    target = path.with_name(path.name + ".bad")
    try:
        os.replace(path, target)
        return f"moved to {target}"
    except OSError:
        try:
            path.unlink()
            return "deleted"
        except OSError:
            return "left in place (it can be neither moved nor deleted)"
