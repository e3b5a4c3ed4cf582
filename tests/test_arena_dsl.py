"""What arena files mean: extends, presets, overrides, obstacle sets, primitives, positions, parameters."""

from __future__ import annotations

import dataclasses
import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexplan.arena import load_arena
from hexplan.arena.dump import arena_to_yaml
from hexplan.arena.params import build_params
from hexplan.arena.presets import PRESETS
from hexplan.arena.primitives import blob, hex_line, random_fill, reachable, ring
from hexplan.arena.yaml_positions import parse_yaml
from hexplan.errors import ConfigError
from hexplan.grid import HexGrid

GRID = HexGrid(10)


def write(tmp_path: Path, text: str, name: str = "arena.yaml") -> Path:
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(textwrap.dedent(text))
    return path


# presets and defaults ------------------------------------------------------------------------------


def test_an_empty_mapping_is_the_paper_arena(tmp_path):
    arena = load_arena(write(tmp_path, "{}\n", "plain.yaml"))
    assert arena.name == "plain" and arena.rules == "paper"
    assert (arena.radius, arena.spacing, arena.start, arena.goal) == (10, 0.1097, 0, 330)
    assert arena.obstacles == () and arena.obstacle_set == "none"
    paper = PRESETS["paper"]
    assert arena.predator.speed == paper["predator"]["speed"]
    assert arena.capture.rule == "radius" and arena.capture.radius == 2.5
    assert arena.predator.spawn.rule == "hidden-far-third"


def test_cellworld_preset_and_key_by_key_overrides(tmp_path):
    arena = load_arena(write(tmp_path, "rules: cellworld-2022\npredator: {randomness: 0.25}\n"))
    assert arena.rules == "cellworld-2022"
    assert arena.predator.randomness == 0.25  # the file's key wins over the preset ...
    assert arena.predator.destinations == "visible" and arena.predator.candidates == "free"  # ... the rest stays
    assert (arena.predator.randomness_per, arena.predator.targeting, arena.predator.own_cell) == ("turn", "turn", "included")
    assert arena.capture.rule == "same-cell" and arena.predator.spawn.rule == "cellworld"
    assert arena.visibility.tiles == "lab"
    assert arena.rewards == type(arena.rewards)(step=-0.1, discount=0.99, capture=-10.0, goal=10.0)


def test_preset_chosen_by_override(tmp_path):
    path = write(tmp_path, "capture: {radius: 1.5}\n")
    arena = load_arena(path, [("rules", "cellworld-2022")])
    assert arena.rules == "cellworld-2022" and arena.capture.rule == "same-cell"
    assert arena.capture.radius == 1.5  # explicit keys beat the preset whichever way it was chosen


def test_an_empty_section_keeps_the_preset(tmp_path):
    arena = load_arena(write(tmp_path, "rules: cellworld-2022\npredator:\n"))
    assert arena.predator.destinations == "visible"


def test_coordinates_and_ids_name_the_same_cells(tmp_path):
    arena = load_arena(write(tmp_path, "start: [-18, 2]\ngoal: [18, -2]\nobstacles: [[0, 0], 100, [0, 0]]\n"))
    assert arena.start == GRID.id_of(-18, 2) and arena.goal == GRID.id_of(18, -2)
    assert arena.obstacles == tuple(sorted({GRID.id_of(0, 0), 100}))


def test_layout_changes_the_cells(tmp_path):
    arena = load_arena(write(tmp_path, "layout: {radius: 3, spacing: 0.05}\nobstacles: [[4, 0]]\n"))
    assert (arena.radius, arena.spacing, arena.goal) == (3, 0.05, 36)
    assert arena.obstacles == (HexGrid(3).id_of(4, 0),)


# extends ------------------------------------------------------------------------------------------


def test_extends_merges_sections_replaces_lists_and_keeps_its_own_name(tmp_path):
    write(tmp_path, """\
        name: base
        description: the base
        rules: cellworld-2022
        layout: {radius: 6}
        obstacles: [[0, 0], [2, 0]]
        predator: {speed: 1.0, randomness: 0.2}
        plugins: {reactive: {tries: 8}}
    """, "lib/base.yaml")
    child = write(tmp_path, """\
        extends: lib/base.yaml
        obstacles: [[4, 0]]
        predator: {speed: 2.0}
    """, "child.yaml")
    arena = load_arena(child)
    grid = HexGrid(6)
    assert arena.name == "child" and arena.description == ""
    assert arena.radius == 6 and arena.rules == "cellworld-2022"
    assert arena.obstacles == (grid.id_of(4, 0),)
    assert arena.predator.speed == 2.0 and arena.predator.randomness == 0.2
    assert arena.plugins == {"reactive": {"tries": 8}}
    assert arena.locations["predator.randomness"][0] == str(tmp_path / "lib" / "base.yaml")
    assert arena.locations["predator.speed"][0] == str(child)


