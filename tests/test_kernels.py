"""hexplan.kernels.bind: bound templates on disk, loaded from numba's cache by a second process; the
in-memory fallbacks (kernels that are not importable, HEXPLAN_KERNELS=off, an unusable folder); slots."""

from __future__ import annotations

import importlib
import itertools
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import numpy as np
import pytest

from hexplan import kernels
from hexplan.kernels import bind, slots

PREDATOR = '''
import numba

@numba.njit(cache=True)
def double(x):
    return 2 * x

@numba.njit(cache=True)
def triple(x):
    return 3 * x
'''

TEMPLATE = '''
"""A template calling ``f`` on every element."""
import numba
import numpy as np

from hexplan.kernels import slot

OFFSET = 1
f = slot("a kernel of one integer")


@numba.njit(cache=True)
def apply(xs):
    out = np.empty_like(xs)
    for i in range(xs.shape[0]):
        out[i] = f(xs[i]) + OFFSET
    return out
'''

OUTER = '''
import numba

from hexplan.kernels import slot

g = slot()


@numba.njit(cache=True)
def twice(x):
    return g(g(x))
'''

_names = itertools.count()


@pytest.fixture
def modules(tmp_path, monkeypatch):
    """Write ``{role: source}`` as freshly named importable modules; returns ``{role: module}``."""
    folder = tmp_path / "src"
    folder.mkdir()
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setenv("HEXPLAN_KERNELS", str(tmp_path / "cache" / "kernels"))
    made = []

    def make(**sources):
        out = {}
        n = next(_names)
        for role, source in sources.items():
            name = f"kt_{role}_{os.getpid()}_{n}"
            (folder / f"{name}.py").write_text(textwrap.dedent(source))
            made.append(name)
        importlib.invalidate_caches()
        for role in sources:
            out[role] = importlib.import_module(f"kt_{role}_{os.getpid()}_{n}")
        return out

    yield make
    for name in made:
        sys.modules.pop(name, None)


def bound_files(tmp_path: Path) -> list[Path]:
    folder = tmp_path / "cache" / "kernels"
    return sorted(folder.glob("*.py")) if folder.exists() else []


def test_bound_template_is_written_once_and_calls_the_kernels(modules, tmp_path):
    m = modules(pred=PREDATOR, template=TEMPLATE)
    xs = np.arange(5, dtype=np.int64)
    a = bind(m["template"], f=m["pred"].double)
    b = bind(m["template"], f=m["pred"].triple)
    assert list(a.apply(xs)) == [1, 3, 5, 7, 9]
    assert list(b.apply(xs)) == [1, 4, 7, 10, 13]
    assert a.__hexplan_binding__.path is not None and a.__hexplan_binding__.reason is None
    assert bind(m["template"], f=m["pred"].double) is a  # one module per template and kernels
    files = bound_files(tmp_path)
    assert len(files) == 2 and a.__hexplan_binding__.path in files
    text = a.__hexplan_binding__.path.read_text()
    assert text.startswith(Path(m["template"].__file__).read_text().rstrip("\n"))  # line numbers kept
    assert f"f = _hexplan_resolve({m['pred'].__name__!r}, 'double')" in text
    # the template's own module is untouched: its slot is still a slot
    assert isinstance(m["template"].f, kernels.Slot)


def test_a_bound_module_binds_into_another_template(modules, tmp_path):
    m = modules(pred=PREDATOR, template=TEMPLATE, outer=OUTER)
    inner = bind(m["template"], f=m["pred"].double)
    outer = bind(m["outer"], g=inner.apply)
    assert outer.__hexplan_binding__.path is not None
    assert list(outer.twice(np.array([1, 2], dtype=np.int64))) == [7, 11]  # 2 * (2x + 1) + 1
    assert repr(str(inner.__hexplan_binding__.path)) in outer.__hexplan_binding__.path.read_text()


def test_a_second_process_loads_the_machine_code_from_disk(modules, tmp_path):
    m = modules(pred=PREDATOR, template=TEMPLATE, outer=OUTER)
    script = textwrap.dedent(f"""
        import importlib, json, sys
        import numpy as np
        from hexplan.kernels import bind
        pred = importlib.import_module({m['pred'].__name__!r})
        inner = bind(importlib.import_module({m['template'].__name__!r}), f=pred.double)
        outer = bind(importlib.import_module({m['outer'].__name__!r}), g=inner.apply)
        result = outer.twice(np.array([1, 2], dtype=np.int64)).tolist()
        stats = outer.twice.stats
        print(json.dumps({{"result": result, "path": str(outer.__hexplan_binding__.path),
                           "hits": sum(stats.cache_hits.values()), "misses": sum(stats.cache_misses.values())}}))
    """)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(m["pred"].__file__).parent), *sys.path])}
    runs = [json.loads(subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True,
                                      check=True).stdout) for _ in range(2)]
    assert runs[0]["result"] == runs[1]["result"] == [7, 11]
    assert runs[0]["path"] == runs[1]["path"] != "None"
    assert runs[0]["misses"] == 1 and runs[0]["hits"] == 0  # compiled, and saved
    assert runs[1]["misses"] == 0 and runs[1]["hits"] == 1  # loaded: nothing compiled


