"""Fitting the predator from recorded tracks (``hexplan fit predator``; issue 21, items 3 and its bad input)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hexplan.agent import run_episodes
from hexplan.arena import load_arena
from hexplan.assemble import make_problem
from hexplan.cli import main
from hexplan.errors import InputError
from hexplan.fitting import TrackWorld, fit_predator, read_tracks
from hexplan.fitting.likelihood import TrackLikelihood
from hexplan.fitting.tracks import tracks_to_csv

ARENA = "name: t-21_05\nrules: cellworld-2022\nlayout: {radius: 6}\nobstacles: [20, 21, 40, 41, 60, 75, 76]\n"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """An arena and a log of 40 lockstep episodes under the lab's rules (speed 0.4, randomness 0.1)."""
    folder = tmp_path_factory.mktemp("fit")
    arena = folder / "arena.yaml"
    arena.write_text(ARENA)
    log = folder / "run.jsonl"
    run_episodes(arena, "shortest-path", 1, seed=3, episodes=40, log=log)
    return arena, log


def _world(arena_path):
    arena = load_arena(arena_path)
    problem = make_problem(arena, side="world")
    return arena, problem, TrackWorld.of(problem)


def test_a_log_becomes_one_track_per_episode(recorded):
    arena_path, log = recorded
    _, _, world = _world(arena_path)
    tracks = read_tracks([log], world)
    steps = [json.loads(line) for line in log.read_text().splitlines() if '"type":"step"' in line]
    assert len(tracks) == 40
    assert sum(len(t) for t in tracks) >= len(steps)  # timeouts add the end record's cells
    first = [s for s in steps if s["episode"] == 0]
    assert tracks[0].prey[: len(first)].tolist() == [s["prey"] for s in first]
    assert tracks[0].predator[: len(first)].tolist() == [s["predator"] for s in first]
    assert tracks[0].seen[: len(first)].tolist() == [s["seen"] >= 0 for s in first]


def test_the_true_model_explains_the_tracks_better_than_wrong_ones(recorded):
    arena_path, log = recorded
    arena, problem, world = _world(arena_path)
    tracks = read_tracks([log], world)
    lik = TrackLikelihood(problem, tracks, particles=256)
    truth, missed = lik.per_track(problem.predator)
    assert missed == 0
    import dataclasses

    from hexplan.assemble import make_component

    for change in ({"speed": 0.8}, {"randomness": 0.3}, {"targeting": "step"}):
        v = dataclasses.replace(arena, predator=dataclasses.replace(arena.predator, **change), model=None)
        wrong, _ = lik.per_track(make_component("predator", "reactive", v, v))
        assert truth.sum() > wrong.sum() + 5, change


def test_fit_recovers_the_parameters_that_played(recorded):
    arena_path, log = recorded
    arena, problem, world = _world(arena_path)
    tracks = read_tracks([log], world)
    result = fit_predator(arena, problem, tracks, coarse_speeds=(0.4, 0.8), coarse_randomness=(0.1,),
                          fine_offsets=(-0.1, 0.0, 0.1), fine_randomness=(0.0, 0.1, 0.2), bootstrap=50)
    e = result.estimates
    assert e["targeting"].value == "turn" and e["destinations"].value == "visible"
    assert e["exploration_speed"].value == pytest.approx(0.4)
    assert e["exploration_speed"].low <= 0.4 <= e["exploration_speed"].high
    assert e["randomness"].low <= 0.1 <= e["randomness"].high
    text = result.to_yaml()
    fitted = load_arena_with_model(arena_path, text)
    m = fitted.model.predator
    assert (m.targeting, m.destinations, m.speeds(), m.randomness) == ("turn", "visible", (0.4, 0.4), e["randomness"].value)


def load_arena_with_model(arena_path, block):
    """The arena with a fitted ``model:`` block appended (what a user does with ``--out``)."""
    path = arena_path.with_name("fitted.yaml")
    path.write_text(arena_path.read_text() + block)
    return load_arena(path)


