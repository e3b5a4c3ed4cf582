"""TLPPO told the predator's true state, against TLPPO on the particle filter, on the same episodes.

How much of what TLPPO loses is what the belief cannot know (issue 20)? The oracle's belief is the
simulator's own predator state, every sample the same (``tlppo_variants.py``'s ``OracleBelief``):
the search then plans against the predator as it is, and what it still loses is the search's (its
open-loop tree over LPPO options, its rollout), not the belief's. Both play the run's episodes by
the agent loop (``hexplan run``'s seeds: the particle filter's figure is ``hexplan run``'s with the
same flags); printed: each one's survival with a 95% interval and McNemar's exact test on the
episodes where they differ.

    python docs/scripts/tlppo_oracle.py 21_05.yaml -b 1000 -n 100 --seed 2026 --set lppo.depth=3 \
        --set predator.speed=1.5 --set predator.randomness=0.1 --set plugins.tlppo.detour_margin=0
"""

from __future__ import annotations

import argparse
import importlib.util
from pathlib import Path

from hexplan.agent import Agent, Session
from hexplan.arena import load_arena, parse_overrides
from hexplan.stats import mcnemar_exact, wilson_interval


def _oracle_belief():
    """:class:`OracleBelief` of ``tlppo_variants.py`` beside this script (one definition of the oracle)."""
    spec = importlib.util.spec_from_file_location("tlppo_variants", Path(__file__).with_name("tlppo_variants.py"))
    variants = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(variants)
    return variants.OracleBelief


def survival(arena, budget: int, episodes: int, seed: int, oracle: bool) -> list[bool]:
    """Per episode, whether the prey reached the goal."""
    session = Session(arena, "tlppo", budget)
    belief = _oracle_belief()(session.transport.world) if oracle else session.belief
    agent = Agent(session.problem, session.planner, belief, session.transport, session.budget)
    try:
        return [agent.run_episode(i, seed)["outcome"] == "goal" for i in range(episodes)]
    finally:
        session.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("arena")
    parser.add_argument("-b", "--budget", type=int, default=1000)
    parser.add_argument("-n", "--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    arena = load_arena(args.arena, parse_overrides(args.set))
    rows = {name: survival(arena, args.budget, args.episodes, args.seed, name == "oracle") for name in ("particle", "oracle")}
    for name, won in rows.items():
        lo, hi = wilson_interval(sum(won), len(won))
        print(f"{name:9s} {sum(won)}/{len(won)} = {sum(won) / len(won):.3f} [{lo:.3f}, {hi:.3f}]")
    a, b = rows["particle"], rows["oracle"]
    only_oracle = sum(y and not x for x, y in zip(a, b))
    only_particle = sum(x and not y for x, y in zip(a, b))
    print(f"episodes only the oracle survived {only_oracle}, only the particle filter {only_particle}, "
          f"McNemar p = {mcnemar_exact(only_oracle, only_particle):.2g}")


if __name__ == "__main__":
    main()
