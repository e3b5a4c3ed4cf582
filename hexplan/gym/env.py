"""``hexplan/Arena-v0``: one prey in a hexplan arena, as a gymnasium environment.

Observation (a ``Dict``; only what the prey knows, nothing hidden):

- ``prey``: its cell, ``Discrete(N)`` (``N``: the grid's cells, obstacles included);
- ``predator``: the predator's cell when the two cells see each other, else -1, ``Discrete(N + 1, start=-1)``;
- ``last_seen``: where the predator was last seen this episode, -1 before the first sighting;
- ``since_seen``: steps since that sighting (0: seen now), -1 before the first, ``Discrete(max_steps + 2, start=-1)``;
- ``belief`` (with ``belief=FILTER``): the filter plugin's per-cell probability of the predator, ``Box(0, 1, (N,))``.

Actions: ``Discrete(7)``, the six neighbour directions (``world.neighbours`` order) and 6 to stay;
:meth:`ArenaEnv.action_masks` gives the legal ones. A direction into a wall or an obstacle keeps the
prey where it is (``info["invalid_action"]``). Rewards are the arena's: ``rewards.step`` every step,
plus ``rewards.goal`` or ``rewards.capture`` on the step that ends the episode (``rewards.discount``
is the learner's business). ``terminated`` on goal or capture, ``truncated`` at ``episode.max_steps``.

Seeds: ``reset(seed=s)`` plays episode 0 of ``hexplan run ARENA --seed s``, and each following
``reset()`` the next episode of that run (``options={"episode": i}`` jumps to episode ``i``): with
the same actions the prey, the predator and the outcome are those of ``hexplan run`` step for step.
The steps run in the numba kernels of :mod:`hexplan.gym._kernels`, on the predator plugin's own
kernels; ``info["episode_seed"]`` names the episode for ``hexplan run --first-episode``.

The seeds in ``info`` (``run_seed``, ``episode``, ``episode_seed``) replay the episode, the hidden
predator included: whatever reads ``info`` can know where the predator is. ``expose_seeds=False``
leaves them out of ``info`` (for a learner that sees ``info``); the default, True, keeps them there.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping

import gymnasium
import numpy as np
from gymnasium import spaces

from hexplan.components import Observation
from hexplan.gym._engine import N_ACTIONS, OUTCOME_NAMES, Rows, load_problem, world_rng_stream

ENV_ID = "hexplan/Arena-v0"


def observation_space(problem, belief: bool) -> spaces.Dict:
    """The observation space of one prey in ``problem``'s arena (see the module docstring)."""
    n = int(problem.world.size)
    parts: dict[str, spaces.Space] = {
        "prey": spaces.Discrete(n),
        "predator": spaces.Discrete(n + 1, start=-1),
        "last_seen": spaces.Discrete(n + 1, start=-1),
        "since_seen": spaces.Discrete(int(problem.max_steps) + 2, start=-1),
    }
    if belief:
        parts["belief"] = spaces.Box(0.0, 1.0, shape=(n,), dtype=np.float32)
    return spaces.Dict(parts)


