"""Kernels that call another plugin's kernels, compiled once and cached on disk: :func:`bind`.

A planner's search loop or a filter's batch loop calls the predator's kernels
(:class:`hexplan.PredatorModel`), which it only learns at run time. Passing them to a jitted function
as arguments works but cannot be cached: numba types a dispatcher argument by the dispatcher object of
one process, so the disk cache never hits in another process (and its index breaks once an entry's
dispatcher is gone: ``ReferenceError: underlying object has vanished``). A function that calls a
*global* dispatcher caches like any other. :func:`bind` turns the first form into the second.

A *kernel template* is a module whose jitted functions call the kernels they need through global
names that the module declares with :func:`slot`::

    import numba
    from hexplan.kernels import slot

    predator_step = slot("PredatorModel.step")
    predator_moves = slot("PredatorModel.moves")

    @numba.njit(cache=True)
    def turn(w, params, state, prey, rng):
        for _ in range(predator_moves(params, rng)):
            predator_step(w, params, state, prey, rng)

``bind(template, predator_step=model.step, predator_moves=model.moves)`` writes a copy of the
template's source into the kernel cache folder (:func:`cache_dir`), followed by lines that import each
kernel from the module that defines it, and imports that copy: its functions are compiled with
``cache=True``, so a second process loads their machine code from disk. The copy is named by a digest
of the template's source, the sources of the kernels' modules and of the modules the template imports,
and the numba and numpy versions: editing any of them makes a new copy (old ones are never read
again; the folder may be deleted at any time). Modules further away are not hashed: an edit to what a
predator's kernels call in turn goes unseen, as it does for numba's own cache of those kernels (delete
the folder then). Copies are written atomically and only when absent, so concurrent processes (sweep
workers) share them.

A bound module's functions are kernels like any other and may be bound into a further template
(a planner's search into the simulated turn that calls the predator). A kernel that is not a
module-level function importable by its module and qualified name (defined in a test, in a closure or
in ``__main__``), or ``HEXPLAN_KERNELS=off``, or a cache folder that cannot be written, gives a module
compiled in memory from the same source instead: the same code, compiled once per process.

The cache folder is private to its user (:func:`private_folder`): numba unpickles the index files it
keeps there, and the bound copies are imported, so whoever can write the folder can run code in every
process that binds a kernel. It is created with mode 0700, and a folder (or the cache root above it)
that belongs to another user or that group or others may write is refused with :class:`CacheError`
(exit status 2) rather than used.
"""

from __future__ import annotations

import ast
import hashlib
import importlib
import importlib.util
import os
import stat
import sys
import threading
import types
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numba
import numpy as np

from hexplan._numba_cache import install as _guard_numba_cache
from hexplan.errors import InputError

_guard_numba_cache()  # before any cached kernel loads (a broken or shared numba cache never crashes a run)

#: Bumped when the generated files' layout changes, so that older copies are never imported.
FORMAT = 1

# modules whose source is not hashed into a digest: their versions are, or they cannot change a kernel
_UNHASHED = frozenset({"numba", "numpy", "llvmlite", "hexplan.kernels"}) | frozenset(sys.stdlib_module_names)


@dataclass(frozen=True)
class Binding:
    """How a bound module was made: its template, kernels, and the file it was loaded from.

    ``path`` is None when the module was compiled in memory, and ``reason`` then says why.
    """

    template: str
    kernels: dict[str, str]
    path: Path | None
    reason: str | None = None
    digest: str = field(default="", compare=False)


_lock = threading.RLock()
# (template name, (slot, id(kernel)) ...) -> (module, kernels): the kernels keep their ids unique
_bound: dict[tuple, tuple[types.ModuleType, tuple[Any, ...]]] = {}
_memory_count = 0


def cache_dir() -> Path | None:
    """Where bound copies live: ``$HEXPLAN_KERNELS``, else ``~/.cache/hexplan/kernels``; None when
    ``HEXPLAN_KERNELS=off``.

    Compiled code is the user's, not a run's: ``HEXPLAN_CACHE`` (where worlds go) does not move it, so
    that a process pointed at a fresh world cache still loads every kernel compiled before.
    """
    env = os.environ.get("HEXPLAN_KERNELS")
    if env == "off":
        return None
    return Path(env) if env else Path.home() / ".cache" / "hexplan" / "kernels"


