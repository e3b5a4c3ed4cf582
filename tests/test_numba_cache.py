"""numba's own cache (``.nbi``/``.nbc``) broken or shared never crashes a run (issue 26, item 4).

Each case runs a small module with a ``cache=True`` kernel in a fresh process twice: the first
compiles and saves, the file is then damaged, and the second must still answer (a warning, the bad
file moved aside), where before it raised from inside numba on every later run.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

KERNEL = textwrap.dedent("""\
    import hexplan.kernels  # installs the guard, as every hexplan module with kernels does
    import numba

    @numba.njit(cache=True)
    def twice(x):
        return 2 * x

    print("answer", twice(21))
""")


def run(tmp_path, env_extra=None):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"), **(env_extra or {})}
    return subprocess.run([sys.executable, "-W", "always", str(tmp_path / "src" / "kern.py")], capture_output=True,
                          text=True, env=env, timeout=300, cwd=tmp_path)


def files(tmp_path):
    index = list((tmp_path / "numba").rglob("*.nbi"))
    data = list((tmp_path / "numba").rglob("*.nbc"))
    assert len(index) == 1 and len(data) == 1
    return {"index": index[0], "data": data[0]}


def damage(target, how: str) -> None:
    raw = target.read_bytes()
    if how == "truncated":
        target.write_bytes(raw[: len(raw) // 2])
    elif how == "flipped":  # past the index's version pickle, or the data's first bytes
        target.write_bytes(raw[:3] + bytes(b ^ 0xFF for b in raw[3:]))
    else:
        target.write_bytes(b"")


def test_a_damaged_numba_cache_file_is_moved_aside_and_compiled_again(tmp_path):
    """One cache, damaged in turn: each later run answers, moves the bad file aside with a warning, and saves
    a good one (the next damage is then found in a fresh file). A shared folder is refused at the end."""
    (tmp_path / "src").mkdir()
    (tmp_path / "src" / "kern.py").write_text(KERNEL)
    done = run(tmp_path)
    assert done.returncode == 0 and "answer 42" in done.stdout, done.stderr
    for which, how in (("index", "truncated"), ("data", "flipped"), ("index", "flipped"), ("data", "emptied")):
        target = files(tmp_path)[which]
        damage(target, how)
        done = run(tmp_path)
        assert done.returncode == 0 and "answer 42" in done.stdout, (which, how, done.stderr)
        assert "Traceback" not in done.stderr and "could not be read" in done.stderr, (which, how, done.stderr)
        bad = target.with_name(target.name + ".bad")
        assert bad.exists(), (which, how, done.stderr)
        bad.unlink()
    again = run(tmp_path)  # cached afresh: no warning
    assert again.returncode == 0 and "answer 42" in again.stdout and "could not be read" not in again.stderr, again.stderr
    os.chmod(files(tmp_path)["index"].parent, 0o777)
    done = run(tmp_path)
    assert done.returncode != 0 and "numba cache folder" in done.stderr and "writable by group or others" in done.stderr


def test_an_in_tree_pycache_open_to_all_is_refused(tmp_path):
    """Without NUMBA_CACHE_DIR numba caches next to the source: a ``__pycache__`` at mode 0777 is not used."""
    (tmp_path / "src" / "__pycache__").mkdir(parents=True)
    (tmp_path / "src" / "kern.py").write_text(KERNEL)
    os.chmod(tmp_path / "src" / "__pycache__", 0o777)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    done = subprocess.run([sys.executable, str(tmp_path / "src" / "kern.py")], capture_output=True, text=True, env=env,
                          timeout=300, cwd=tmp_path)
    assert done.returncode != 0 and "numba cache folder" in done.stderr, done.stderr
    assert not list((tmp_path / "src" / "__pycache__").glob("*.nbi"))