class ArenaEnv(gymnasium.Env):
    """One prey against the arena's predator (see the module docstring).

    Parameters
    ----------
    arena : path of an arena file (YAML), or a loaded :class:`hexplan.Arena`.
    rules : a rule preset (``paper``, ``cellworld-2022``), as ``--set rules=...``.
    predator : the predator plugin, as ``--set predator.plugin=...``.
    overrides : more ``--set`` overrides: a mapping ``{"predator.speed": 0.5}`` or ``"key=value"`` strings.
    belief : name of a belief filter plugin (``occupancy``, ``particle``) whose per-cell belief joins
        the observation; it is updated as ``hexplan run`` updates it (its own stream of the episode seed).
    render_mode : ``"rgb_array"`` or None.
    expose_seeds : whether ``info`` names the episode (``run_seed``, ``episode``, ``episode_seed``),
        True by default. They replay the episode, the predator's hidden cells included: pass False when
        the policy (or anything it learns from) sees ``info``. ``env.unwrapped.episode_seed`` stays
        for the experimenter.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 6}

    def __init__(self, arena: Any, *, rules: str | None = None, predator: str | None = None,
                 overrides: Mapping[str, Any] | Iterable[str] | None = None, belief: str | None = None,
                 render_mode: str | None = None, expose_seeds: bool = True):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.problem = load_problem(arena, rules, predator, overrides)
        self.rows = Rows(self.problem, 1)
        self.render_mode = render_mode
        self.expose_seeds = bool(expose_seeds)
        self.action_space = spaces.Discrete(N_ACTIONS)
        self.observation_space = observation_space(self.problem, belief is not None)
        self.belief_name = belief
        self._filter = None
        if belief is not None:
            from hexplan.agent import make_filter

            self._filter = make_filter(belief, self.problem)
        self._run_seed: int | None = None
        self._episode = -1
        self.episode_seed: int | None = None
        self._belief_rng: np.random.Generator | None = None
        self._restart = np.ones(1, dtype=bool)
        self._go = np.zeros(1, dtype=bool)
        self._action = np.zeros(1, dtype=np.int64)
        self._trail: list[tuple[int, int, bool]] = []
        self._ended = False
        self._painter = None

    # -- the gymnasium API ---------------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        from hexplan.agent import component_rng, episode_seed

        if seed is not None:
            self._run_seed, self._episode = int(seed), -1
        elif self._run_seed is None:
            self._run_seed, self._episode = int(self.np_random.integers(0, 2**63 - 1)), -1
        if options and "episode" in options:
            self._episode = int(options["episode"])
        else:
            self._episode += 1
        self.episode_seed = episode_seed(self._run_seed, self._episode)
        rows = self.rows
        rows.streams[0] = world_rng_stream(self.episode_seed)
        rows.step(self._action, self._restart)
        if self._filter is not None:
            self._belief_rng = component_rng(self.episode_seed, 2)
            self._filter.reset(self._observation_record(), self._belief_rng)
        self._trail = [(int(rows.prey[0]), int(rows.state[0, 0]), bool(rows.seen[0] >= 0))]
        self._ended = False
        info = {"action_mask": self.action_masks()}
        if self.expose_seeds:
            info.update(run_seed=self._run_seed, episode=self._episode, episode_seed=self.episode_seed)
        return self._obs(), info

    def step(self, action):
        rows = self.rows
        if self.episode_seed is None or self._ended:
            raise gymnasium.error.ResetNeeded("call reset() before step()" if self.episode_seed is None else
                                              f"the episode ended ({self.outcome}): call reset() before step()")
        self._action[0] = int(action)
        rows.step(self._action, self._go)
        outcome = OUTCOME_NAMES[int(rows.outcome[0])]
        if self._filter is not None and outcome is None:
            self._filter.update(self._observation_record(), self._belief_rng)
        self._trail.append((int(rows.prey[0]), int(rows.state[0, 0]), bool(rows.seen[0] >= 0)))
        info: dict[str, Any] = {"invalid_action": bool(rows.invalid[0]), "action_mask": self.action_masks()}
        if outcome is not None:
            info["outcome"] = outcome
            self._ended = True
        return (self._obs(), float(rows.reward[0]), outcome in ("goal", "capture"), outcome == "timeout", info)

    def action_masks(self) -> np.ndarray:
        """``(7,)`` bool: which actions move the prey (directions to a free cell) or keep it (stay)."""
        return self.rows.masks()[0]

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from hexplan.gym.render import Painter

        if self._painter is None:
            self._painter = Painter(self.problem)
        probs = self._filter.probabilities() if self._filter is not None else None
        return self._painter.draw(self._trail, probs)

    # -- helpers -----------------------------------------------------------------------------------

    @property
    def outcome(self) -> str | None:
        """How the current episode ended (``goal``, ``capture``, ``timeout``), None while it goes on."""
        return OUTCOME_NAMES[int(self.rows.outcome[0])]

    def _observation_record(self) -> Observation:
        r = self.rows
        return Observation(step=int(r.steps[0]), prey=int(r.prey[0]), predator=int(r.seen[0]))

    def _obs(self) -> dict[str, Any]:
        r = self.rows
        obs: dict[str, Any] = {"prey": np.int64(r.prey[0]), "predator": np.int64(r.seen[0]),
                               "last_seen": np.int64(r.last_seen[0]), "since_seen": np.int64(r.since_seen[0])}
        if self._filter is not None:
            obs["belief"] = np.clip(self._filter.probabilities(), 0.0, 1.0).astype(np.float32)
        return obs
