"""Is the belief calibrated? The probability it gives the predator's true cell, against what it expects.

At each decision of the run's episodes (``hexplan run``'s seeds, the agent loop), the belief's cell
probabilities p are read with the simulator's true predator cell c. A calibrated belief gives p[c] the
mean it expects of itself: E[p[c]] = E[sum of p squared] (the chance that a draw from the belief lands
where another draw does). Overconfident particles (collapsed on too few cells) give p[c] less than
that, a diffuse belief more. Printed over the decisions where the predator is out of sight (where the
belief is more than the observation), with how often p[c] is 0 (the true cell holds no particle).

    python docs/scripts/belief_calibration.py 21_05.yaml -b 100 -n 100 --seed 2026 --set lppo.depth=3 \
        --set predator.speed=1.5 --set predator.randomness=0.1
"""

from __future__ import annotations

import argparse

import numpy as np

from hexplan.agent import Agent, Session
from hexplan.arena import load_arena, parse_overrides


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("arena")
    parser.add_argument("-p", "--planner", default="tlppo")
    parser.add_argument("-b", "--budget", type=int, default=100)
    parser.add_argument("-n", "--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = parser.parse_args()
    overrides = parse_overrides(args.set)
    session = Session(load_arena(args.arena, overrides), args.planner, args.budget, overrides=overrides)
    world, belief = session.transport.world, session.belief
    rows: list[tuple[float, float]] = []  # per decision with the predator out of sight: (p[c], sum p^2)
    sample = belief.sample

    def read_then_sample(n: int, rng: np.random.Generator) -> np.ndarray:
        p = belief.probabilities()
        true = int(world.predator_state[0])
        if p[true] < 1.0:
            rows.append((float(p[true]), float(np.dot(p, p))))
        return sample(n, rng)

    belief.sample = read_then_sample
    agent = Agent(session.problem, session.planner, belief, session.transport, session.budget)
    try:
        won = [agent.run_episode(i, args.seed)["outcome"] == "goal" for i in range(args.episodes)]
    finally:
        session.close()
    p_true, expected = np.array(rows).T if rows else (np.zeros(0), np.zeros(0))
    print(f"{args.planner} at {args.budget} branches: survived {sum(won)}/{len(won)}")
    print(f"decisions with the predator out of sight: {len(rows)}")
    if rows:
        print(f"  mean p(true cell) {p_true.mean():.3f}, the belief's own expectation of it {expected.mean():.3f}")
        print(f"  true cell without a particle: {np.mean(p_true == 0):.3f} of them")


if __name__ == "__main__":
    main()
