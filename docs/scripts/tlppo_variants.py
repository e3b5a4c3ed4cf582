"""TLPPO variants under the paper's rules: survival, intervals and steps, and a survival-vs-branches figure.

A diagnostic of docs/planners.md ("Why TLPPO falls short / variants"), not part of the CLI: it plays
episodes through :class:`hexplan.agent.Session` in this one process, one run after another, and
appends one JSON line per (variant, budget, seed) to a results file; reruns skip what the file has.

    python docs/scripts/tlppo_variants.py run 21_05.yaml --variant default --variant oracle \
        --budgets 100 --episodes 300 --seed 1 --out /tmp/tlppo-variants.jsonl
    python docs/scripts/tlppo_variants.py table /tmp/tlppo-variants.jsonl
    python docs/scripts/tlppo_variants.py plot /tmp/tlppo-variants.jsonl --out docs/figures/tlppo-variants.png

Every variant is a set of ``--set`` overrides (so ``hexplan run ARENA --planner tlppo --set ...``
replays it) and a belief: ``particle``, ``occupancy``, or ``oracle``. The oracle is a diagnostic
upper bound that only this script can build: its belief is the simulator's true predator state
(cell and destination), read from the lockstep world behind the ``sim`` transport, so every branch
of the search starts from the truth. It never exists in a normal run.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from hexplan.agent import Session, summarize
from hexplan.arena import load_arena, parse_overrides

# name: (belief, --set overrides on top of rules=paper). Every variant names the `prior` it was measured
# with, so that its command replays it whatever TLPPO's defaults are (`prior-0` was the default before
# this study; `prior-3` is the default now).
_OLD = ("plugins.tlppo.prior=0",)
VARIANTS: dict[str, tuple[str, tuple[str, ...]]] = {
    "prior-0": ("particle", _OLD),
    "oracle": ("oracle", _OLD),
    "occupancy": ("occupancy", _OLD),
    "visits": ("particle", (*_OLD, "plugins.tlppo.choose=visits")),
    "explore-5": ("particle", (*_OLD, "plugins.tlppo.exploration=5")),
    "horizon-50": ("particle", (*_OLD, "plugins.tlppo.horizon=50")),
    "rollout-options": ("particle", (*_OLD, "plugins.tlppo.rollout=options")),
    "options-visible": ("particle", (*_OLD, "plugins.tlppo.options=visible")),
    "k-8": ("particle", (*_OLD, "lppo.k=8")),
    "k-16": ("particle", (*_OLD, "lppo.k=16")),
    "eigenvector": ("particle", (*_OLD, "lppo.centrality=eigenvector")),
    "commit-2": ("particle", (*_OLD, "plugins.tlppo.commit=2")),
    "reuse-1": ("particle", (*_OLD, "plugins.tlppo.reuse=1")),
    "prior-1": ("particle", ("plugins.tlppo.prior=1",)),
    "prior-3": ("particle", ("plugins.tlppo.prior=3",)),
    "prior-10": ("particle", ("plugins.tlppo.prior=10",)),
    "prior-3-oracle": ("oracle", ("plugins.tlppo.prior=3",)),
    "prior-3-occupancy": ("occupancy", ("plugins.tlppo.prior=3",)),
    "prior-3-k-8": ("particle", ("plugins.tlppo.prior=3", "lppo.k=8")),
}
VARIANTS["default"] = VARIANTS["prior-0"]  # the name of the old default in the first results files

# how the tables name each arena's file (21_05.yaml: `hexplan import cellworld ... -o 21_05.yaml`)
ARENA_FILES = {"21_05": "21_05.yaml", "cluttered": "arenas/cluttered.yaml"}


class OracleBelief:
    """A belief that is the simulator's true predator state (a :class:`hexplan.BeliefFilter`).

    ``world`` is the :class:`hexplan.simulation.LockstepWorld` the episode is played in: samples are
    copies of its ``predator_state``, read at each call, so the belief is exact at every decision.
    """

    def __init__(self, world):
        self.world = world

    def reset(self, observation, rng) -> None:
        pass

    def update(self, observation, rng) -> None:
        pass

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        return np.repeat(self.world.predator_state[None, :], n, axis=0).astype(np.int32)

    def probabilities(self) -> np.ndarray:
        p = np.zeros(len(self.world.w.positions))
        p[int(self.world.predator_state[0])] = 1.0
        return p

    def summary(self) -> dict[str, Any]:
        return {"oracle": True, "map": int(self.world.predator_state[0]), "p_map": 1.0}


def session_for(arena_path: str, variant: str, budget: int, rules: str) -> Session:
    belief, sets = VARIANTS[variant]
    overrides = parse_overrides([f"rules={rules}", *sets])
    arena = load_arena(arena_path, overrides)
    session = Session(arena, "tlppo", budget, filter="particle" if belief == "oracle" else belief, overrides=overrides)
    if belief == "oracle":
        session.belief = OracleBelief(session.transport.world)
    return session


def command(arena_path: str, variant: str, budget: int, episodes: int, seed: int, rules: str) -> str:
    belief, sets = VARIANTS[variant]
    if belief == "oracle":
        return (f"python docs/scripts/tlppo_variants.py run {arena_path} --variant {variant} --budgets {budget} "
                f"--episodes {episodes} --seed {seed} --rules {rules}")
    parts = [f"hexplan run {arena_path} --planner tlppo --budget {budget} --episodes {episodes} --seed {seed}",
             f"--set rules={rules}", *(f"--set {s}" for s in sets)]
    if belief != "particle":
        parts.append(f"--filter {belief}")
    return " ".join(parts)


def run(args: argparse.Namespace) -> None:
    out = Path(args.out)
    done = set()
    if out.exists():
        for line in out.read_text().splitlines():
            r = json.loads(line)
            done.add((r["arena"], r["variant"], r["budget"], r["seed"], r["episodes"], r["rules"]))
    arena_name = Path(args.arena).stem
    for variant in args.variant:
        if variant not in VARIANTS:
            sys.exit(f"unknown variant {variant!r}; known: {', '.join(VARIANTS)}")
        for budget in args.budgets:
            key = (arena_name, variant, budget, args.seed, args.episodes, args.rules)
            if key in done:
                continue
            log = Path(args.logs) / f"{arena_name}-{variant}-{budget}-s{args.seed}.jsonl" if args.logs else None
            if log is not None:
                log.parent.mkdir(parents=True, exist_ok=True)
            with session_for(args.arena, variant, budget, args.rules) as session:
                results = session.play(args.seed, range(args.episodes), log=log)
            s = summarize(results)
            goal_steps = [r["steps"] for r in results if r["outcome"] == "goal"]
            row = {"arena": arena_name, "variant": variant, "budget": budget, "seed": args.seed,
                   "episodes": args.episodes, "rules": args.rules, "survival": s["survival"],
                   "interval": s["interval"], "captures": s["captures"], "timeouts": s["timeouts"],
                   "steps_mean": s["steps_mean"], "goal_steps_mean": float(np.mean(goal_steps)) if goal_steps else None,
                   "ms_p50": s["ms_p50"],
                   "command": command(args.arena, variant, budget, args.episodes, args.seed, args.rules)}
            with out.open("a") as f:
                f.write(json.dumps(row) + "\n")
            print(f"{arena_name:12s} {variant:18s} {budget:6d} seed {args.seed}: {s['survival']:.3f} "
                  f"[{s['interval'][0]:.3f}, {s['interval'][1]:.3f}] captures {s['captures']} timeouts {s['timeouts']} "
                  f"steps {s['steps_mean']:.1f}", flush=True)


def rows(path: str) -> list[dict]:
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]


def table(args: argparse.Namespace) -> None:
    print("| arena | rules | variant | branches | seed | survival | 95% interval | captures | timeouts | mean steps | command |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows(args.results):
        if args.seed is not None and r["seed"] != args.seed:
            continue
        lo, hi = r["interval"]
        if r["variant"] in VARIANTS:
            r["command"] = command(ARENA_FILES.get(r["arena"], f"{r['arena']}.yaml"), r["variant"], r["budget"], r["episodes"], r["seed"], r["rules"])
        print(f"| {r['arena']} | {r['rules']} | `{r['variant']}` | {r['budget']} | {r['seed']} | {r['survival']:.3f} | [{lo:.3f}, {hi:.3f}] "
              f"| {r['captures']} | {r['timeouts']} | {r['steps_mean']:.1f} | `{r['command']}` |")


def plot(args: argparse.Namespace) -> None:
    """Survival against branches for the variants measured at several budgets (left), and every
    variant at ``--budget`` branches (right), with 95% Wilson intervals and the mice's 0.86."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = [r for r in rows(args.results)
            if r["seed"] == args.seed and r["arena"] == args.arena and r["rules"] == args.rules]
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.6), gridspec_kw={"width_ratios": [1, 1.1]})
    for variant in dict.fromkeys(r["variant"] for r in data):
        pts = sorted((r["budget"], r["survival"], *r["interval"]) for r in data if r["variant"] == variant)
        if len(pts) < 2:
            continue
        b, s, lo, hi = map(np.array, zip(*pts))
        left.errorbar(b, s, yerr=[s - lo, hi - s], marker="o", capsize=3, label=variant)
    left.axhline(0.86, color="grey", ls="--", lw=1, label="mice (0.86)")
    left.set_xscale("log")
    left.set_xlabel("branches per decision")
    left.set_ylabel("survival (95% Wilson interval)")
    left.legend(fontsize=8, loc="lower right")
    left.grid(alpha=0.3)
    at = sorted((r for r in data if r["budget"] == args.budget), key=lambda r: r["survival"])
    y = np.arange(len(at))
    s = np.array([r["survival"] for r in at])
    lo, hi = np.array([r["interval"] for r in at]).T
    right.errorbar(s, y, xerr=[s - lo, hi - s], fmt="o", capsize=3, color="tab:blue")
    right.axvline(0.86, color="grey", ls="--", lw=1)
    right.set_yticks(y, [f"{r['variant']} ({r['steps_mean']:.0f} steps)" for r in at], fontsize=8)
    right.set_xlabel(f"survival at {args.budget} branches")
    right.grid(alpha=0.3)
    fig.suptitle(args.title or f"TLPPO variants, {args.arena}, rules {args.rules}, seed {args.seed}, "
                 f"{at[0]['episodes'] if at else '?'} episodes per point")
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("arena")
    r.add_argument("--variant", action="append", required=True)
    r.add_argument("--budgets", type=lambda s: [int(x) for x in s.split(",")], default=[100])
    r.add_argument("--episodes", type=int, default=300)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--rules", default="paper")
    r.add_argument("--out", required=True)
    r.add_argument("--logs", help="folder for one episode log per run")
    t = sub.add_parser("table")
    t.add_argument("results")
    t.add_argument("--seed", type=int)
    f = sub.add_parser("plot")
    f.add_argument("results")
    f.add_argument("--out", required=True)
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--arena", default="21_05")
    f.add_argument("--rules", default="paper")
    f.add_argument("--title")
    f.add_argument("--budget", type=int, default=100, help="the budget of the right panel")
    args = p.parse_args(argv)
    {"run": run, "table": table, "plot": plot}[args.cmd](args)


if __name__ == "__main__":
    main()