def test_extends_chains_resolve_relative_to_each_file(tmp_path):
    write(tmp_path, "layout: {radius: 4}\nlppo: {k: 5}\n", "a/root.yaml")
    write(tmp_path, "extends: ../a/root.yaml\nlppo: {depth: 2}\n", "b/middle.yaml")
    leaf = write(tmp_path, "extends: b/middle.yaml\nlppo: {k: 7}\n", "leaf.yaml")
    arena = load_arena(leaf)
    assert (arena.radius, arena.lppo.k, arena.lppo.depth) == (4, 7, 2)


def test_shipped_extends_examples_equal_their_base():
    root = Path(__file__).parents[1] / "arenas"
    cluttered = load_arena(root / "cluttered.yaml")
    paper = load_arena(root / "paper.yaml")
    assert dataclasses.replace(paper, name="cluttered") == cluttered
    lab = load_arena(root / "cellworld-2022.yaml")
    assert lab.obstacles == cluttered.obstacles and lab.predator.destinations == "visible"


# overrides and positions ----------------------------------------------------------------------------


def test_overrides_set_nested_keys_and_plugin_parameters(tmp_path):
    arena = load_arena(write(tmp_path, "lppo: {k: 5}\n"),
                       [("lppo.k", 9), ("predator.spawn.rule", "cells"), ("predator.spawn.cells", [[0, 2], 5]),
                        ("plugins.reactive.tries", 3)])
    assert arena.lppo.k == 9
    assert arena.predator.spawn.rule == "cells" and arena.predator.spawn.cells == tuple(sorted({GRID.id_of(0, 2), 5}))
    assert arena.plugins["reactive"] == {"tries": 3}
    assert arena.locations["lppo.k"] == ("--set", 0, 0)


def test_locations_point_at_values(tmp_path):
    path = write(tmp_path, "name: where\nlppo:\n  k: 12\nobstacles:\n  - 5\n  - line: [[0, 0], [4, 0]]\n")
    arena = load_arena(path)
    assert arena.locations["lppo.k"] == (str(path), 3, 6)
    assert arena.locations["obstacles[1].line[1]"] == (str(path), 6, 20)
    assert arena.where("obstacles[1].line[1]") == (str(path), 6, 20)
    assert arena.where("lppo.k.deeper") == (str(path), 3, 6)
    assert arena.where("plugins.nothing") == (str(path), 0, 0)


def test_yaml_anchors_and_merge_keys(tmp_path):
    arena = load_arena(write(tmp_path, """\
        rewards: &r {step: -0.5, goal: 5.0}
        obstacle_sets:
          a: &wall [[0, 0], [2, 0]]
          b: [{set: a}, [4, 0]]
        obstacles: b
        plugins:
          reactive:
            <<: {tries: 4}
    """))
    assert arena.rewards.step == -0.5 and arena.rewards.goal == 5.0
    assert arena.obstacles == tuple(sorted(GRID.id_of(x, 0) for x in (0, 2, 4)))
    assert arena.plugins == {"reactive": {"tries": 4}}


def test_keys_are_text_not_yaml_booleans():
    doc = parse_yaml("on: 1\nno: 2\n3: 4\n", "f")
    assert doc == {"on": 1, "no": 2, "3": 4}


# obstacle sets ---------------------------------------------------------------------------------------


SETS = """\
    obstacles: near
    obstacle_sets:
      near: [[0, 0], [2, 0]]
      far: [[10, 0]]
      default: [[0, 4]]
"""


def test_obstacle_sets_are_chosen_by_name(tmp_path):
    path = write(tmp_path, SETS)
    assert load_arena(path).obstacle_set == "near"
    assert load_arena(path).obstacles == tuple(sorted(GRID.id_of(x, 0) for x in (0, 2)))
    far = load_arena(path, [("obstacle_set", "far")])
    assert far.obstacle_set == "far" and far.obstacles == (GRID.id_of(10, 0),)
    also_far = load_arena(path, [("obstacles", "far")])
    assert also_far == far
    inline = load_arena(path, [("obstacles", [[8, 0]])])
    assert inline.obstacle_set == "inline" and inline.obstacles == (GRID.id_of(8, 0),)


