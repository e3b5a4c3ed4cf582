"""TLPPO with a large budget at some decisions and a small one at the others, on the same episodes.

Where does TLPPO's loss at a small budget lie (issue 20)? The decisions are split as ``reuse_reset:
sighting`` splits them: those at which the predator is in view, or was at the previous decision (a
fresh tree), and the others (a kept one). The same episodes are played four ways: the small budget
everywhere, the large one at the sighting decisions only, at the others only, and everywhere. Printed:
each one's survival with a 95% interval, its share of decisions at the large budget, and McNemar's
exact test against the small budget everywhere on the episodes where they differ.

    python docs/scripts/tlppo_split_budget.py 21_05.yaml -b 100 -B 1000 -n 100 --seed 7 --set lppo.depth=3 \
        --set predator.speed=1.5 --set predator.randomness=0.1
"""

from __future__ import annotations

import argparse

from hexplan import Budget
from hexplan.agent import Agent, Session
from hexplan.arena import load_arena, parse_overrides
from hexplan.stats import mcnemar_exact, wilson_interval

#: each way's rule: whether a decision gets the large budget, from whether it is a sighting decision
WAYS = {"small everywhere": lambda sighting: False, "large at sightings": lambda sighting: sighting,
        "large elsewhere": lambda sighting: not sighting, "large everywhere": lambda sighting: True}


def survival(arena, small: int, large: int, episodes: int, seed: int, way: str) -> tuple[list[bool], float]:
    """Per episode, whether the prey reached the goal; and the share of decisions at ``large``."""
    session = Session(arena, "tlppo", small)
    planner = session.planner
    decide = planner.decide
    seen_before = [False]
    counts = [0, 0]

    def split(observation, belief, budget, rng):
        sighting = observation.predator >= 0 or seen_before[0]
        seen_before[0] = observation.predator >= 0
        big = WAYS[way](sighting)
        counts[big] += 1
        return decide(observation, belief, Budget(branches=large if big else small), rng)

    planner.decide = split
    agent = Agent(session.problem, planner, session.belief, session.transport, session.budget)
    try:
        won = []
        for i in range(episodes):
            seen_before[0] = False
            won.append(agent.run_episode(i, seed)["outcome"] == "goal")
        return won, counts[1] / max(sum(counts), 1)
    finally:
        session.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("arena")
    parser.add_argument("-b", "--budget", type=int, default=100, help="the small budget (branches)")
    parser.add_argument("-B", "--large", type=int, default=1000, help="the large budget (branches)")
    parser.add_argument("-n", "--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    arena = load_arena(args.arena, parse_overrides(args.set))
    rows = {way: survival(arena, args.budget, args.large, args.episodes, args.seed, way) for way in WAYS}
    first = next(iter(WAYS))
    base = rows[first][0]
    for way, (won, share) in rows.items():
        lo, hi = wilson_interval(sum(won), len(won))
        line = f"{way:19s} {sum(won)}/{len(won)} = {sum(won) / len(won):.3f} [{lo:.3f}, {hi:.3f}], {share:.0%} of decisions large"
        if way != first:
            better = sum(y and not x for x, y in zip(base, won))
            worse = sum(x and not y for x, y in zip(base, won))
            line += f"; against the small budget +{better} / -{worse}, McNemar p = {mcnemar_exact(better, worse):.2g}"
        print(line)


if __name__ == "__main__":
    main()
