"""Scoring trajectories against planners (``hexplan score``; issue 22, items 1 and 2, and bad input)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from hexplan.agent import run_episodes
from hexplan.arena import load_arena
from hexplan.assemble import make_problem
from hexplan.cli import main
from hexplan.fitting import TrackWorld, read_tracks
from hexplan.fitting.tracks import tracks_to_csv
from hexplan.scoring import compare, score_tracks
from hexplan.scoring.score import legal_moves

ARENA = "name: t-21_05\nrules: cellworld-2022\nlayout: {radius: 6}\nobstacles: [20, 21, 40, 41, 60, 75, 76]\n"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A small arena and logs of 4 episodes each of the shortest path and of TLPPO at 30 branches."""
    folder = tmp_path_factory.mktemp("score")
    arena = folder / "arena.yaml"
    arena.write_text(ARENA)
    logs = {}
    for planner, budget in (("shortest-path", 1), ("tlppo", 30)):
        logs[planner] = folder / f"{planner}.jsonl"
        run_episodes(arena, planner, budget, seed=2, episodes=4, log=logs[planner])
    return arena, logs


def _tracks(arena_path, log):
    arena = load_arena(arena_path)
    return arena, read_tracks([log], TrackWorld.of(make_problem(arena, side="world")))


def test_the_shortest_path_gives_its_own_moves_all_its_decisions(recorded):
    arena_path, logs = recorded
    arena, tracks = _tracks(arena_path, logs["shortest-path"])
    k, alpha = 6, 0.1
    result = score_tracks(arena, tracks, "shortest-path", 1, repeats=k, alpha=alpha, bootstrap=50)
    assert result.steps == sum(len(t) - 1 for t in tracks) and result.skipped == 0
    for ts in result.tracks:
        m = (ts.moves >= 0).sum(axis=1)
        taken = ts.counts[np.arange(ts.scored), np.argmax(ts.moves == ts.moved[:, None], axis=1)]
        assert (taken == k).all()  # every repetition chose the move the log recorded
        np.testing.assert_allclose(ts.p, (k + alpha) / (k + alpha * m))
        assert (ts.mode == ts.moved).all() and ts.departures().size == 0
    assert np.exp(result.per_step) > 0.9
    lo, hi = result.interval
    assert lo <= result.per_step <= hi


def test_a_planners_own_trajectory_scores_higher_under_it(recorded):
    arena_path, logs = recorded
    arena, tracks = _tracks(arena_path, logs["tlppo"])
    own = score_tracks(arena, tracks, "tlppo", 30, repeats=5, bootstrap=200)
    other = score_tracks(arena, tracks, "shortest-path", 1, repeats=5, bootstrap=200)
    assert own.per_step > other.per_step
    rows = compare([other, own])
    assert [r["label"] for r in rows] == ["tlppo@30", "shortest-path@1"]
    assert rows[1]["vs_best"] == pytest.approx(other.per_step - own.per_step)
    # and the other way round: the shortest path's trajectory is best explained by the shortest path
    arena, sp = _tracks(arena_path, logs["shortest-path"])
    assert score_tracks(arena, sp, "shortest-path", 1, repeats=5).per_step > score_tracks(arena, sp, "tlppo", 30, repeats=5).per_step


def test_scores_repeat_from_the_seed_and_use_only_what_the_prey_saw(recorded):
    arena_path, logs = recorded
    arena, tracks = _tracks(arena_path, logs["tlppo"])
    a = score_tracks(arena, tracks[:2], "tlppo", 30, repeats=4, seed=7, bootstrap=20)
    b = score_tracks(arena, tracks[:2], "tlppo", 30, repeats=4, seed=7, bootstrap=20)
    assert [t.counts.tolist() for t in a.tracks] == [t.counts.tolist() for t in b.tracks]
    assert a.interval == b.interval
    # move the predator wherever the prey did not see it: nothing the scorer knows changes
    free = np.flatnonzero(TrackWorld.of(make_problem(arena, side="world")).free)
    moved = [dataclasses.replace(t, predator=np.where(t.seen, t.predator, free[-1]).astype(np.int32)) for t in tracks[:2]]
    c = score_tracks(arena, moved, "tlppo", 30, repeats=4, seed=7, bootstrap=20)
    assert [t.counts.tolist() for t in c.tracks] == [t.counts.tolist() for t in a.tracks]
    d = score_tracks(arena, tracks[:2], "tlppo", 30, repeats=4, seed=8, bootstrap=20)
    assert [t.counts.tolist() for t in d.tracks] != [t.counts.tolist() for t in a.tracks]


