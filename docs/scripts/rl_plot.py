"""Plot survival against environment steps and training episodes from rl_train.py's logs.

    python docs/scripts/rl_plot.py docs/results/rl-21_05-paper.jsonl docs/results/rl-21_05-cellworld-2022.jsonl \
        --out docs/figures/rl-21_05.png

One row per log (rule preset): the learned policy's survival on the 200 evaluation episodes (95%
Wilson band) against env steps (left) and training episodes (right), with shortest path and TLPPO at
100 branches on the same episodes as horizontal lines.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def read(path: Path) -> tuple[dict, list[dict], list[dict]]:
    records = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
    run = next(r for r in records if r["type"] == "run")
    return run, [r for r in records if r["type"] == "baseline"], [r for r in records if r["type"] == "eval"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hexplan.stats import wilson_interval

    fig, axes = plt.subplots(len(args.logs), 2, figsize=(11, 3.6 * len(args.logs)), squeeze=False)
    for row, path in zip(axes, args.logs):
        run, base, evals = read(path)
        n = run["eval_episodes"]
        bands = np.array([wilson_interval(e["goal"], n, 0.95) for e in evals])
        surv = np.array([e["survival"] for e in evals])
        for ax, key, label in ((row[0], "env_steps", "environment steps"), (row[1], "train_episodes", "training episodes")):
            x = np.array([e[key] for e in evals])
            ax.fill_between(x, bands[:, 0], bands[:, 1], color="#1d4ed8", alpha=0.15, lw=0)
            ax.plot(x, surv, "-o", ms=2.5, color="#1d4ed8", label=f"masked PPO, MLP {run['net_arch']}")
            for b, colour in zip(base, ("#6b7280", "#dc2626")):
                name = "shortest path" if b["planner"] == "shortest-path" else f"TLPPO, {b['branches']} branches"
                ax.axhline(b["survival"], color=colour, ls="--", lw=1.2, label=f"{name}: {b['survival']:.3f}")
                ax.axhspan(b["interval"][0], b["interval"][1], color=colour, alpha=0.08, lw=0)
            ax.set_xlabel(label)
            ax.set_ylabel("survival (200 episodes)")
            ax.set_ylim(0, 1.02)
            ax.grid(alpha=0.3)
            ax.set_title(f"21_05, rules {run['rules']}: {run['minutes']:g} min of training, 1 thread", fontsize=9)
        row[0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)


if __name__ == "__main__":
    main()
