"""Property: however an arena file is mangled, ``hexplan validate`` answers 0 or 2, never a traceback."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hexplan.cli import main

ARENAS = Path(__file__).parents[1] / "arenas"
SOURCES = ("cluttered.yaml", "maze.yaml", "paper.yaml", "open.yaml", "cellworld-2022.yaml")
WORDS = ["name", "layout", "radius", "spacing", "obstacles", "obstacle_sets", "obstacle_set", "start", "goal",
         "extends", "rules", "predator", "spawn", "cells", "lppo", "k", "line", "ring", "blob", "random",
         "clear", "set", "center", "density", "seed", "plugins", "reactive", "tries", "capture", "episode"]

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6), st.integers(), st.floats(allow_nan=True),
    st.text(max_size=12), st.sampled_from(WORDS + ["paper", "cellworld-2022", "maze.yaml", "cluttered.yaml"]),
)
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.sampled_from(WORDS) | st.text(max_size=6), inner, max_size=4)),
    max_leaves=12)


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out += _paths(v, prefix + (i,))
    return out


def _parent(doc: Any, path: tuple) -> Any:
    for p in path[:-1]:
        doc = doc[p]
    return doc


@st.composite
def mutated_document(draw) -> str:
    source = draw(st.sampled_from(SOURCES))
    doc = yaml.safe_load((ARENAS / source).read_text())
    for _ in range(draw(st.integers(1, 4))):
        paths = _paths(doc)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = _parent(doc, path)
        key = path[-1]
        action = draw(st.sampled_from(["delete", "rename", "replace", "wrap"]))
        if action == "delete":
            del parent[key]
        elif action == "rename" and isinstance(parent, dict):
            parent[draw(st.sampled_from(WORDS) | st.text(min_size=1, max_size=8))] = parent.pop(key)
        elif action == "wrap":
            parent[key] = [parent[key]] if draw(st.booleans()) else {draw(st.sampled_from(WORDS)): parent[key]}
        else:
            parent[key] = draw(values)
    return yaml.safe_dump(doc, sort_keys=False)


@st.composite
def mangled_text(draw) -> bytes:
    data = (ARENAS / draw(st.sampled_from(SOURCES))).read_bytes()
    for _ in range(draw(st.integers(1, 3))):
        action = draw(st.sampled_from(["insert", "delete", "truncate", "duplicate-line", "swap-lines"]))
        at = draw(st.integers(0, max(0, len(data) - 1)))
        if action == "insert":
            data = data[:at] + draw(st.binary(min_size=1, max_size=8) | st.sampled_from(
                [b":", b"- ", b"[", b"{", b"&a ", b"*a", b"\t", b"\n  ", b"!!python/object ", b"<<: ", b"\x00"])) + data[at:]
        elif action == "delete":
            data = data[:at] + data[at + draw(st.integers(1, 20)):]
        elif action == "truncate":
            data = data[:at]
        else:
            lines = data.split(b"\n")
            i = draw(st.integers(0, len(lines) - 1))
            j = draw(st.integers(0, len(lines) - 1))
            if action == "duplicate-line":
                lines.insert(j, lines[i])
            else:
                lines[i], lines[j] = lines[j], lines[i]
            data = b"\n".join(lines)
    return data


@pytest.fixture(scope="module")
def workdir():
    # The shipped arenas beside the mangled file, so that `extends: cluttered.yaml` still resolves.
    with tempfile.TemporaryDirectory() as d:
        for f in ARENAS.glob("*.yaml"):
            shutil.copy(f, d)
        yield Path(d)


def _validate(path: Path, capsys) -> None:
    rc = main(["validate", str(path)])  # an exception other than a user error propagates here
    out, err = capsys.readouterr()
    assert rc in (0, 2), err
    assert "Traceback" not in err
    if rc == 2:
        problems = [line for line in err.splitlines() if line.startswith("error: ")]
        assert problems and all(str(path) in line or "--set" in line or ".yaml" in line for line in problems), err


FUZZ = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@FUZZ
@given(text=mutated_document())
def test_mutated_documents_never_crash(text, workdir, capsys):
    path = workdir / "mutated.yaml"
    path.write_text(text)
    _validate(path, capsys)


@FUZZ
@given(data=mangled_text())
def test_mangled_bytes_never_crash(data, workdir, capsys):
    path = workdir / "mangled.yaml"
    path.write_bytes(data)
    _validate(path, capsys)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(key=st.sampled_from(["lppo.k", "obstacles", "obstacle_set", "predator.spawn", "layout.radius", "rules", "plugins.reactive",
                            "goal", "name.x", "plugins"]) | st.text(min_size=1, max_size=10),
       value=st.text(max_size=15))
def test_mangled_overrides_never_crash(key, value, workdir, capsys):
    rc = main(["validate", str(workdir / "cluttered.yaml"), "--set", f"{key}={value}"])
    _, err = capsys.readouterr()
    assert rc in (0, 2) and "Traceback" not in err


# Malformed and hazardous arenas (issue 8): each is refused with a located message or accepted, never a traceback.
_BOMB = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{chr(97 + i)}: &{chr(97 + i)} [{', '.join([f'*{chr(96 + i)}'] * 10)}]\n" for i in range(1, 9))
HAZARDS = {
    "alias-bomb": _BOMB,
    "self-merge": "m: &m {<<: *m}\n",
    "merge-loop": "a: &a {b: &b {<<: *a}}\n",
    "huge-integer": "layout: {radius: " + "7" * 5000 + "}\n",
    "deep-nesting": "name: " + "[" * 200 + "]" * 200 + "\n",
    "nul-byte": "name: a\x00b\n",
    "lone-surrogate": 'name: "\\ud800"\n',
    "long-extends": "extends: " + "x" * 5000 + ".yaml\n",
    "nul-extends": 'extends: "a\\0b.yaml"\n',
    "markup-key": '"[/b]": 1\n":100:": 2\n',
    "markup-value": "rules: '[bold]paper[/bold]'\n",
    "yaml12-threshold": "layout: {radius: 6}\nlppo: {select: threshold, threshold: 5e-7}\n",
    "threshold-everything": "layout: {radius: 6}\nlppo: {select: threshold, threshold: 0}\n",
    "threshold-nothing": "layout: {radius: 6}\nlppo: {select: threshold, threshold: 1e3}\n",
    "spawn-off-and-blocked": "layout: {radius: 5}\nobstacles: [[0, 0]]\npredator: {spawn: {rule: cells, cells: [[100, 0], [0, 0]]}}\n",
    "spawn-on-start": "layout: {radius: 5}\npredator: {spawn: {rule: cells, cells: [0]}}\n",
    "visible-maze-no-forward": ("layout: {radius: 6}\nobstacles:\n  - line: [[-6, -6], [-6, 2]]\n  - line: [[0, 6], [0, -2]]\n"
                                "lppo: {options: visible, forward: false, centrality: eigenvector}\n"),
    "walled-fill": "layout: {radius: 6}\nobstacles: [{random: {density: 0.45, seed: 1, connected: false}}]\n",
    "nan-threshold": "layout: {radius: 6}\nlppo: {select: threshold, threshold: .nan}\n",
    "inf-speed": "layout: {radius: 6}\npredator: {speed: .inf}\n",
}


@pytest.mark.parametrize("name", sorted(HAZARDS))
def test_hazardous_arenas(name, workdir, capsys):
    path = workdir / f"hazard-{name}.yaml"
    path.write_text(HAZARDS[name], encoding="utf-8", errors="surrogatepass")
    _validate(path, capsys)
    rc = main(["validate", "--strict", str(path)])
    _, err = capsys.readouterr()
    assert rc in (0, 2) and "Traceback" not in err
