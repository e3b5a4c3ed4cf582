"""The planners' model of the predator, declared apart from the world's (``model:``; issue 21, item 1)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hexplan.agent import Session
from hexplan.arena import load_arena
from hexplan.assemble import make_problem
from hexplan.cli import main
from hexplan.errors import ConfigError


@pytest.fixture()
def lab_arena(tmp_path):
    path = tmp_path / "lab.yaml"
    path.write_text("rules: cellworld-2022\nlayout: {radius: 5}\nobstacles: [12, 13, 30]\n")
    return path


def test_an_arena_without_a_model_plans_with_the_worlds_predator(lab_arena):
    arena = load_arena(lab_arena)
    assert not arena.model_differs and arena.model_differences() == {}
    assert "model" not in arena.to_dict()  # hashes, logs and digests as before model: existed
    planners, world = make_problem(arena), make_problem(arena, side="world")
    assert np.array_equal(planners.predator.params, world.predator.params)


def test_a_model_key_overrides_only_itself(lab_arena):
    arena = load_arena(lab_arena, [("model.predator.speed", 0.8), ("model.predator.spawn.min_distance", 0.3)])
    assert arena.predator.speed == 0.4 and arena.model.predator.speed == 0.8
    assert arena.model.predator.randomness == arena.predator.randomness == 0.1
    assert arena.model_differences() == {"predator.speed": (0.4, 0.8), "predator.spawn.min_distance": (0.5, 0.3)}
    assert "model" in arena.to_dict()
    planners, world = make_problem(arena), make_problem(arena, side="world")
    assert planners.arena.predator.speed == 0.8 and world.arena.predator.speed == 0.4
    assert not np.array_equal(planners.predator.params, world.predator.params)


def test_the_world_plays_its_own_predator_and_the_planners_see_the_model(lab_arena):
    arena = load_arena(lab_arena, [("model.predator.speed", 1.5)])
    with Session(arena, "shortest-path", 1) as s:
        played = s.transport.world.model  # the lockstep world's predator
        assert played.params.tolist() == make_problem(arena, side="world").predator.params.tolist()
        assert s.problem.predator.params.tolist() == make_problem(arena).predator.params.tolist()
        assert s.problem.arena.predator.speed == 1.5 and s.world_problem.arena.predator.speed == 0.4


def test_model_keys_are_checked_as_the_predators(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("model:\n  predator:\n    speed: -1\n    sped: 2\n  foo: 1\n")
    with pytest.raises(ConfigError) as err:
        load_arena(path)
    text = str(err.value)
    assert "bad.yaml:3:12: model.predator.speed: must be > 0" in text
    assert "model.predator.sped: unknown key 'sped' (did you mean 'speed'?)" in text
    assert "model.foo: unknown key 'foo'" in text


def test_run_says_when_the_model_differs(lab_arena, tmp_path, capsys):
    log = tmp_path / "run.jsonl"
    code = main(["run", str(lab_arena), "-p", "shortest-path", "-n", "2", "-q", "--set", "model.predator.speed=0.6",
                 "--log", str(log)])
    assert code in (0, None)
    out = capsys.readouterr().out
    assert "model  the planners' predator is not the world's: predator.speed 0.4 (world) / 0.6 (model)" in out
    header = json.loads(log.read_text().splitlines()[0])
    assert header["arena"]["predator"]["speed"] == 0.4  # what played
    assert header["model"]["differs"] == {"predator.speed": [0.4, 0.6]}
    main(["run", str(lab_arena), "-p", "shortest-path", "-n", "1", "-q", "--json", "--set", "model.predator.randomness=0.3"])
    report = json.loads(capsys.readouterr().out)
    assert report["model"]["differs"] == {"predator.randomness": [0.1, 0.3]}
    main(["run", str(lab_arena), "-p", "shortest-path", "-n", "1", "-q", "--json"])
    assert "model" not in json.loads(capsys.readouterr().out)
