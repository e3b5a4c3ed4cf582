"""The gymnasium environment hexplan/Arena-v0: the checkers, seeds, and the same episodes as ``hexplan run``."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import gymnasium  # noqa: E402  (a dev dependency: the whole file needs it)
from gymnasium.utils.env_checker import check_env  # noqa: E402

from hexplan.agent import episode_seed  # noqa: E402
from hexplan.cli import main  # noqa: E402
from hexplan.errors import ConfigError, UnknownComponent  # noqa: E402
from hexplan.gym import ENV_ID, ArenaEnv, CellFeatures  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
ARENA = str(REPO / "arenas" / "cluttered.yaml")
PRESETS = ("paper", "cellworld-2022")


@pytest.fixture(scope="module", params=PRESETS)
def env(request):
    # made through gymnasium.make so that the checker also tries the render modes the spec declares
    return gymnasium.make(ENV_ID, arena=ARENA, rules=request.param).unwrapped


def direction(world, prey: int, cell: int) -> int:
    """The action that moves the prey from ``prey`` to ``cell``."""
    if cell == prey:
        return 6
    return int(np.flatnonzero(world.neighbours[prey] == cell)[0])


def read_log(path: Path):
    records = [json.loads(line) for line in path.read_text().splitlines()]
    episodes: dict[int, dict] = {}
    for r in records[1:]:
        e = episodes.setdefault(r["episode"], {"steps": [], "end": None})
        if r["type"] == "step":
            e["steps"].append(r)
        elif r["type"] == "end":
            e["end"] = r
    return records[0], episodes


def replay(log: Path, rules: str, action_of=None) -> int:
    """Play the log's episodes in the env with the log's decisions; assert every step matches. Steps checked."""
    header, episodes = read_log(log)
    env = ArenaEnv(ARENA, rules=rules)
    world = env.problem.world
    checked = 0
    for index, ep in sorted(episodes.items()):
        obs, info = env.reset(seed=header["seed"], options={"episode": index})
        assert info["episode_seed"] == ep["end"]["seed"] == episode_seed(header["seed"], index)
        total = 0.0
        for rec in ep["steps"]:
            assert (int(env.rows.steps[0]), int(obs["prey"]), int(obs["predator"]), int(env.rows.state[0, 0])) == \
                   (rec["step"], rec["prey"], rec["seen"], rec["predator"]), f"episode {index} step {rec['step']}"
            action = direction(world, rec["prey"], rec["decision"])
            if action_of is not None:
                assert action_of(obs, env.action_masks()) == rec["info"]["action"]
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            checked += 1
        end = ep["end"]
        assert env.outcome == end["outcome"]
        assert (int(env.rows.steps[0]), int(obs["prey"]), int(env.rows.state[0, 0])) == (end["steps"], end["prey"], end["predator"])
        assert terminated == (end["outcome"] in ("goal", "capture")) and truncated == (end["outcome"] == "timeout")
        rw = env.problem.rewards
        expected = rw.step * end["steps"] + {"goal": rw.goal, "capture": rw.capture, "timeout": 0.0}[end["outcome"]]
        assert total == pytest.approx(expected)
    return checked


@pytest.mark.parametrize("rules", PRESETS)
def test_the_env_replays_hexplan_run_step_for_step(tmp_path, rules):
    # shortest-path reaches the goal or is caught; the scripted wanderer also times out
    log = tmp_path / "sp.jsonl"
    assert main(["run", ARENA, "-p", "shortest-path", "--seed", "11", "-n", "6", "--set", f"rules={rules}", "--log", str(log), "-q"]) == 0
    assert replay(log, rules) > 0
    log = tmp_path / "wander.jsonl"
    assert main(["run", ARENA, "-p", "policy", "--seed", "4", "-n", "5", "--first-episode", "2", "--set", f"rules={rules}",
                 "--set", "plugins.policy.path=gym_scripted:wander", "--set", "episode.max_steps=60", "--log", str(log), "-q"]) == 0
    import gym_scripted

    header, episodes = read_log(log)
    outcomes = {ep["end"]["outcome"] for ep in episodes.values()}
    assert "timeout" in outcomes or "capture" in outcomes
    assert replay_with_overrides(log, rules, gym_scripted.wander) > 0


def replay_with_overrides(log: Path, rules: str, policy) -> int:
    """As :func:`replay`, for a run with ``episode.max_steps=60``: the env takes the same override."""
    header, episodes = read_log(log)
    env = ArenaEnv(ARENA, rules=rules, overrides=["episode.max_steps=60"])
    assert env.observation_space["since_seen"].n == 62
    checked = 0
    for index, ep in sorted(episodes.items()):
        obs, _ = env.reset(seed=header["seed"], options={"episode": index})
        for rec in ep["steps"]:
            assert (int(obs["prey"]), int(obs["predator"]), int(env.rows.state[0, 0])) == (rec["prey"], rec["seen"], rec["predator"])
            action = policy(obs, env.action_masks())
            assert action == rec["info"]["action"]
            obs, *_ = env.step(action)
            checked += 1
        assert env.outcome == ep["end"]["outcome"] and int(env.rows.steps[0]) == ep["end"]["steps"]
    return checked


def test_gymnasium_checker_passes(env):
    check_env(env)


def test_gymnasium_checker_passes_with_a_belief_and_rendering():
    env = gymnasium.make(ENV_ID, arena=ARENA, belief="occupancy", render_mode="rgb_array")
    check_env(env.unwrapped)


def test_stable_baselines3_checker_passes(env):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker", reason="stable-baselines3 (the rl extra) is not installed")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_checker.check_env(env, warn=True)
    # the cell observation's -1 ("none") needs start=-1, which SB3 networks cannot one-hot: CellFeatures is for them
    assert all("non-zero start" in str(w.message) for w in caught), [str(w.message) for w in caught]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(CellFeatures(ArenaEnv(ARENA)), warn=True)


def test_make_by_id_and_the_entry_point():
    env = gymnasium.make(ENV_ID, arena=ARENA, rules="cellworld-2022", overrides={"predator.speed": 0.5})
    assert env.unwrapped.problem.arena.rules == "cellworld-2022"
    assert env.unwrapped.problem.arena.predator.speed == 0.5
    from importlib.metadata import entry_points

    (ep,) = [e for e in entry_points(group="gymnasium.envs") if e.name == "hexplan"]
    del gymnasium.registry[ENV_ID]
    ep.load()()
    assert ENV_ID in gymnasium.registry


def test_make_needs_no_import_statement(tmp_path):
    code = (f"import gymnasium; env = gymnasium.make('hexplan.gym:{ENV_ID}', arena={ARENA!r}); "
            "obs, info = env.reset(seed=1); print(int(obs['prey']), info['episode_seed'])")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    prey, seed = done.stdout.split()
    assert int(seed) == episode_seed(1, 0)


def test_seeds_walk_through_the_episodes_of_a_run():
    env = ArenaEnv(ARENA)
    firsts = []
    for _ in range(3):
        env.reset(seed=9)
        firsts.append(tuple(env.rows.state[0]))
    assert len(set(firsts)) == 1
    _, info0 = env.reset(seed=9)
    _, info1 = env.reset()
    _, info2 = env.reset()
    assert [info0["episode"], info1["episode"], info2["episode"]] == [0, 1, 2]
    assert info2["episode_seed"] == episode_seed(9, 2)
    spawn2 = tuple(env.rows.state[0])
    env.reset(seed=9, options={"episode": 2})
    assert tuple(env.rows.state[0]) == spawn2
    spawns = {tuple(env.reset(seed=s)[0].values()) + tuple(env.rows.state[0]) for s in range(20)}
    assert len(spawns) > 5  # different seeds, different spawns


def test_masks_walls_and_the_observation_space():
    env = ArenaEnv(ARENA)
    obs, _ = env.reset(seed=0)
    mask = env.action_masks()
    assert mask.dtype == bool and mask.shape == (7,) and mask[6]
    world = env.problem.world
    assert list(mask[:6]) == list(world.neighbours[int(obs["prey"])] >= 0)
    blocked = int(np.flatnonzero(~mask)[0])  # the start is a corner: some directions are off the grid
    before = int(obs["prey"])
    obs, reward, *_ , info = env.step(blocked)
    assert info["invalid_action"] and int(obs["prey"]) == before
    assert reward == env.problem.rewards.step or info.get("outcome") == "capture"
    assert obs in env.observation_space


def test_belief_observation_is_the_filters():
    env = ArenaEnv(ARENA, belief="occupancy")
    obs, _ = env.reset(seed=3)
    assert obs["belief"].shape == (env.problem.world.size,) and obs["belief"].dtype == np.float32
    assert float(obs["belief"].sum()) == pytest.approx(1.0, abs=1e-4)
    free = np.asarray(env.problem.world.free)
    assert float(obs["belief"][~free].sum()) == 0.0
    obs, *_ = env.step(6)
    assert obs["belief"].sum() <= 1.0 + 1e-4


def test_a_policy_with_a_belief_plays_in_hexplan_run(tmp_path, capsys):
    assert main(["run", ARENA, "-p", "policy", "--filter", "occupancy", "-n", "2", "--json", "-q",
                 "--set", "plugins.policy.path=gym_scripted:with_belief", "--set", "plugins.policy.belief=true"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["episodes"] == 2


def test_render_draws_frames():
    env = ArenaEnv(ARENA, render_mode="rgb_array")
    env.reset(seed=2)
    first = env.render()
    for _ in range(5):
        env.step(int(np.flatnonzero(env.action_masks())[0]))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape == first.shape and not np.array_equal(frame, first)
    assert ArenaEnv(ARENA).render() is None


def test_cell_features_are_one_hot():
    env = CellFeatures(ArenaEnv(ARENA))
    x, _ = env.reset(seed=1)
    n = env.unwrapped.problem.world.size
    assert x.shape == env.observation_space.shape == (3 * n + 2,)
    raw = env.unwrapped._obs()
    assert x[int(raw["prey"])] == 1.0 and x[:n].sum() == 1.0
    assert x[n:2 * n].sum() == (1.0 if raw["predator"] >= 0 else 0.0)
    assert env.action_masks().shape == (7,)


def test_bad_arguments_are_clear_errors():
    with pytest.raises(ConfigError):
        ArenaEnv(ARENA, overrides=["predator.speed=fast"])
    with pytest.raises(ConfigError):
        ArenaEnv(ARENA, rules="no-such-preset")
    with pytest.raises(UnknownComponent):
        ArenaEnv(ARENA, belief="no-such-filter")
    with pytest.raises(ValueError):
        ArenaEnv(ARENA, render_mode="human")
    with pytest.raises(gymnasium.error.ResetNeeded):
        ArenaEnv(ARENA).step(6)


def test_stepping_past_the_end_needs_a_reset():
    env = ArenaEnv(ARENA, overrides={"episode.max_steps": 3})
    env.reset(seed=0)
    ends = [env.step(6)[3] for _ in range(3)]
    assert ends == [False, False, True] and env.outcome == "timeout"  # the predator spawns far from the start
    with pytest.raises(gymnasium.error.ResetNeeded, match="the episode ended"):
        env.step(6)
    env.reset()
    env.step(6)


def test_the_features_wrapper_passes_gymnasiums_checker_around_a_made_env():
    # CellFeatures did not record its constructor arguments, and gymnasium's checker asks a wrapper for them
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the checker warns that the env is wrapped: it checks it all the same
        check_env(CellFeatures(gymnasium.make(ENV_ID, arena=ARENA)))
