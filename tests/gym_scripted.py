"""Scripted policies for the gym tests: plain callables that ``--planner policy`` and the env both play."""

import numpy as np


def wander(observation, action_mask):
    """A legal move chosen by a hash of what the prey knows: deterministic, yet it wanders the arena."""
    legal = np.flatnonzero(action_mask)
    key = (int(observation["prey"]) * 7919 + int(observation["predator"]) * 104729
           + int(observation["last_seen"]) * 31 + int(observation["since_seen"]) * 17) % 1000003
    return int(legal[key % len(legal)])


def into_walls(observation, action_mask):
    """Always the first blocked direction when there is one (the prey then stays), else stay."""
    blocked = np.flatnonzero(~action_mask[:6])
    return int(blocked[0]) if len(blocked) else 6


def with_belief(observation, action_mask):
    """:func:`wander`, after checking that the belief came along and is a distribution."""
    belief = observation["belief"]
    assert belief.dtype == np.float32 and 0.0 < float(belief.sum()) <= 1.0 + 1e-5
    return wander(observation, action_mask)