def test_editing_a_kernels_module_makes_a_new_copy(modules, tmp_path):
    first = modules(pred=PREDATOR, template=TEMPLATE)
    a = bind(first["template"], f=first["pred"].double)
    second = modules(pred=PREDATOR.replace("2 * x", "2 * x + 0"), template=TEMPLATE)
    b = bind(second["template"], f=second["pred"].double)
    # same template text, kernels of the same name: only the kernels' source differs
    assert a.__hexplan_binding__.digest != b.__hexplan_binding__.digest
    assert len(bound_files(tmp_path)) == 2


def test_kernels_that_cannot_be_imported_are_bound_in_memory(modules, tmp_path):
    m = modules(template=TEMPLATE)

    @numba.njit
    def negate(x):
        return -x

    bound = bind(m["template"], f=negate)
    assert list(bound.apply(np.array([1, 2], dtype=np.int64))) == [0, -1]
    binding = bound.__hexplan_binding__
    assert binding.path is None and "not importable" in binding.reason and "f" in binding.reason
    assert bound_files(tmp_path) == []
    # nothing was cached beside the template either: its cache=True is off in memory
    assert bound.apply.stats.cache_path is None
    assert not list(Path(m["template"].__file__).parent.rglob("*.nbi"))
    # a bound-in-memory module's kernels cannot be imported by another process either
    outer = bind(modules(outer=OUTER)["outer"], g=bound.apply)
    assert outer.__hexplan_binding__.path is None


def test_cache_off_and_unusable_folders_compile_in_memory(modules, tmp_path, monkeypatch):
    m = modules(pred=PREDATOR, template=TEMPLATE)
    monkeypatch.setenv("HEXPLAN_KERNELS", "off")
    assert kernels.cache_dir() is None
    off = bind(m["template"], f=m["pred"].double)
    assert off.__hexplan_binding__.path is None and off.__hexplan_binding__.reason == "HEXPLAN_KERNELS=off"
    assert list(off.apply(np.array([3], dtype=np.int64))) == [7]
    blocked = tmp_path / "a-file"
    blocked.write_text("not a folder")
    monkeypatch.setenv("HEXPLAN_KERNELS", str(blocked))
    other = bind(m["template"], f=m["pred"].triple)
    assert other.__hexplan_binding__.path is None and "unusable" in other.__hexplan_binding__.reason
    assert list(other.apply(np.array([3], dtype=np.int64))) == [10]


def test_the_kernel_folder_is_the_users_whatever_hexplan_cache_says(monkeypatch, tmp_path):
    monkeypatch.delenv("HEXPLAN_KERNELS", raising=False)
    default = Path.home() / ".cache" / "hexplan" / "kernels"
    for world_cache in (str(tmp_path / "worlds"), "off", None):
        if world_cache is None:
            monkeypatch.delenv("HEXPLAN_CACHE", raising=False)
        else:
            monkeypatch.setenv("HEXPLAN_CACHE", world_cache)
        assert kernels.cache_dir() == default
        assert kernels.kernels_root() == default.parent
    monkeypatch.setenv("HEXPLAN_KERNELS", str(tmp_path / "k"))
    assert kernels.cache_dir() == kernels.kernels_root() == tmp_path / "k"


def test_slots_must_be_bound_exactly(modules):
    m = modules(pred=PREDATOR, template=TEMPLATE)
    assert slots(m["template"]) == ("f",)
    with pytest.raises(TypeError, match="missing f"):
        bind(m["template"])
    with pytest.raises(TypeError, match="unknown g"):
        bind(m["template"], f=m["pred"].double, g=m["pred"].triple)
    with pytest.raises(numba.TypingError):
        m["template"].apply(np.array([1], dtype=np.int64))  # an unbound template does not compile


def test_the_planners_and_filters_of_the_reactive_predator_are_cached(tmp_path):
    """The built-in templates bind the reactive predator's kernels from disk, not in memory."""
    from hexplan.arena import load_arena
    from hexplan.assemble import make_problem
    from hexplan_plugins.filters._kernels import kernels_for
    from hexplan_plugins.planners import _pomcp_kernels, _tlppo_kernels
    from hexplan_plugins.planners._search import make_game, search_kernels

    path = tmp_path / "arena.yaml"
    path.write_text("name: k\nlayout: {radius: 3}\n")
    problem = make_problem(load_arena(path))
    game = make_game(problem)
    batch = sys.modules[kernels_for(problem.predator).propagate_steps.py_func.__module__]
    for module in (game.turn, search_kernels(_tlppo_kernels, game), search_kernels(_pomcp_kernels, game), batch):
        binding = module.__hexplan_binding__
        assert (binding.path is not None) == (kernels.cache_dir() is not None), binding.reason