def test_a_move_that_is_not_legal_is_counted_not_scored(recorded, tmp_path):
    arena_path, logs = recorded
    arena, tracks = _tracks(arena_path, logs["shortest-path"])
    t = tracks[0]
    world = make_problem(arena).world
    far = int(t.prey[3])
    assert far not in legal_moves(world, int(t.prey[0])).tolist()
    jumped = dataclasses.replace(t, prey=np.concatenate(([t.prey[0]], t.prey[3:])).astype(np.int32),
                                 predator=np.concatenate(([t.predator[0]], t.predator[3:])).astype(np.int32),
                                 seen=np.concatenate(([t.seen[0]], t.seen[3:])))
    result = score_tracks(arena, [jumped], "shortest-path", 1, repeats=2, bootstrap=10)
    assert result.skipped == 1 and result.steps == len(jumped) - 2
    assert result.tracks[0].step[0] == 1 and result.notes


def test_score_command_table_json_and_out(recorded, tmp_path, capsys):
    arena_path, logs = recorded
    out = tmp_path / "score.json"
    code = main(["score", str(logs["tlppo"]), "-p", "tlppo", "-p", "shortest-path@1", "-b", "30", "--repeats", "3", "--bootstrap", "50",
                 "-q", "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0
    assert "| tlppo | 30 |" in text and "| shortest-path | 1 |" in text
    report = json.loads(out.read_text())
    assert [r["label"] for r in report["rows"]] == ["tlppo@30", "shortest-path@1"]
    steps = report["results"][0]["per_track"][0]["steps"]
    assert len(steps["p"]) == len(steps["moves"]) == len(steps["counts"]) and all(sum(c) == 3 for c in steps["counts"])
    # the same scores from a CSV of the same tracks (--arena given: CSV names no arena)
    arena, tracks = _tracks(arena_path, logs["tlppo"])
    csv = tmp_path / "tracks.csv"
    csv.write_text(tracks_to_csv(tracks))
    code = main(["score", str(csv), "--arena", str(arena_path), "--step-s", "1", "-p", "tlppo", "-b", "30", "--repeats", "3",
                 "--bootstrap", "50", "-q", "--json"])
    again = json.loads(capsys.readouterr().out)
    assert code == 0 and again["rows"][0]["loglik"] == pytest.approx(report["rows"][0]["loglik"])


@pytest.mark.parametrize("args, message", [
    (["-p", "nope"], "unknown planner 'nope'"),
    (["-p", "tlppo", "-b", "0"], "'0' is not a positive whole number"),
    (["-p", "tlppo", "--alpha", "0"], "--alpha must be a finite number > 0"),
    (["-p", "tlppo", "--alpha", "inf"], "--alpha must be a finite number > 0"),
    (["-p", "tlppo@"], "expected planner@budget"),
])
def test_bad_options_exit_2_and_write_nothing(recorded, tmp_path, capsys, args, message):
    _, logs = recorded
    out = tmp_path / "score.json"
    assert main(["score", str(logs["shortest-path"]), *args, "-q", "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_bad_trajectories_name_file_and_line(recorded, tmp_path, capsys):
    arena_path, logs = recorded
    out = tmp_path / "score.json"
    cut = tmp_path / "cut.jsonl"
    lines = logs["shortest-path"].read_text().splitlines()
    cut.write_text("\n".join(lines[:5]) + "\n" + lines[5][:30] + "\n")
    assert main(["score", str(cut), "-p", "shortest-path", "-q", "--out", str(out)]) == 2
    assert f"{cut}:6: not a JSON record" in capsys.readouterr().err
    csv = tmp_path / "t.csv"
    csv.write_text("episode,time,agent,cell\n0,0,prey,0\n0,0,predator,20\n")
    assert main(["score", str(csv), "--arena", str(arena_path), "-p", "shortest-path", "-q", "--out", str(out)]) == 2
    assert f"{csv}:3: cell 20 is an obstacle" in capsys.readouterr().err
    assert main(["score", str(csv), "-p", "shortest-path", "-q"]) == 2
    assert "give the arena with --arena" in capsys.readouterr().err
    assert not out.exists()


# -- behaviour (item 3) and recovery (item 4) ---------------------------------------------------------

def test_behaviour_measures_of_a_track_drawn_by_hand(recorded):
    from hexplan.fitting import Track
    from hexplan.scoring.behaviour import measure, summarise

    arena_path, _ = recorded
    arena = load_arena(arena_path)
    world = make_problem(arena).world
    s = int(world.start)
    a = int(world.next_hop[s, world.goal])
    b = int(world.next_hop[a, world.goal])
    far = int(world.goal)
    prey = np.array([s, a, a, b], np.int32)
    predator = np.full(4, far, np.int32)
    seen = np.array([bool(world.visible[c, far]) for c in prey])
    m = measure(Track("hand", prey, predator, seen, "capture"), world)
    assert (m.steps, m.hops, m.waits, m.wait_cells, m.longest_wait, m.shortest) == (3, 2, 1, [a], 1, 2)
    assert m.detour == 1.0 and m.survived is False
    assert m.seen == pytest.approx(seen.mean())
    assert m.sighting_hops == [int(world.distance[c, far]) for c in prey[seen]]
    lppo = set(np.asarray(world.lppo).tolist()) - {s, int(world.goal)}
    assert m.lppo_steps == sum(int(c) in lppo for c in prey)
    unknown = measure(Track("hand", prey, predator, seen, ""), world)
    assert unknown.survived is None  # the file does not say and the track does not end on the goal
    summary = summarise("set", [m, unknown])
    assert (summary.known, summary.survived, summary.wait_cells) == (1, 0, [(a, 2)])


def test_behaviour_command_departures_table_and_map(recorded, tmp_path, capsys):
    arena_path, logs = recorded
    png = tmp_path / "departures.png"
    code = main(["behaviour", str(logs["tlppo"]), str(logs["shortest-path"]), "-p", "shortest-path", "--repeats", "2",
                 "--plot", str(png), "-q", "--json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0
    tl, sp = report["sets"]
    assert sp["survival_known"] == 4 and tl["tracks"] == 4
    assert sp["departures"]["departures"] == 0  # the shortest path never departs from itself
    assert tl["departures"]["departures"] == len(report["departures"][0]) > 0
    assert all(d["moved"] != d["planner"] for d in report["departures"][0])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    assert main(["behaviour", str(logs["tlppo"]), "--plot", str(tmp_path / "x.png"), "-q"]) == 2
    assert "give --planner" in capsys.readouterr().err and not (tmp_path / "x.png").exists()


def test_recovery_finds_the_generators_of_a_small_case(recorded, capsys):
    _, logs = recorded
    code = main(["bench", "recovery", str(logs["tlppo"]), str(logs["shortest-path"]), "-n", "2,4", "--repeats", "3", "-q", "--json"])
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert code == 0
    assert [(r["episodes"], r["generator"], r["datasets"]) for r in rows] == \
        [(2, "tlppo@30", 2), (2, "shortest-path@1", 2), (4, "tlppo@30", 1), (4, "shortest-path@1", 1)]
    by = {(r["episodes"], r["generator"]): r for r in rows}
    assert by[4, "shortest-path@1"]["recovered_episodes"] == 1.0 and by[4, "shortest-path@1"]["pooled_recovered"] == 1.0
    assert by[4, "tlppo@30"]["pooled_recovered"] == 1.0
    assert by[4, "tlppo@30"]["wins"]["tlppo@30"] + by[4, "tlppo@30"]["wins"]["shortest-path@1"] == pytest.approx(1.0)
    assert main(["bench", "recovery", str(logs["tlppo"]), "-n", "5", "-q"]) == 2
    assert "fewer episodes" in capsys.readouterr().err
