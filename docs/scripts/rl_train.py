"""Train a masked PPO on hexplan/Arena-v0 within a wall-clock budget; log survival as it learns.

    python docs/scripts/rl_train.py 21_05.yaml --rules paper --minutes 10 --out docs/results/rl-21_05-paper

writes ``OUT.jsonl`` (one record per evaluation, plus the baselines and the run's settings) and
``OUT.zip`` (the final model, playable with ``hexplan run ARENA --planner policy --set
plugins.policy.path=OUT.zip``). Every evaluation plays the same 200 episodes, episodes 0-199 of
``hexplan run --seed 2026`` (the env replays them exactly), with the policy's most probable action;
the baselines (shortest path, TLPPO at 100 branches) are played on those same episodes. Training
episodes come from other run seeds. Needs the ``rl`` extra; torch runs on one thread.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def evaluate(model, arena: str, rules: str, episodes: int, seed: int) -> dict:
    from hexplan.gym import ArenaEnv, CellFeatures

    env = CellFeatures(ArenaEnv(arena, rules=rules))
    counts = {"goal": 0, "capture": 0, "timeout": 0}
    steps = 0
    for index in range(episodes):
        x, _ = env.reset(seed=seed, options={"episode": index})
        done = False
        while not done:
            action, _ = model.predict(x, deterministic=True, action_masks=env.action_masks())
            x, _, terminated, truncated, info = env.step(int(action))
            done = terminated or truncated
            steps += 1
        counts[info["outcome"]] += 1
    return {"survival": counts["goal"] / episodes, **counts, "steps_mean": steps / episodes}


def baselines(arena: str, rules: str, episodes: int, seed: int) -> list[dict]:
    from hexplan.agent import run_episodes, summarize

    out = []
    for planner, branches in (("shortest-path", 1), ("tlppo", 100)):
        s = summarize(run_episodes(arena, planner, branches, seed, episodes, overrides=[("rules", rules)]))
        out.append({"type": "baseline", "planner": planner, "branches": branches, "survival": s["survival"],
                    "interval": s["interval"], "captures": s["captures"], "timeouts": s["timeouts"]})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("arena")
    parser.add_argument("--rules", required=True, choices=["paper", "cellworld-2022"])
    parser.add_argument("--minutes", type=float, default=10.0, help="wall-clock training budget")
    parser.add_argument("--out", required=True, help="output stem: OUT.jsonl and OUT.zip")
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--eval-every", type=int, default=40_000, help="env steps between evaluations")
    parser.add_argument("--eval-episodes", type=int, default=200)
    parser.add_argument("--eval-seed", type=int, default=2026)
    parser.add_argument("--seed", type=int, default=1, help="training seed (env run seeds 1000*seed + i)")
    parser.add_argument("--net", default="64,64", help="hidden layers of the policy and value networks")
    args = parser.parse_args()

    import torch
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv

    from hexplan.gym import ArenaEnv, CellFeatures

    torch.set_num_threads(1)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    log = open(out.with_suffix(".jsonl"), "w", encoding="utf-8")

    def write(record: dict) -> None:
        log.write(json.dumps(record) + "\n")
        log.flush()

    def make(i: int):
        def build():
            env = CellFeatures(ArenaEnv(args.arena, rules=args.rules))
            env.reset(seed=1000 * args.seed + i)
            return env
        return build

    net = [int(x) for x in args.net.split(",") if x]
    venv = DummyVecEnv([make(i) for i in range(args.envs)])
    model = MaskablePPO("MlpPolicy", venv, n_steps=256, batch_size=256, n_epochs=4, learning_rate=3e-4, gamma=0.99,
                        ent_coef=0.01, seed=args.seed, device="cpu", policy_kwargs={"net_arch": net}, verbose=0)
    write({"type": "run", "arena": args.arena, "rules": args.rules, "minutes": args.minutes, "algorithm": "MaskablePPO",
           "net_arch": net, "envs": args.envs, "n_steps": 256, "batch_size": 256, "n_epochs": 4, "learning_rate": 3e-4,
           "gamma": 0.99, "ent_coef": 0.01, "observation": "CellFeatures", "eval_episodes": args.eval_episodes,
           "eval_seed": args.eval_seed, "seed": args.seed, "torch_threads": 1})
    for record in baselines(args.arena, args.rules, args.eval_episodes, args.eval_seed):
        write(record)

    class Progress(BaseCallback):
        def __init__(self):
            super().__init__()
            self.episodes = 0
            self.started = time.perf_counter()
            self.train_s = 0.0
            self.next_eval = 0
            self.mark = time.perf_counter()

        def _evaluate(self) -> None:
            self.train_s += time.perf_counter() - self.mark
            result = evaluate(self.model, args.arena, args.rules, args.eval_episodes, args.eval_seed)
            write({"type": "eval", "env_steps": int(self.num_timesteps), "train_episodes": self.episodes,
                   "train_s": round(self.train_s, 1), **result})
            print(f"{self.num_timesteps:>9} steps {self.episodes:>7} episodes {self.train_s:7.0f} s  survival {result['survival']:.3f}",
                  flush=True)
            self.next_eval += args.eval_every
            self.mark = time.perf_counter()

        def _on_step(self) -> bool:
            self.episodes += int(np.sum(self.locals["dones"]))
            if self.num_timesteps >= self.next_eval:
                self._evaluate()
            return self.train_s + (time.perf_counter() - self.mark) < args.minutes * 60

        def _on_training_end(self) -> None:
            self._evaluate()

    model.learn(total_timesteps=10**9, callback=Progress())
    model.save(out.with_suffix(".zip"))
    log.close()


if __name__ == "__main__":
    main()