def test_the_same_tracks_read_from_csv_and_from_a_lab_file(recorded, tmp_path):
    pytest.importorskip("cellworld", reason="the lab's cellworld package writes the experiment file (dev extra)")
    from cellworld import Episode, Experiment, Location, Step

    arena_path, log = recorded
    _, _, world = _world(arena_path)
    tracks = read_tracks([log], world)[:5]
    csv = tmp_path / "t.csv"
    csv.write_text(tracks_to_csv(tracks))
    again = read_tracks([csv], world, step_s=1.0)
    for a, b in zip(tracks, again):
        assert a.prey.tolist() == b.prey.tolist() and a.predator.tolist() == b.predator.tolist()

    experiment = Experiment(occlusions="21_05", world_configuration_name="hexagonal", world_implementation_name="canonical")
    for t in tracks:
        episode = Episode()
        for s in range(len(t)):
            for agent, cell in (("prey", t.prey[s]), ("predator", t.predator[s])):
                x, y = world.canonical[int(cell)]
                episode.trajectories.append(Step(time_stamp=0.144 * s, agent_name=agent, frame=s, location=Location(float(x), float(y))))
        experiment.episodes.append(episode)
    path = tmp_path / "experiment.json"
    experiment.save(str(path))
    lab = read_tracks([path], world, step_s=0.144)
    for a, b in zip(tracks, lab):
        assert a.prey.tolist() == b.prey.tolist() and a.predator.tolist() == b.predator.tolist()


@pytest.mark.parametrize("content, message", [
    ('{"type":"run"}\n{"type":"step","episode":0,"ste', ":2: not a JSON record"),
    ('{"type":"run","arena":{"world_key":"0000","name":"other","radius":10}}\n', "the log is of another world: world key 0000"),
    ('{"type":"run"}\n{"type":"step","episode":0,"step":0,"prey":0,"predator":9999}\n', "cell 9999 is off the arena"),
    ('{"type":"run"}\n{"type":"step","episode":0,"step":0,"prey":0,"predator":5}\n'
     '{"type":"step","episode":0,"step":2,"prey":1,"predator":5}\n', "out of order"),
])
def test_bad_logs_are_refused_with_file_and_line(recorded, tmp_path, content, message):
    arena_path, _ = recorded
    _, _, world = _world(arena_path)
    path = tmp_path / "bad.jsonl"
    path.write_text(content)
    with pytest.raises(InputError, match=message):
        read_tracks([path], world)


@pytest.mark.parametrize("name, content, message", [
    ("a.csv", "episode,time,cell\n0,0,5\n", "missing column\\(s\\) agent"),
    ("b.csv", "episode,time,agent,x,y\n0,0,prey,9.0,9.0\n0,0,predator,0,0\n0,1,prey,0,0\n", "off the arena"),
    ("c.csv", "episode,time,agent,cell\n0,0,prey,5\n0,1,prey,6\n", "no predator track"),
    ("d.json", '{"episodes": [{"trajectories": [{"agent_name": "prey", "time_stamp": 0, "location": {"x": 0.5, "y": 0.5}}]}]}',
     "no predator track"),
])
def test_bad_timed_tracks_are_refused(recorded, tmp_path, name, content, message):
    arena_path, _ = recorded
    _, _, world = _world(arena_path)
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(InputError, match=message):
        read_tracks([path], world)


def test_the_command_writes_nothing_on_bad_input_and_a_model_on_good(recorded, tmp_path, capsys):
    arena_path, log = recorded
    out = tmp_path / "model.yaml"
    bad = tmp_path / "bad.jsonl"
    bad.write_text(log.read_text()[:-40])
    assert main(["fit", "predator", str(log), str(bad), "--arena", str(arena_path), "-o", str(out), "-q"]) == 2
    assert not out.exists()
    assert "bad.jsonl" in capsys.readouterr().err
    code = main(["fit", "predator", str(log), "--arena", str(arena_path), "-o", str(out), "-q", "--json",
                 "--speeds", "0.4", "--bootstrap", "10", "--particles", "64"])
    assert code in (0, None)
    report = json.loads(capsys.readouterr().out)
    assert report["estimates"]["targeting"]["value"] == "turn"
    arena = load_arena_with_model(arena_path, out.read_text())
    assert arena.model.predator.targeting == "turn"
    assert np.isfinite(report["loglik"])


def test_mismatch_pairs_episodes_and_the_shortest_path_ignores_the_model(recorded, tmp_path):
    from hexplan.components import Budget
    from hexplan.fitting.mismatch import mismatch_spec, mismatch_table
    from hexplan.sweep import make_executor, read_results, run_sweep

    arena_path, _ = recorded
    spec = mismatch_spec(arena_path, ["shortest-path"], [Budget(branches=1)], 6, seed=2)
    assert spec.common_seeds and spec.variants[0].name == "truth" and len(spec.variants) == 8
    executor = make_executor("local", {"workers": 0}, None)
    try:
        run_sweep(spec, executor, tmp_path / "mm.jsonl")
    finally:
        executor.close()
    rows = mismatch_table(read_results(tmp_path / "mm.jsonl")[2])
    assert len(rows) == 7 and all(r["episodes"] == 6 for r in rows)
    assert all(r["difference"] == 0 and r["only_truth"] == r["only_error"] == 0 for r in rows)