def test_the_default_set_is_used_when_none_is_chosen(tmp_path):
    text = SETS.replace("    obstacles: near\n", "")
    arena = load_arena(write(tmp_path, text))
    assert arena.obstacle_set == "default" and arena.obstacles == (GRID.id_of(0, 4),)


def test_an_unknown_set_from_the_command_line(tmp_path):
    with pytest.raises(ConfigError) as err:
        load_arena(write(tmp_path, SETS), [("obstacle_set", "fra")])
    (issue,) = err.value.issues
    assert issue.file == "--set" and issue.path == "obstacle_set" and "did you mean 'far'" in issue.message


def test_sets_include_sets_and_clear_makes_gaps(tmp_path):
    arena = load_arena(write(tmp_path, """\
        obstacles: gapped
        obstacle_sets:
          wall:
            - line: [[-6, 6], [-6, -6]]
          gapped:
            - set: wall
            - clear: [[-6, 0], [-5, 1]]
            - [8, 0]
    """))
    wall = set(hex_line(GRID, GRID.id_of(-6, 6), GRID.id_of(-6, -6)))
    expected = (wall - {GRID.id_of(-6, 0), GRID.id_of(-5, 1)}) | {GRID.id_of(8, 0)}
    assert GRID.id_of(-6, 0) in wall
    assert set(arena.obstacles) == expected


def test_clear_removes_only_what_came_before(tmp_path):
    arena = load_arena(write(tmp_path, "obstacles: [{clear: [[0, 0]]}, [0, 0]]\n"))
    assert arena.obstacles == (GRID.id_of(0, 0),)


# primitives -----------------------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(st.integers(0, GRID.size - 1), st.integers(0, GRID.size - 1))
def test_a_line_is_a_shortest_chain_of_neighbours(a, b):
    line = hex_line(GRID, a, b)
    assert line[0] == a and line[-1] == b
    assert len(line) == GRID.hex_distance(a, b) + 1
    for u, v in zip(line, line[1:]):
        assert v in GRID.neighbours[u]


@pytest.mark.parametrize("r", [0, 1, 2, 5])
def test_rings_and_blobs_away_from_the_walls(r):
    centre = GRID.id_of(0, 0)
    assert len(ring(GRID, centre, r)) == (6 * r if r else 1)
    assert len(blob(GRID, centre, r)) == 3 * r * (r + 1) + 1
    assert all(GRID.hex_distance(centre, c) == r for c in ring(GRID, centre, r))


def test_primitives_are_clipped_to_the_arena():
    corner = GRID.id_of(20, 0)
    assert len(ring(GRID, corner, 1)) == 3
    assert len(blob(GRID, corner, 1)) == 4


def test_blob_density_is_a_seeded_share():
    centre = GRID.id_of(0, 0)
    full = set(blob(GRID, centre, 3))
    half = blob(GRID, centre, 3, density=0.5, seed=4)
    assert len(half) == round(0.5 * len(full)) and set(half) <= full
    assert blob(GRID, centre, 3, density=0.5, seed=4) == half
    assert blob(GRID, centre, 3, density=0.5, seed=5) != half


def test_random_fill_reaches_its_density_without_splitting_free_cells():
    blocked = np.zeros(GRID.size, dtype=bool)
    cells = random_fill(GRID, blocked, 0.25, seed=7, keep_free=[0, 330])
    assert len(cells) == round(0.25 * GRID.size) and len(set(cells)) == len(cells)
    assert 0 not in cells and 330 not in cells
    blocked[cells] = True
    assert reachable(GRID, blocked, 0).sum() == GRID.size - len(cells)
    assert random_fill(GRID, np.zeros(GRID.size, dtype=bool), 0.25, 7, [0, 330]) == cells
    assert random_fill(GRID, np.zeros(GRID.size, dtype=bool), 0.25, 8, [0, 330]) != cells


