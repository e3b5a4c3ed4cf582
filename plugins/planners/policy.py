"""The ``policy`` planner: a learned (or hand-written) policy of the gymnasium environment, as a planner.

``--set plugins.policy.path=...`` names either a Stable-Baselines3 model file (``*.zip``, trained on
``hexplan/Arena-v0``: see docs/rl.md) or a plain Python callable ``module:function`` called as
``function(observation, action_mask) -> action``. The planner rebuilds, from what the agent loop
gives it, exactly the observation :class:`hexplan.gym.ArenaEnv` gives (the prey's cell, the predator's
when seen, the last sighting and the steps since; the ``--filter``'s belief when the policy wants it),
so a policy plays in ``hexplan run`` and ``hexplan sweep`` the game it learned. Its action (a
neighbour direction, or 6 to stay) becomes the cell the prey moves to; a direction into a wall keeps
the prey in place, as in the environment. It spends no branches and ignores the budget.

Needs the ``gym`` extra for callables and the ``rl`` extra (torch, stable-baselines3, sb3-contrib)
for model files.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from hexplan import BeliefFilter, Budget, Decision, HexplanError, Observation, Problem, hookimpl
from hexplan.errors import InputError

STAY = 6
#: Model files larger than this are refused before anything reads them.
MAX_MODEL_BYTES = 512 * 1024 * 1024
ALGORITHMS = {"MaskablePPO": "sb3_contrib", "PPO": "stable_baselines3", "A2C": "stable_baselines3",
              "DQN": "stable_baselines3", "QRDQN": "sb3_contrib", "TRPO": "sb3_contrib"}


@dataclass(frozen=True)
class PolicyParams:
    """Parameters of ``policy`` (``plugins.policy:`` in the arena, or ``--set plugins.policy.<key>=...``).

    ``path``: a Stable-Baselines3 ``.zip`` or ``module:function``. ``algorithm``: the SB3 class that
    saved the ``.zip`` (``MaskablePPO``, ``PPO``, ``A2C``, ``DQN``, ``QRDQN``, ``TRPO``).
    ``deterministic``: the policy's most probable action rather than a draw (drawn from the planner's
    stream; SB3 draws from torch's generator, seeded from it per decision). ``belief``: give a
    callable the filter's belief (``observation["belief"]``); a model's own observation space says
    whether it wants one. ``threads``: torch threads (1: the machine is shared).
    """

    path: str = ""
    algorithm: str = "MaskablePPO"
    deterministic: bool = True
    belief: bool = False
    threads: int = 1


class ObservationTracker:
    """What :class:`hexplan.gym.ArenaEnv` observes, rebuilt from the agent loop's observations."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.last_seen = -1
        self.since_seen = -1

    def see(self, observation: Observation) -> dict[str, Any]:
        if observation.predator >= 0:
            self.last_seen, self.since_seen = int(observation.predator), 0
        elif self.last_seen >= 0:
            self.since_seen += 1
        return {"prey": np.int64(observation.prey), "predator": np.int64(observation.predator),
                "last_seen": np.int64(self.last_seen), "since_seen": np.int64(self.since_seen)}


class PolicyPlanner:
    """Plays ``act(observation, action_mask) -> action`` (see the module docstring)."""

    def __init__(self, problem: Problem, act: Callable[[dict[str, Any], np.ndarray], int], wants_belief: bool,
                 reseed: Callable[[np.random.Generator], None] | None = None):
        self.neighbours = np.asarray(problem.world.neighbours)
        self.act = act
        self.wants_belief = wants_belief
        self.reseed = reseed
        self.tracker = ObservationTracker()
        self.rng: np.random.Generator | None = None

    def reset(self, rng: np.random.Generator) -> None:
        self.tracker.reset()
        self.rng = rng

    def decide(self, observation: Observation, belief: BeliefFilter, budget: Budget, rng: np.random.Generator) -> Decision:
        obs = self.tracker.see(observation)
        if self.wants_belief:
            obs["belief"] = np.clip(belief.probabilities(), 0.0, 1.0).astype(np.float32)
        prey = int(observation.prey)
        mask = np.ones(7, dtype=bool)
        mask[:6] = self.neighbours[prey] >= 0
        if self.reseed is not None:
            self.reseed(rng)
        action = int(self.act(obs, mask))
        cell = prey
        if 0 <= action < 6 and self.neighbours[prey, action] >= 0:
            cell = int(self.neighbours[prey, action])
        return Decision(cell=cell, info={"action": action})


