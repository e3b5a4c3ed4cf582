"""The ``pomcp`` planner: Silver & Veness's Partially Observable Monte-Carlo Planning over every move.

Each simulation draws a predator state from the belief (the root's particles), descends the tree of
histories choosing moves by UCB1 (the 6 neighbours and "stay", moves into walls excluded), simulates
the step with the predator's own kernels (goal, capture, the predator's sub-steps), and follows the
child of what the prey would then observe: the predator's cell if it sees it, else "unseen". A new
history node is valued by a rollout (random moves, or the shortest path to the goal) up to the
horizon; returns are discounted and averaged along the path.

The tree lives in preallocated arrays: per history node its prey cell and visit count; per (node,
move) a visit count, a mean return and the head of a linked list of (observation, child) entries.
The simulations' kernels are the template :mod:`hexplan_plugins.planners._pomcp_kernels`, bound to
the predator's kernels by :func:`hexplan.kernels.bind` (compiled once, then loaded from disk).

References
----------
.. [1] D. Silver and J. Veness, "Monte-Carlo Planning in Large POMDPs", NeurIPS 2010.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal, get_args

import numpy as np

from hexplan import Budget, Decision, Observation, Problem, Waiting, hookimpl
from hexplan.rng import stream

from ._store import carried_over

# the search modules import numba: imported when a planner is built or its parameters checked, so
# that loading the plugin (every command does) stays quick

Rollout = Literal["random", "goal"]
ROLLOUTS = get_args(Rollout)


@dataclass(frozen=True)
class PomcpParams:
    """Parameters of ``pomcp`` (``plugins.pomcp:`` in the arena, or ``--set plugins.pomcp.<key>=...``).

    ``exploration``: UCB1 constant in reward units. ``horizon``: steps simulated ahead (capped by the
    steps left). ``rollout``: ``"random"`` (uniform valid moves, Silver & Veness's default) or
    ``"goal"`` (the shortest path to the goal). ``discount``: replaces the arena's in the search when set.
    ``horizon_value``: what a simulation cut off by the horizon (not by the episode's end, which counts
    as a timeout) is worth: ``"free-run"`` (walking on to the goal with no predator) or ``"zero"``
    (Silver & Veness). With ``"zero"`` and random rollouts, a goal farther than the horizon makes every
    move look alike and the prey dithers (docs/planners.md).
    ``patience``: steps the prey may wait with no predator in view and no progress to the goal before
    it takes one step of the shortest path (0: no limit). Waiting is a choice; waiting forever is not.
    ``deadline``: take the shortest path when no other move can reach the goal in time.

    ``search``: ``"hexplan"`` (Silver & Veness's tree of histories, this module) or ``"lab-2022"``: the
    lab's "flat" POMCP, its TLPPO search (:mod:`._lab`) with every free cell an LPPO and the
    6-neighbour moves as options, no wait; it reads ``exploration``, ``horizon``, ``backup``,
    ``choose``, ``horizon_value``, ``patience``, ``deadline`` and ``discount``. ``backup`` and ``choose``
    as for ``tlppo`` (``choose``: ``"visits"``, the most visited move, is this module's rule and the
    only one its own search has).

    ``profile``: a named parameter set that the keys the arena or ``--set`` gives still override.
    ``lab-2022`` (:attr:`PROFILES`): the lab's flat POMCP, with its 50-step horizon, incompleteness
    reward (the arena's timeout reward, -10 under both presets), same-value backup, UCB1 with c = 1,
    its final choice, no patience and no deadline rule.
    """

    PROFILES: ClassVar[dict[str, dict]] = {
        "default": {},
        "lab-2022": {"search": "lab-2022", "horizon": 50, "exploration": 1.0, "backup": "same", "choose": "ucb1",
                     "patience": 0, "horizon_value": "timeout", "deadline": False, "discount": 0.99},
    }

    exploration: float = 5.0
    horizon: int = 50
    rollout: Rollout = "random"
    discount: float | None = None
    horizon_value: Literal["free-run", "zero", "timeout"] = "free-run"
    patience: int = 20
    deadline: bool = True
    search: Literal["hexplan", "lab-2022"] = "hexplan"
    backup: Literal["discounted", "same"] = "discounted"
    choose: Literal["visits", "value", "ucb1"] = "visits"
    profile: Literal["default", "lab-2022"] = "default"

    def __post_init__(self) -> None:
        from ._search import check_choice, check_discount, check_patience, check_positive

        check_choice(self.search, "search", ("hexplan", "lab-2022"))
        check_choice(self.backup, "backup", ("discounted", "same"))
        check_choice(self.choose, "choose", ("visits", "value", "ucb1"))
        if self.search == "hexplan" and (self.backup == "same" or self.choose != "visits"):
            raise ValueError("backup: same and choose: value or ucb1 are rules of the lab's search: set search: lab-2022")
        check_positive(self.exploration, "exploration", strict=False)
        check_positive(self.horizon, "horizon")
        if self.rollout not in ROLLOUTS:
            raise ValueError(f"rollout must be one of {', '.join(ROLLOUTS)}, got {self.rollout!r}")
        check_discount(self.discount)
        check_choice(self.horizon_value, "horizon_value", ("free-run", "zero", "timeout"))
        check_patience(self.patience)


class HistoryTree:
    """Preallocated, growable arrays of a POMCP tree (history nodes and observation entries)."""

    def __init__(self, actions: int, nodes: int = 4096):
        self.actions = actions
        self._alloc(nodes)

    def _alloc(self, nodes: int, keep: dict | None = None) -> None:
        self.a = carried_over({
            "h_prey": np.zeros(nodes, np.int32), "h_visits": np.zeros(nodes, np.int64),
            "a_n": np.zeros((nodes, self.actions), np.int64), "a_q": np.zeros((nodes, self.actions), np.float64),
            "a_head": np.full((nodes, self.actions), -1, np.int64),
            "o_obs": np.zeros(nodes, np.int32), "o_node": np.zeros(nodes, np.int64), "o_next": np.full(nodes, -1, np.int64),
        }, keep)
        self.capacity = nodes

    def clear(self, root_cell: int) -> None:
        self.counts = np.array([1, 0], np.int64)
        a = self.a
        a["h_prey"][0] = root_cell
        a["h_visits"][0] = 0
        a["a_n"][0] = 0
        a["a_q"][0] = 0.0
        a["a_head"][0] = -1

    def ensure(self, simulations: int) -> None:
        """Room for ``simulations`` more simulations (each adds at most one node and one entry)."""
        need = int(self.counts.max()) + simulations + 1
        if need > self.capacity:
            self._alloc(max(need, 2 * self.capacity), keep=self.a)

    def args(self) -> tuple:
        a = self.a
        return (a["h_prey"], a["h_visits"], a["a_n"], a["a_q"], a["a_head"], a["o_obs"], a["o_node"], a["o_next"], self.counts)


class Pomcp:
    """POMCP over a :class:`hexplan.Problem`; see the module docstring."""

    def __init__(self, problem: Problem, params: PomcpParams):
        from . import _pomcp_kernels
        from ._search import make_game, search_kernels

        self.problem = problem
        self.params = params
        self.world = problem.world
        self.game = make_game(problem, discount=params.discount)
        self.kernels = search_kernels(_pomcp_kernels, self.game)
        self.tree = HistoryTree(_pomcp_kernels.ACTIONS)
        self._rollout = ROLLOUTS.index(params.rollout)
        self._waiting = Waiting(self.world)
        self._lab = None
        if params.search == "lab-2022":
            from ._lab import LabSearch, flat_options

            self._lab = LabSearch(problem, params, *flat_options(self.world), self.game)

    def reset(self, rng: np.random.Generator) -> None:
        """Start counting the prey's waiting afresh (every decision searches a fresh tree from the belief)."""
        self._waiting.reset()
        if self._lab is not None:
            self._lab.reset()

    def decide(self, observation: Observation, belief, budget: Budget, rng: np.random.Generator) -> Decision:
        """The valid move with the most visits at the root (ties: higher mean return)."""
        if self._lab is not None:
            return self._lab.decide(observation, belief, budget, rng)
        from ._search import STAY, decision_rewards, fallback_move, forced_move, horizon_for, run_anytime

        prey = int(observation.prey)
        w = self.world
        if prey == w.goal:
            return Decision(cell=prey, info={"reason": "at goal"})
        forced = forced_move(w, observation, self.problem.max_steps, self._waiting, self.params.patience, self.params.deadline)
        if forced is not None:
            return Decision(cell=forced[0], info={"reason": forced[1]})
        horizon = horizon_for(observation, self.params.horizon, self.problem.max_steps)
        rewards = decision_rewards(self.game, observation, horizon, self.problem.max_steps, self.params.horizon_value)
        g = self.game
        code, radius, los = g.capture
        tree = self.tree
        tree.clear(prey)
        kernel_rng = stream(rng)

        def run(n: int) -> int:
            tree.ensure(n)
            states = np.ascontiguousarray(belief.sample(n, rng), dtype=np.int32)
            return self.kernels.simulate(g.w, g.pparams, code, radius, los, rewards, states, prey, horizon,
                                         float(self.params.exploration), self._rollout, *tree.args(), kernel_rng)

        sims, elapsed = run_anytime(run, budget)
        visits = tree.a["a_n"][0].copy()
        q = tree.a["a_q"][0].copy()
        targets = np.array([prey if a == STAY else int(w.neighbours[prey, a]) for a in range(tree.actions)])
        valid = targets >= 0
        if not valid.any() or visits[valid].max() == 0:
            return Decision(cell=fallback_move(w, prey), branches=sims, elapsed_ms=elapsed)
        order = np.lexsort((-q, -visits))
        best = next(int(a) for a in order if valid[a])
        return Decision(cell=int(targets[best]), branches=sims, elapsed_ms=elapsed,
                        info={"visits": int(visits[best]), "value": float(q[best]), "nodes": int(tree.counts[0])})


def build(problem: Problem, params: PomcpParams) -> Pomcp:
    """POMCP for ``problem``."""
    return Pomcp(problem, params)


@hookimpl
def register_planners(register):
    register("pomcp", build, params=PomcpParams,
             help="Silver & Veness's POMCP over every move: UCB1, belief particles at the root, rollouts.")
