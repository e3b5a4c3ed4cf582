"""Capture rules (hexplan.rules) and the rule presets ``paper`` and ``cellworld-2022``."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from hexplan.arena import load_arena, parse_overrides
from hexplan.assemble import make_problem
from hexplan.rules import RADIUS, SAME_CELL, capture_args, capture_mask, captured


def write(tmp_path, body, name="arena.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(body))
    return p


@pytest.fixture
def walled(tmp_path):
    """Radius 4; an obstacle at (0, 0), between (-2, 0) and (2, 0)."""
    from hexplan.grid import HexGrid

    grid = HexGrid(4)
    wall = grid.id_of(0, 0)
    problem = make_problem(load_arena(write(tmp_path, f"""
        name: walled
        layout: {{radius: 4}}
        obstacles: [{wall}]
    """)))
    return problem


def test_same_cell_catches_only_in_the_same_cell(walled):
    w = walled.world.arrays()
    g = walled.world.grid
    a = g.id_of(-2, 0)
    for b in walled.world.free_cells:
        assert captured(w, a, int(b), SAME_CELL, 0.0, False) == (int(b) == a)
    assert not captured(w, a, -1, SAME_CELL, 0.0, False)  # no predator


def test_radius_rule_distance_and_line_of_sight(walled):
    w = walled.world.arrays()
    g = walled.world.grid
    prey = g.id_of(-4, 0)
    cases = {
        g.id_of(-3, 1): True,     # 1 spacing
        g.id_of(-1, 1): True,     # sqrt(3) = 1.73
        g.id_of(-2, 2): True,     # 2 spacings, along an axis, open line
        g.id_of(0, 2): False,     # sqrt(7) = 2.65 > 2.5
        g.id_of(-1, 3): False,    # 3 spacings
    }
    for pred, expected in cases.items():
        d = math.dist(w.positions[prey], w.positions[pred])
        assert captured(w, prey, pred, RADIUS, 2.5, True) == expected, (pred, d)
    # within the radius but behind the obstacle: caught only when line of sight is not required
    prey2, pred2 = g.id_of(-2, 0), g.id_of(2, 0)
    assert math.dist(w.positions[prey2], w.positions[pred2]) == pytest.approx(2.0)
    assert not w.visible[prey2, pred2]
    assert not captured(w, prey2, pred2, RADIUS, 2.5, True)
    assert captured(w, prey2, pred2, RADIUS, 2.5, False)


def test_radius_boundary_is_strict(walled):
    w = walled.world.arrays()
    g = walled.world.grid
    prey, pred = g.id_of(-4, 0), g.id_of(-2, 2)  # exactly 2 spacings
    assert captured(w, prey, pred, RADIUS, 2.0 + 1e-6, True)
    assert not captured(w, prey, pred, RADIUS, 2.0, True)


@pytest.mark.parametrize("rule", [(SAME_CELL, 0.0, False), (RADIUS, 2.5, True), (RADIUS, 2.5, False), (RADIUS, 1.2, True)])
def test_capture_mask_agrees_with_the_kernel(walled, rule):
    w = walled.world.arrays()
    for prey in walled.world.free_cells[::3]:
        mask = capture_mask(w, int(prey), *rule)
        expected = [captured(w, int(prey), int(c), *rule) for c in walled.world.free_cells]
        assert list(mask[walled.world.free_cells]) == expected


def test_capture_args_from_the_arena(walled):
    assert capture_args(walled.capture) == (RADIUS, 2.5, True)  # the paper's default


# -- presets -----------------------------------------------------------------------------------------

def test_paper_preset(tmp_path):
    a = load_arena(write(tmp_path, "name: p\nlayout: {radius: 3}\nrules: paper\n"))
    assert a.rules == "paper"
    assert (a.predator.destinations, a.predator.randomness, a.predator.spawn.rule) == ("hidden", 0.0, "hidden-far-third")
    assert (a.capture.rule, a.capture.radius, a.capture.line_of_sight) == ("radius", 2.5, True)
    assert a.episode.max_steps == 150


def test_cellworld_2022_preset(tmp_path):
    a = load_arena(write(tmp_path, "name: c\nlayout: {radius: 3}\nrules: cellworld-2022\n"))
    assert (a.predator.destinations, a.predator.candidates, a.predator.speed, a.predator.randomness) == ("visible", "free", 0.4, 0.1)
    # the lab's 2022 turn (issue 9): a random turn, a destination kept for the turn, its own cell drawable
    assert (a.predator.randomness_per, a.predator.targeting, a.predator.own_cell, a.predator.speeds()) == (
        "turn", "turn", "included", (0.4, 0.4))
    assert a.predator.spawn.rule == "cellworld" and a.predator.spawn.min_distance == 0.5
    assert a.capture.rule == "same-cell"
    r = a.rewards
    assert (r.step, r.discount, r.capture, r.goal) == (-0.1, 0.99, -10.0, 10.0)
    assert a.episode.max_steps == 150


def test_presets_selected_by_set_and_overridable_key_by_key(tmp_path):
    path = write(tmp_path, "name: s\nlayout: {radius: 3}\n")
    a = load_arena(path, parse_overrides(["rules=cellworld-2022", "predator.randomness=0.25"]))
    assert a.rules == "cellworld-2022"
    assert a.predator.randomness == 0.25           # the override
    assert a.predator.destinations == "visible"    # the rest of the preset stays
    assert a.capture.rule == "same-cell"
    b = load_arena(write(tmp_path, "name: s\nlayout: {radius: 3}\nrules: cellworld-2022\ncapture: {rule: radius, radius: 2.5}\n", "b.yaml"))
    assert b.capture.rule == "radius" and b.predator.randomness == 0.1


def test_presets_change_the_simulated_predator(tmp_path):
    path = write(tmp_path, "name: s\nlayout: {radius: 3}\n")
    paper = make_problem(load_arena(path, parse_overrides(["rules=paper"])))
    lab = make_problem(load_arena(path, parse_overrides(["rules=cellworld-2022"])))
    assert paper.predator.params[1] == 0.0 and lab.predator.params[1] == pytest.approx(0.1)
    assert not np.array_equal(paper.predator.params, lab.predator.params)