def _callable(path: str) -> Callable[..., int]:
    module_name, _, name = path.partition(":")
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # the user's module: any error in it is theirs to see, as a message
        raise InputError(f"plugins.policy.path: cannot import {module_name!r}: {type(exc).__name__}: {exc}") from None
    fn = module
    for part in name.split("."):
        fn = getattr(fn, part, None)
        if fn is None:
            raise InputError(f"plugins.policy.path: {module_name!r} has no {name!r}")
    if not callable(fn):
        raise InputError(f"plugins.policy.path: {path} is not callable")
    return fn


def _sb3_act(problem: Problem, params: PolicyParams) -> tuple[Callable[..., int], bool, Callable | None]:
    path = Path(params.path)
    if not path.is_file():
        raise InputError(f"plugins.policy.path: {path}: no such file (a Stable-Baselines3 .zip, or module:function)")
    size = path.stat().st_size
    if size > MAX_MODEL_BYTES:
        raise InputError(f"plugins.policy.path: {path}: {size} bytes, more than the {MAX_MODEL_BYTES} a model may have")
    if params.algorithm not in ALGORITHMS:
        raise InputError(f"plugins.policy.algorithm: {params.algorithm!r} is not one of {', '.join(ALGORITHMS)}")
    try:
        import torch
        from gymnasium import spaces

        algorithm = getattr(importlib.import_module(ALGORITHMS[params.algorithm]), params.algorithm)
    except ImportError as exc:
        raise HexplanError(f"the policy planner needs the rl extra for model files (pip install 'hexplan[rl]'): {exc}") from None
    torch.set_num_threads(max(1, int(params.threads)))
    try:
        model = algorithm.load(str(path), device="cpu")
    except Exception as exc:  # a damaged or foreign file: say so rather than show torch's traceback
        raise InputError(f"plugins.policy.path: {path} is not a {params.algorithm} model: {type(exc).__name__}: {exc}") from None
    from hexplan.gym.features import cell_features, feature_size

    cells, max_steps = int(problem.world.size), int(problem.max_steps)
    space = model.observation_space
    if isinstance(space, spaces.Box):
        wants_belief = space.shape == (feature_size(cells, True),)
        if not wants_belief and space.shape != (feature_size(cells, False),):
            raise InputError(f"plugins.policy.path: {path} expects observations of shape {space.shape}, and this arena's "
                             f"features have {feature_size(cells, False)} (or {feature_size(cells, True)} with a belief): "
                             "it was trained on another arena")
        encode: Callable[[dict], Any] = lambda obs: cell_features(obs, cells, max_steps)
    elif isinstance(space, spaces.Dict):
        wants_belief = "belief" in space.spaces
        encode = lambda obs: obs
    else:
        raise InputError(f"plugins.policy.path: {path} has a {type(space).__name__} observation space, not hexplan's")
    masked = params.algorithm == "MaskablePPO"

    def act(obs: dict[str, Any], mask: np.ndarray) -> int:
        x = encode(obs)
        if masked:
            action, _ = model.predict(x, deterministic=params.deterministic, action_masks=mask)
        else:
            action, _ = model.predict(x, deterministic=params.deterministic)
        return int(action)

    def reseed(rng: np.random.Generator) -> None:
        torch.manual_seed(int(rng.integers(0, 2**63 - 1)))

    return act, wants_belief, (None if params.deterministic else reseed)


def build(problem: Problem, params: PolicyParams) -> PolicyPlanner:
    """The policy named by ``params.path`` playing ``problem``'s arena."""
    if not params.path:
        raise InputError("the policy planner needs --set plugins.policy.path=MODEL.zip (or module:function)")
    if params.path.endswith(".zip"):
        act, wants_belief, reseed = _sb3_act(problem, params)
        return PolicyPlanner(problem, act, wants_belief, reseed)
    if ":" not in params.path:
        raise InputError(f"plugins.policy.path: {params.path!r} is neither a .zip model nor module:function")
    return PolicyPlanner(problem, _callable(params.path), bool(params.belief))


@hookimpl
def register_planners(register):
    register("policy", build, params=PolicyParams,
             help="A learned policy of hexplan/Arena-v0 (a Stable-Baselines3 .zip or module:function): see docs/rl.md.")
