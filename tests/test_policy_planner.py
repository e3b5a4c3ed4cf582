"""The ``policy`` planner: learned or scripted policies of hexplan/Arena-v0 playing in ``hexplan run``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hexplan.cli import main
from hexplan.gym import ArenaEnv, CellFeatures

ARENA = str(Path(__file__).resolve().parents[1] / "arenas" / "cluttered.yaml")


def run(capsys, *args: str) -> tuple[int, str, str]:
    status = main(["run", ARENA, "-p", "policy", "-q", *args])
    out = capsys.readouterr()
    return status, out.out, out.err


@pytest.mark.parametrize("setting, message", [
    ([], "needs --set plugins.policy.path"),
    (["--set", "plugins.policy.path=no_such_module_xyz:act"], "cannot import 'no_such_module_xyz'"),
    (["--set", "plugins.policy.path=gym_scripted:no_such_function"], "has no 'no_such_function'"),
    (["--set", "plugins.policy.path=/no/such/model.zip"], "no such file"),
    (["--set", "plugins.policy.path=just-a-name"], "neither a .zip model nor module:function"),
])
def test_bad_paths_are_input_errors(capsys, setting, message):
    status, _, err = run(capsys, "-n", "1", *setting)
    assert status == 2
    assert message in " ".join(err.split())


def test_a_file_that_is_not_a_model_is_an_input_error(capsys, tmp_path):
    pytest.importorskip("sb3_contrib", reason="sb3-contrib (the rl extra) is not installed")
    bogus = tmp_path / "bogus.zip"
    bogus.write_bytes(b"not a zip at all")
    status, _, err = run(capsys, "-n", "1", "--set", f"plugins.policy.path={bogus}")
    assert status == 2 and "is not a MaskablePPO model" in " ".join(err.split())


def test_a_scripted_policy_that_walks_into_walls_stays_put(capsys, tmp_path):
    log = tmp_path / "walls.jsonl"
    status, out, _ = run(capsys, "-n", "1", "--json", "--set", "plugins.policy.path=gym_scripted:into_walls",
                         "--set", "episode.max_steps=20", "--log", str(log))
    assert status == 0
    steps = [json.loads(line) for line in log.read_text().splitlines() if '"type":"step"' in line]
    assert steps and all(s["decision"] == s["prey"] for s in steps)
    assert json.loads(out)["episodes"] == 1


def test_a_stable_baselines3_model_plays_what_it_predicts(capsys, tmp_path):
    sb3_contrib = pytest.importorskip("sb3_contrib", reason="sb3-contrib (the rl extra) is not installed")
    import torch

    torch.set_num_threads(1)
    env = CellFeatures(ArenaEnv(ARENA))
    model = sb3_contrib.MaskablePPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0,
                                    policy_kwargs={"net_arch": [16]}, device="cpu")
    model.learn(64)  # a few updates: the policy is no longer uniform, and it is a saved trained model
    path = tmp_path / "tiny.zip"
    model.save(path)
    log = tmp_path / "tiny.jsonl"
    status, out, _ = run(capsys, "-n", "3", "--seed", "2", "--json", "--set", f"plugins.policy.path={path}",
                         "--set", "episode.max_steps=40", "--log", str(log))
    assert status == 0 and json.loads(out)["episodes"] == 3
    loaded = sb3_contrib.MaskablePPO.load(path, device="cpu")
    replay = CellFeatures(ArenaEnv(ARENA, overrides={"episode.max_steps": 40}))
    records = [json.loads(line) for line in log.read_text().splitlines()]
    checked = 0
    for episode in sorted({r["episode"] for r in records if r["type"] == "step"}):
        x, _ = replay.reset(seed=2, options={"episode": episode})
        for r in (r for r in records if r["type"] == "step" and r["episode"] == episode):
            action, _ = loaded.predict(x, deterministic=True, action_masks=replay.action_masks())
            assert int(action) == r["info"]["action"]
            assert int(replay.unwrapped.rows.prey[0]) == r["prey"]
            x, *_ = replay.step(int(action))
            checked += 1
    assert checked > 0


def test_a_policy_competes_in_a_sweep_like_any_planner(capsys, tmp_path):
    out = tmp_path / "sweep.jsonl"
    status = main(["sweep", ARENA, "-p", "policy", "-p", "shortest-path", "--budgets", "1", "-n", "4", "--seed", "3",
                   "--variant", "w:plugins.policy.path=gym_scripted:wander,episode.max_steps=40",
                   "--out", str(out), "--no-progress", "--json", "--workers", "1"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    rows = json.loads(captured.out)["rows"]
    assert sorted(r["planner"] for r in rows) == ["policy", "shortest-path"] and all(r["episodes"] == 4 for r in rows)
    from hexplan.sweep import read_results

    episodes = [r for r in read_results(out)[2] if r["planner"] == "policy"]
    point_seed = episodes[0]["point_seed"]
    assert main(["run", ARENA, "-p", "policy", "--seed", str(point_seed), "-n", "4", "--json", "-q",
                 "--set", "plugins.policy.path=gym_scripted:wander", "--set", "episode.max_steps=40"]) == 0
    replay = json.loads(capsys.readouterr().out)
    assert [r["outcome"] for r in replay["results"]] == [r["outcome"] for r in sorted(episodes, key=lambda r: r["index"])]


def test_a_model_trained_on_another_grid_is_refused_with_its_shapes(capsys, tmp_path):
    sb3_contrib = pytest.importorskip("sb3_contrib", reason="sb3-contrib (the rl extra) is not installed")
    small = tmp_path / "small.yaml"
    small.write_text("name: small\nlayout: {radius: 4}\nstart: [-8, 0]\ngoal: [8, 0]\n")
    model = sb3_contrib.MaskablePPO("MlpPolicy", CellFeatures(ArenaEnv(str(small))), n_steps=32, batch_size=32,
                                    policy_kwargs={"net_arch": [8]}, device="cpu")
    path = tmp_path / "small.zip"
    model.save(path)
    status, _, err = run(capsys, "-n", "1", "--set", f"plugins.policy.path={path}")
    message = " ".join(err.split())
    assert status == 2 and "expects observations of shape (185,)" in message and "trained on another arena" in message
