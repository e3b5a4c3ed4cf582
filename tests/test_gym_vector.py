"""The batched environment: each row plays the episodes one ArenaEnv would, with next-step autoreset."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium
import numpy as np
import pytest

from hexplan.gym import ENV_ID, ArenaEnv, ArenaVectorEnv

ARENA = str(Path(__file__).resolve().parents[1] / "arenas" / "cluttered.yaml")


@pytest.mark.parametrize("rules", ["paper", "cellworld-2022"])
def test_rows_play_what_single_envs_play(rules):
    n, steps = 5, 300
    vec = ArenaVectorEnv(n, ARENA, rules=rules, overrides={"episode.max_steps": 40})
    singles = [ArenaEnv(ARENA, rules=rules, overrides={"episode.max_steps": 40}) for _ in range(n)]
    obs, info = vec.reset(seed=100)
    firsts = [s.reset(seed=100 + i) for i, s in enumerate(singles)]
    assert list(info["episode_seed"]) == [f[1]["episode_seed"] for f in firsts]
    for key in obs:
        assert list(obs[key]) == [int(f[0][key]) for f in firsts]
    rng = np.random.default_rng(0)
    pending = [False] * n
    endings = 0
    for _ in range(steps):
        masks = vec.action_masks()
        assert masks.shape == (n, 7)
        actions = np.array([rng.choice(np.flatnonzero(m)) for m in masks])
        obs, rewards, terminated, truncated, info = vec.step(actions)
        for i, env in enumerate(singles):
            assert list(masks[i]) == list(env.action_masks())
            if pending[i]:  # the row restarts: reward 0, no ending, the action ignored
                o, inf = env.reset()
                r, term, trunc = 0.0, False, False
                assert info["_episode_seed"][i] and info["episode_seed"][i] == inf["episode_seed"]
            else:
                o, r, term, trunc, _ = env.step(int(actions[i]))
            assert {k: int(v[i]) for k, v in obs.items()} == {k: int(v) for k, v in o.items()}
            assert (rewards[i], bool(terminated[i]), bool(truncated[i])) == (pytest.approx(r), term, trunc)
            pending[i] = term or trunc
            endings += term or trunc
        assert obs in vec.observation_space
    assert endings >= n  # episodes ended and rows restarted throughout


def test_make_vec_and_seed_lists():
    vec = gymnasium.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", arena=ARENA)
    assert vec.num_envs == 3 and vec.single_action_space.n == 7
    _, a = vec.reset(seed=[7, 8, 9])
    _, b = vec.reset(seed=7)
    assert list(a["episode_seed"]) == list(b["episode_seed"])
    with pytest.raises(ValueError):
        vec.reset(seed=[1, 2])
    with pytest.raises(ValueError):
        ArenaVectorEnv(2, ARENA, belief="occupancy")


def test_the_bench_command_prints_every_case(capsys):
    from hexplan.cli import main

    assert main(["bench", "gym", "--arena", ARENA, "--steps", "200", "--envs", "8", "--repeats", "1", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    cases = [c["case"] for c in report["cases"]]
    assert cases == ["lockstep world", "ArenaEnv", "gymnasium.make", "ArenaVectorEnv x8"]
    assert all(c["best"] > 0 and c["median"] > 0 for c in report["cases"])