def kernels_root() -> Path | None:
    """The folder the kernel cache's privacy is checked from (:func:`private_folder`): ``$HEXPLAN_KERNELS``
    itself, else ``~/.cache/hexplan``; None when ``HEXPLAN_KERNELS=off``."""
    env = os.environ.get("HEXPLAN_KERNELS")
    if env == "off":
        return None
    return Path(env) if env else Path.home() / ".cache" / "hexplan"


def cache_root() -> Path | None:
    """The folder the world cache lives under: ``$HEXPLAN_CACHE``, else ``~/.cache/hexplan``."""
    env = os.environ.get("HEXPLAN_CACHE")
    if env == "off":
        return None
    return Path(env) if env else Path.home() / ".cache" / "hexplan"


class CacheError(InputError):
    """A kernel cache folder that others could write (exit status 2): using it would run their code."""


#: What :func:`private_folder` says of the kernel cache when it refuses one.
KERNEL_CACHE_RISK = ("kernel cache folder", "numba unpickles the index files it keeps there, so whoever can write it can run code as you",
                     "point HEXPLAN_KERNELS at one, or set HEXPLAN_KERNELS=off to compile in memory")


def private_folder(folder: Path, root: Path | None = None, risk: tuple[str, str, str] = KERNEL_CACHE_RISK) -> None:
    """Create ``folder`` (and its missing parents below ``root``) with mode 0700, and check it is private.

    ``folder``, ``root`` and every folder between them must be owned by this user and writable by
    nobody else; otherwise :class:`CacheError`, naming the folder as ``risk[0]``, why that matters
    (``risk[1]``) and what else to do (``risk[2]``). ``OSError`` when the folder cannot be made at all.
    """
    folder = Path(folder).absolute()
    root = Path(root).absolute() if root is not None else folder
    chain = [folder] + [p for p in folder.parents if root == p or root in p.parents]
    chain[-1].parent.mkdir(parents=True, exist_ok=True)  # above the root (~/.cache): not ours to judge
    for path in reversed(chain):
        try:
            os.mkdir(path, 0o700)
        except FileExistsError:
            pass
    if os.name != "posix":
        return
    uid = os.geteuid()
    for path in reversed(chain):
        info = os.stat(path)
        if not stat.S_ISDIR(info.st_mode):
            raise NotADirectoryError(f"{path} is not a folder")
        problem = None
        if info.st_uid != uid:
            problem = f"is owned by user id {info.st_uid}, not by you ({uid})"
        elif info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
            problem = f"is writable by {'group and others' if info.st_mode & stat.S_IWGRP and info.st_mode & stat.S_IWOTH else 'group' if info.st_mode & stat.S_IWGRP else 'others'} (mode {stat.S_IMODE(info.st_mode):04o})"
        if problem is not None:
            what, why, fix = risk
            raise CacheError(f"{what} {path} {problem}: {why}. Use a private folder (chmod 700 {path}, owned by you), "
                             f"{fix} (docs/sweeps.md).")


class Slot:
    """A template's placeholder for a kernel that :func:`bind` supplies (see :func:`slot`)."""

    def __init__(self, doc: str = ""):
        self.doc = doc

    def __repr__(self) -> str:
        return f"<kernel slot{': ' + self.doc if self.doc else ''}; bind the template with hexplan.kernels.bind>"


def slot(doc: str = "") -> Any:
    """A kernel slot of a template: ``predator_step = slot("PredatorModel.step")``.

    The template's functions call the name as a kernel; :func:`bind` replaces it. Compiling a function
    of the template itself, unbound, fails in numba's typing of the global.
    """
    return Slot(doc)


def slots(template: types.ModuleType) -> tuple[str, ...]:
    """The kernel names ``template`` declares with :func:`slot`, in their order."""
    return tuple(n for n, v in vars(template).items() if isinstance(v, Slot))


