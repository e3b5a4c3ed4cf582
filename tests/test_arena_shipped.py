"""The shipped arenas, the ``validate`` and ``schema`` commands, and the JSON Schema against the loader."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema  # a dev dependency: these tests run, never skip the file
import pytest
import yaml

from hexplan.arena import load_arena
from hexplan.arena.schema import all_key_paths, json_schema
from hexplan.cli import main
from hexplan.grid import HexGrid

ROOT = Path(__file__).parents[1]
ARENAS = sorted((ROOT / "arenas").glob("*.yaml"))


def test_the_arenas_the_issue_asks_for_are_shipped():
    names = {p.stem for p in ARENAS}
    assert {"open", "cluttered", "maze", "large"} <= names


@pytest.mark.parametrize("path", ARENAS, ids=lambda p: p.stem)
def test_shipped_arena_validates(path, capsys):
    assert main(["validate", str(path)]) == 0
    out, _ = capsys.readouterr()
    assert out.startswith(f"OK {path}")  # the result on stdout (it was on stderr, stdout empty)


@pytest.mark.parametrize("path", ARENAS, ids=lambda p: p.stem)
def test_every_obstacle_set_of_a_shipped_arena_loads(path):
    doc = yaml.safe_load(path.read_text())
    for name in doc.get("obstacle_sets", {}):
        arena = load_arena(path, [("obstacle_set", name)])
        assert arena.obstacle_set == name


def test_shipped_arenas_are_what_they_say():
    by_name = {p.stem: load_arena(p) for p in ARENAS}
    assert by_name["open"].obstacles == ()
    cluttered = by_name["cluttered"]
    assert cluttered.radius == 10 and len(cluttered.obstacles) == 36
    grid = HexGrid(10)
    # the clusters lie between gate and goal, clear of both
    xs = grid.coordinates[list(cluttered.obstacles), 0]
    assert xs.min() > -20 and xs.max() < 20
    assert all(grid.hex_distance(c, 0) >= 3 and grid.hex_distance(c, 330) >= 3 for c in cluttered.obstacles)
    large = by_name["large"]
    assert large.radius == 30 and HexGrid(30).size == 2791
    assert abs(len(large.obstacles) / 2791 - 0.12) < 0.005
    assert len(by_name["maze"].obstacles) > 40


def test_validate_json_reports_each_file(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("lppo: {k: 0}\n")
    rc = main(["validate", "--json", str(ROOT / "arenas" / "open.yaml"), str(bad)])
    out, _ = capsys.readouterr()
    report = json.loads(out)
    assert rc == 2 and report["ok"] is False
    ok, failed = report["files"]
    assert ok["ok"] and ok["obstacles"] == 0 and ok["cells"] == 331
    assert failed["issues"] == [{"file": str(bad), "line": 1, "col": 11, "path": "lppo.k", "message": "must be >= 1, got 0",
                                 "level": "error"}]


def test_validate_applies_overrides_to_every_file(capsys):
    files = [str(ROOT / "arenas" / n) for n in ("open.yaml", "cluttered.yaml")]
    assert main(["validate", *files, "--set", "lppo.k=3"]) == 0
    assert main(["validate", *files, "--set", "lppo.k=-3"]) == 2
    _, err = capsys.readouterr()
    assert err.count("error: --set: lppo.k: must be >= 1") == 2


# the JSON Schema -------------------------------------------------------------------------------------


def _schema_from_cli(capsys, *args: str) -> dict:
    assert main(["schema", *args]) == 0
    out, _ = capsys.readouterr()
    return json.loads(out)


def test_schema_is_json_and_the_committed_copy_is_current(capsys):
    schema = _schema_from_cli(capsys, "--no-plugins")
    assert schema == json_schema()
    committed = json.loads((ROOT / "docs" / "arena.schema.json").read_text())
    assert committed == schema, "regenerate with: hexplan schema --no-plugins -o docs/arena.schema.json"


def test_schema_covers_every_key():
    schema = json_schema()
    for path in all_key_paths():
        node = schema
        for part in path.split("."):
            node = node["properties"][part]
        assert node.get("description"), path


def test_schema_lists_installed_components(capsys):
    schema = _schema_from_cli(capsys)
    assert "reactive" in schema["properties"]["predator"]["properties"]["plugin"]["enum"]
    reactive = schema["properties"]["plugins"]["properties"]["reactive"]
    assert reactive["properties"]["tries"]["type"] == "integer"


@pytest.fixture(scope="module")
def validator():
    schema = json_schema()
    jsonschema.Draft7Validator.check_schema(schema)
    return jsonschema.Draft7Validator(schema)


@pytest.mark.parametrize("path", ARENAS, ids=lambda p: p.stem)
def test_schema_accepts_shipped_arenas(path, validator):
    assert [e.message for e in validator.iter_errors(yaml.safe_load(path.read_text()))] == []


@pytest.mark.parametrize("doc", [
    {"obstacels": []},
    {"layout": {"radius": "ten"}},
    {"layout": {"radius": 0}},
    {"lppo": {"select": "top_k"}},
    {"predator": {"randomness": 2}},
    {"obstacles": [{"ring": {"center": 0}}]},
    {"obstacles": [{"line": [1]}]},
    {"obstacles": [[1, 2, 3]]},
    {"rules": "cellworld"},
    {"predator": {"spawn": {"cells": ["a"]}}},
])
def test_schema_rejects_what_the_loader_rejects(doc, validator, tmp_path):
    assert list(validator.iter_errors(doc))
    path = tmp_path / "doc.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(Exception) as err:
        load_arena(path)
    assert type(err.value).__name__ == "ConfigError"


def test_docs_describe_every_key():
    text = (ROOT / "docs" / "arena-dsl.md").read_text()
    missing = [p for p in all_key_paths() if f"`{p}`" not in text]
    assert not missing, missing