def test_a_copy_is_written_once_and_a_damaged_one_replaced(tmp_path):
    path = tmp_path / "k" / "bound.py"
    kernels._write_once(path, "x = 1\n")
    os.utime(path, (1_000_000, 1_000_000))
    kernels._write_once(path, "x = 1\n")  # the same text: untouched, so numba's cache stays valid
    assert path.stat().st_mtime == 1_000_000
    path.write_text("x = ")  # damaged
    kernels._write_once(path, "x = 1\n")
    assert path.read_text() == "x = 1\n"
    assert [p.name for p in path.parent.iterdir()] == ["bound.py"]  # no temporary file left


def test_a_relative_cache_folder_is_named_absolutely(modules, tmp_path, monkeypatch):
    m = modules(pred=PREDATOR, template=TEMPLATE)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HEXPLAN_KERNELS", "relative-cache")
    bound = bind(m["template"], f=m["pred"].double)
    assert bound.__hexplan_binding__.path.is_absolute()
    assert bound.__hexplan_binding__.path.parent == tmp_path / "relative-cache"


def test_the_cache_folder_is_made_private_and_a_shared_one_is_refused(modules, tmp_path, monkeypatch):
    m = modules(pred=PREDATOR, template=TEMPLATE)
    root = tmp_path / "fresh-cache"
    monkeypatch.setenv("HEXPLAN_KERNELS", str(root / "kernels"))
    bound = bind(m["template"], f=m["pred"].double)
    assert bound.__hexplan_binding__.path is not None
    for folder in (root / "kernels", root / "kernels" / "__pycache__"):
        assert folder.stat().st_mode & 0o077 == 0, f"{folder} is {folder.stat().st_mode:o}"
    shared = tmp_path / "shared-cache"
    (shared / "kernels").mkdir(parents=True)
    (shared / "kernels" / "__pycache__").mkdir()
    for mode, place in ((0o775, shared / "kernels"), (0o777, shared / "kernels" / "__pycache__")):
        os.chmod(shared / "kernels", 0o700)
        os.chmod(shared / "kernels" / "__pycache__", 0o700)
        os.chmod(place, mode)
        monkeypatch.setenv("HEXPLAN_KERNELS", str(shared / "kernels"))
        with pytest.raises(kernels.CacheError, match="writable by .*chmod 700"):
            bind(m["template"], f=m["pred"].triple)
    assert not list((shared / "kernels").glob("*.py"))  # nothing was written into it


def test_a_cache_folder_of_another_user_is_refused(tmp_path, monkeypatch):
    folder = tmp_path / "theirs"
    folder.mkdir(mode=0o700)
    monkeypatch.setattr(os, "geteuid", lambda: os.stat(folder).st_uid + 1)
    with pytest.raises(kernels.CacheError, match="owned by user id"):
        kernels.private_folder(folder / "kernels", folder)


def test_a_shared_cache_is_an_input_error_on_the_command_line(tmp_path):
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o777)
    arena = tmp_path / "a.yaml"
    arena.write_text("name: small\nlayout: {radius: 4}\n")
    env = {**os.environ, "HEXPLAN_KERNELS": str(shared)}
    done = subprocess.run([sys.executable, "-m", "hexplan", "run", str(arena), "--planner", "tlppo", "--budget", "5",
                           "--episodes", "1", "--quiet"], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 2, done.stderr
    assert "kernel cache folder" in done.stderr and "Traceback" not in done.stderr


def test_a_fresh_cache_under_a_permissive_umask_is_still_private(tmp_path):
    # umask 002 would make group-writable folders, which the kernel cache then refuses: hexplan makes them 0700
    root = tmp_path / "fresh"
    arena = tmp_path / "a.yaml"
    arena.write_text("name: small\nlayout: {radius: 4}\n")
    env = {**os.environ, "HEXPLAN_CACHE": str(root / "worlds"), "HEXPLAN_KERNELS": str(root / "kernels")}
    done = subprocess.run([sys.executable, "-m", "hexplan", "run", str(arena), "--planner", "tlppo", "--budget", "5",
                           "--episodes", "1", "--quiet"], capture_output=True, text=True, env=env, timeout=300, umask=0o002)
    assert done.returncode == 0, done.stderr
    folders = [root / "worlds", root / "kernels"] + [p for p in root.rglob("*") if p.is_dir()]
    assert all(f.stat().st_mode & 0o077 == 0 for f in folders), [(str(f), oct(f.stat().st_mode)) for f in folders]