def bind(template: types.ModuleType, /, **kernels: Any) -> types.ModuleType:
    """``template`` with its kernel slots bound to ``kernels``, cached on disk where possible.

    Parameters
    ----------
    template : module
        A kernel template (see the module docstring): a module whose functions call kernels through
        names it declares with :func:`slot`.
    **kernels
        One kernel per slot, by the slot's name: numba dispatchers (``@numba.njit``), including the
        functions of another bound module.

    Returns
    -------
    module
        A new module with the template's functions, calling ``kernels``. The same template and kernels
        give the same module for the life of the process; its ``__hexplan_binding__`` is a
        :class:`Binding` saying whether it was loaded from the disk cache.

    Raises
    ------
    TypeError
        When ``kernels`` does not name every slot exactly.
    """
    wanted = slots(template)
    missing = sorted(set(wanted) - set(kernels))
    unknown = sorted(set(kernels) - set(wanted))
    if missing or unknown:
        parts = ([f"missing {', '.join(missing)}"] if missing else []) + ([f"unknown {', '.join(unknown)}"] if unknown else [])
        raise TypeError(f"bind({template.__name__}): {'; '.join(parts)} (its slots: {', '.join(wanted) or 'none'})")
    key = (template.__name__, tuple(sorted((name, id(k)) for name, k in kernels.items())))
    with _lock:
        hit = _bound.get(key)
        if hit is not None:
            return hit[0]
        module = _bind(template, kernels)
        _bound[key] = (module, tuple(kernels.values()))
        return module


# -- internals -------------------------------------------------------------------------------------------

def _bind(template: types.ModuleType, kernels: dict[str, Any]) -> types.ModuleType:
    source = _source(template)
    names = {name: _where(k) for name, k in kernels.items()}
    folder = cache_dir()
    folder = folder.absolute() if folder is not None else None  # other bound files name it: no cwd in it
    reason = None
    if folder is None:
        reason = "HEXPLAN_KERNELS=off"
    else:
        lost = sorted(name for name, (_, _, ok) in names.items() if not ok)
        if lost:
            reason = f"not importable by module and name: {', '.join(lost)}"
    if reason is None:
        digest = _digest(template, source, names)
        stem = f"{template.__name__.replace('.', '_')}__{digest}"
        path = folder / f"{stem}.py"
        text = source.rstrip("\n") + "\n" + _header(template, names)
        try:
            # numba keeps its index next to the copy: both must be ours alone (CacheError goes through)
            private_folder(folder / "__pycache__", kernels_root())
            _write_once(path, text)
            return _import(f"{template.__name__}__bound_{digest}", path, template, names, digest)
        except (OSError, ImportError) as exc:
            reason = f"cache folder unusable: {exc}"
    return _in_memory(template, source, kernels, names, reason)


def _source(template: types.ModuleType) -> str:
    path = getattr(template, "__file__", None)
    if not path or not path.endswith(".py"):
        raise TypeError(f"bind({template.__name__}): a template must be a module with a .py source file")
    return Path(path).read_text(encoding="utf-8")


def _where(kernel: Any) -> tuple[str, str, bool]:
    """``(module, qualified name, importable)`` of a kernel: importable when the name leads back to it."""
    func = getattr(kernel, "py_func", kernel)
    module = getattr(func, "__module__", None) or ""
    qualname = getattr(func, "__qualname__", None) or ""
    if not module or not qualname or module == "__main__" or "<" in qualname:
        return module, qualname, False
    mod = sys.modules.get(module)
    if mod is None:
        return module, qualname, False
    binding = getattr(mod, "__hexplan_binding__", None)
    if binding is not None and binding.path is None:
        return module, qualname, False  # bound in memory: no file another process could import
    obj: Any = mod
    for part in qualname.split("."):
        obj = getattr(obj, part, None)
    return module, qualname, obj is kernel and getattr(mod, "__file__", None) is not None


