"""numba's on-disk cache, made safe to find broken or shared: a bad entry is moved aside and recompiled.

numba keeps compiled kernels (``cache=True``) as an index (``.nbi``) and data files (``.nbc``), both
pickles, in the source's ``__pycache__`` when it can write there, else in a user-wide folder. Left
alone, a truncated or flipped file raises from inside numba on every later run until it is deleted by
hand, and a folder others may write (an in-tree ``__pycache__`` at mode 0777) lets them run code as
the user. :func:`install` wraps numba's cache so that

- a folder it would read that belongs to another user or that group or others may write is refused
  with :class:`~hexplan.kernels.CacheError` (exit status 2), as the kernel cache is;
- an index or data file that fails to load is moved aside (``<name>.bad``) with one warning, and the
  kernel compiled again (and cached afresh).

It is called before any cached kernel loads (:mod:`hexplan.world` and :mod:`hexplan.kernels` call it on
import); calling it again does nothing.
"""

from __future__ import annotations

import os
import stat
import warnings
from pathlib import Path

from hexplan.errors import HexplanWarning

_installed = False
_checked: dict[str, str | None] = {}


def install() -> None:
    """Wrap numba's cache (see the module's docstring); idempotent."""
    global _installed
    if _installed:
        return
    from numba.core import caching

    load_index = caching.IndexDataCacheFile._load_index
    load_data = caching.IndexDataCacheFile._load_data
    load_overload = caching.Cache.load_overload
    save_overload = caching.Cache.save_overload

    def _load_index(self):
        try:
            return load_index(self)
        except OSError:
            raise
        except Exception as exc:  # a truncated or altered pickle: anything may come out of it
            set_aside(Path(self._index_path), exc)
            return {}

    def _load_data(self, name):
        try:
            return load_data(self, name)
        except OSError:
            raise
        except Exception as exc:
            set_aside(Path(self._data_path(name)), exc)
            raise OSError(f"numba cache entry {name} unreadable") from None  # numba's load returns None: a miss

    def _load_overload(self, sig, target_context):
        check_private(self._cache_path)
        try:
            return load_overload(self, sig, target_context)
        except Exception as exc:  # data that unpickled but cannot be rebuilt into a kernel
            if isinstance(exc, HexplanError):
                raise
            warnings.warn(f"numba's cache entry for {self._name} could not be used ({type(exc).__name__}); "
                          "compiling it again", HexplanWarning, stacklevel=2)
            return None

    def _save_overload(self, sig, data):
        check_private(self._cache_path)
        return save_overload(self, sig, data)

    from hexplan.errors import HexplanError

    caching.IndexDataCacheFile._load_index = _load_index
    caching.IndexDataCacheFile._load_data = _load_data
    caching.Cache.load_overload = _load_overload
    caching.Cache.save_overload = _save_overload
    _installed = True


def set_aside(path: Path, exc: BaseException) -> None:
    """Move a numba cache file that failed to load aside (:func:`hexplan.io.set_aside`), with one warning."""
    from hexplan.io import set_aside as move

    warnings.warn(f"numba cache file {path} could not be read ({type(exc).__name__}): {move(path)}; the kernel is compiled again",
                  HexplanWarning, stacklevel=3)


def check_private(folder: str) -> None:
    """Refuse (:class:`~hexplan.kernels.CacheError`) a numba cache folder that is not this user's alone.

    The folder must be owned by this user, and neither it nor its parent (the source folder above an
    in-tree ``__pycache__``; a sticky parent such as /tmp excepted) writable by group or others. A folder
    not made yet is fine: numba makes it with the user's umask. Checked once per folder and process.
    """
    if os.name != "posix":
        return
    if folder not in _checked:
        _checked[folder] = _problem(Path(folder))
    problem = _checked[folder]
    if problem is not None:
        from hexplan.kernels import CacheError

        raise CacheError(
            f"numba cache folder {problem}: numba unpickles the files it keeps there, so whoever can write it can "
            f"run code as you. Make it private (chmod go-w, owned by you), or point NUMBA_CACHE_DIR at a private "
            f"folder (docs/sweeps.md).")


def _problem(folder: Path) -> str | None:
    """What makes ``folder`` unsafe: another user's, or writable by others (itself, or its parent unless sticky)."""
    try:
        info = os.stat(folder)
    except OSError:
        return None  # not made yet: numba makes it at its first save, with the user's umask
    if info.st_uid != os.geteuid():
        return f"{folder} is owned by user id {info.st_uid}, not by you ({os.geteuid()})"
    for path, mode in ((folder, info.st_mode), (folder.parent, _mode(folder.parent))):
        if mode & (stat.S_IWGRP | stat.S_IWOTH) and not (path != folder and mode & stat.S_ISVTX):
            return f"{path} is writable by group or others (mode {stat.S_IMODE(mode):04o})"
    return None


def _mode(path: Path) -> int:
    try:
        return os.stat(path).st_mode
    except OSError:
        return 0