def test_random_fill_in_a_file_counts_earlier_items(tmp_path):
    arena = load_arena(write(tmp_path, "obstacles:\n  - blob: {center: [0, 0], radius: 2}\n  - random: {density: 0.1, seed: 3}\n"))
    assert len(arena.obstacles) == round(0.1 * GRID.size)
    assert set(blob(GRID, GRID.id_of(0, 0), 2)) <= set(arena.obstacles)


def test_an_unreachable_density_is_reported(tmp_path):
    with pytest.raises(ConfigError) as err:
        load_arena(write(tmp_path, "obstacles: [{random: {density: 0.9, seed: 1}}]\n"))
    (issue,) = err.value.issues
    assert issue.path == "obstacles[0].random.density" and "connected: false" in issue.message


def test_a_disconnected_fill_is_allowed_when_asked_and_then_checked(tmp_path):
    path = write(tmp_path, "obstacles: [{random: {density: 0.9, seed: 1, connected: false}}]\n")
    with pytest.raises(ConfigError) as err:
        load_arena(path)
    assert any("cannot be reached" in i.message for i in err.value.issues)


# plugin parameters ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Inner:
    depth: int = 2


@dataclass(frozen=True)
class Params:
    horizon: int = 10
    c: float = 1.0
    mode: Literal["fast", "slow"] = "fast"
    cells: tuple[int, ...] = ()
    note: str | None = None
    inner: Inner = field(default_factory=Inner)

    def __post_init__(self) -> None:
        if self.horizon > 1000:
            raise ValueError("horizon must be at most 1000")


@dataclass(frozen=True)
class Required:
    budget: int


def test_build_params_coerces_and_fills_defaults():
    p = build_params(Params, {"horizon": 5, "c": 2, "cells": [1, 2], "inner": {"depth": 4}, "note": "x"}, "plugins.p")
    assert p == Params(horizon=5, c=2.0, cells=(1, 2), note="x", inner=Inner(4))
    assert isinstance(p.c, float) and isinstance(p.cells, tuple)
    assert build_params(Params, None, "plugins.p") == Params()
    assert build_params(None, None, "plugins.none") is None


def test_build_params_reports_every_problem_with_positions(tmp_path):
    path = write(tmp_path, """\
        plugins:
          reactive:
            horizn: 3
            c: fast
            mode: medium
            cells: [1, x]
            inner: {depth: 1.5}
    """)
    arena = load_arena(path, components=False)
    with pytest.raises(ConfigError) as err:
        build_params(Params, arena.plugins["reactive"], "plugins.reactive", arena)
    issues = {i.path: i for i in err.value.issues}
    assert set(issues) == {"plugins.reactive.horizn", "plugins.reactive.c", "plugins.reactive.mode",
                           "plugins.reactive.cells", "plugins.reactive.inner.depth"}
    assert "did you mean 'horizon'" in issues["plugins.reactive.horizn"].message
    assert (issues["plugins.reactive.horizn"].file, issues["plugins.reactive.horizn"].line) == (str(path), 3)
    assert issues["plugins.reactive.c"].col == 8
    assert "expected one of fast, slow" in issues["plugins.reactive.mode"].message
    assert "expected an integer, got a string 'x'" in issues["plugins.reactive.cells"].message
    assert "expected an integer" in issues["plugins.reactive.inner.depth"].message


def test_build_params_missing_required_and_post_init_errors():
    with pytest.raises(ConfigError) as err:
        build_params(Required, {}, "plugins.r")
    assert "missing required parameter 'budget'" in str(err.value)
    with pytest.raises(ConfigError) as err:
        build_params(Params, {"horizon": 5000}, "plugins.p")
    assert "horizon must be at most 1000" in str(err.value)
    with pytest.raises(ConfigError) as err:
        build_params(None, {"x": 1}, "plugins.none")
    assert "takes no parameters" in str(err.value)
    with pytest.raises(ConfigError):
        build_params(Params, {"c": True}, "plugins.p")


# writing arenas back ---------------------------------------------------------------------------------


@pytest.mark.parametrize("full", [False, True])
def test_arena_to_yaml_round_trips(tmp_path, full):
    root = Path(__file__).parents[1] / "arenas"
    for source in ("maze.yaml", "cellworld-2022.yaml", "open.yaml"):
        arena = load_arena(root / source, [("lppo.k", 20), ("plugins.reactive.tries", 9)])
        again = load_arena(write(tmp_path, arena_to_yaml(arena, full=full, header="a header"), f"out-{source}"))
        assert again == arena and again.plugins == arena.plugins