def _imports(template: types.ModuleType, source: str) -> list[str]:
    """The modules ``template``'s own import statements name (constants and kernels come from them)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = importlib.util.resolve_name("." * node.level + (node.module or ""), template.__package__) if node.level else node.module
            if base:
                found.append(base)
                for a in node.names:
                    if f"{base}.{a.name}" in sys.modules:
                        found.append(f"{base}.{a.name}")
                    else:  # a kernel re-exported by ``base`` (hexplan.rules.captured): hash where it is defined
                        home = _home(sys.modules.get(base), a.name)
                        if home and home != base:
                            found.append(home)
    return found


def _home(module: types.ModuleType | None, name: str) -> str | None:
    """The module that defines the kernel ``name`` of ``module`` (None for constants and non-kernels)."""
    if module is None:
        return None
    try:
        obj = getattr(module, name)
    except AttributeError:
        return None
    func = getattr(obj, "py_func", None)
    return getattr(func, "__module__", None) if func is not None else None


def _digest(template: types.ModuleType, source: str, names: dict[str, tuple[str, str, bool]]) -> str:
    h = hashlib.sha256(f"hexplan.kernels {FORMAT} numba {numba.__version__} numpy {np.__version__}\n".encode())
    h.update(source.encode())
    for name in sorted(names):
        module, qualname, _ = names[name]
        h.update(f"\n{name}={module}:{qualname}\n".encode())
    modules = {module for module, _, _ in names.values()} | set(_imports(template, source))
    for module in sorted(modules):
        if module.split(".")[0] in _UNHASHED or module in _UNHASHED:
            continue
        file = getattr(sys.modules.get(module), "__file__", None)
        if file and file.endswith(".py"):
            h.update(f"\n-- {module}\n".encode())
            h.update(Path(file).read_bytes())
    return h.hexdigest()[:20]


def _header(template: types.ModuleType, names: dict[str, tuple[str, str, bool]]) -> str:
    lines = [
        "",
        "",
        f"# -- bound by hexplan.kernels.bind from template {template.__name__}: generated, do not edit --------------",
        "from hexplan.kernels import _resolve as _hexplan_resolve  # noqa: E402",
    ]
    for name in sorted(names):
        module, qualname, _ = names[name]
        binding = getattr(sys.modules[module], "__hexplan_binding__", None)
        where = f", {str(binding.path)!r}" if binding is not None else ""
        lines.append(f"{name} = _hexplan_resolve({module!r}, {qualname!r}{where})")
    return "\n".join(lines) + "\n"


def _resolve(module: str, qualname: str, path: str | None = None) -> Any:
    """The object ``qualname`` of ``module``; a bound module is imported from its file ``path`` if needed."""
    mod = sys.modules.get(module)
    if mod is None:
        if path is None:
            mod = importlib.import_module(module)
        else:
            mod = _load(module, Path(path))
    obj: Any = mod
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def _write_once(path: Path, text: str) -> None:
    """Write ``path`` atomically unless it already holds ``text`` (its timestamp keys numba's cache)."""
    from hexplan.errors import InputError
    from hexplan.io import read_regular_file

    try:
        if read_regular_file(path, len(text.encode("utf-8")), "bound kernel module").decode("utf-8") == text:
            return
    except (InputError, UnicodeDecodeError):  # absent, another size, not a regular file: (re)write it
        pass
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.{threading.get_ident()}.tmp")
    tmp.write_text(text, encoding="utf-8")
    try:
        os.link(tmp, path)  # create-if-absent: a copy another process just wrote is left alone
    except FileExistsError:
        try:
            same = read_regular_file(path, len(text.encode("utf-8")), "bound kernel module").decode("utf-8") == text
        except (InputError, UnicodeDecodeError):
            same = False
        if not same:  # a damaged or foreign file: replace it
            os.replace(tmp, path)
    except OSError:  # no hard links here
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _load(name: str, path: Path) -> types.ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return module


def _import(name: str, path: Path, template: types.ModuleType, names: dict, digest: str) -> types.ModuleType:
    module = sys.modules.get(name) or _load(name, path)
    module.__hexplan_binding__ = Binding(template.__name__, {n: f"{m}:{q}" for n, (m, q, _) in names.items()}, path, None, digest)
    return module


def _in_memory(template: types.ModuleType, source: str, kernels: dict[str, Any], names: dict, reason: str) -> types.ModuleType:
    """The template compiled in this process only: no file written, numba's disk cache off."""
    from numba.core.caching import NullCache
    from numba.core.dispatcher import Dispatcher

    global _memory_count
    _memory_count += 1
    name = f"{template.__name__}__memory_{_memory_count}"
    module = types.ModuleType(name, template.__doc__)
    module.__file__ = template.__file__  # tracebacks and numba's cache locator point at the template
    module.__package__ = template.__package__
    sys.modules[name] = module
    exec(compile(source, template.__file__, "exec"), module.__dict__)
    module.__dict__.update(kernels)
    for value in list(module.__dict__.values()):
        # ``cache=True`` in the template would key these by the template's file, whatever the kernels
        if isinstance(value, Dispatcher) and value.py_func.__globals__ is module.__dict__:
            value._cache = NullCache()
    module.__hexplan_binding__ = Binding(template.__name__, {n: f"{m}:{q}" for n, (m, q, _) in names.items()}, None, reason)
    return module
