"""The ``pomcp`` planner: Silver & Veness's Partially Observable Monte-Carlo Planning over every move.

Each simulation draws a predator state from the belief (the root's particles), descends the tree of
histories choosing moves by UCB1 (the 6 neighbours and "stay", moves into walls excluded), simulates
the step with the predator's own kernels (goal, capture, the predator's sub-steps), and follows the
child of what the prey would then observe: the predator's cell if it sees it, else "unseen". A new
history node is valued by a rollout (random moves, or the shortest path to the goal) up to the
horizon; returns are discounted and averaged along the path.

The tree lives in preallocated arrays: per history node its prey cell and visit count; per (node,
move) a visit count, a mean return and the head of a linked list of (observation, child) entries.

References
----------
.. [1] D. Silver and J. Veness, "Monte-Carlo Planning in Large POMDPs", NeurIPS 2010.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import numba
import numpy as np

from hexplan import Budget, Decision, Observation, Problem, hookimpl
from hexplan.rng import integer, stream

from ._search import (
    ONGOING,
    STAY,
    borrowed,
    borrowed_world,
    check_discount,
    check_positive,
    fallback_move,
    goal_rollout,
    horizon_for,
    make_game,
    play_step,
    run_anytime,
    step_reward,
)

Rollout = Literal["random", "goal"]
ROLLOUTS = get_args(Rollout)
ACTIONS = 7


@dataclass(frozen=True)
class PomcpParams:
    """Parameters of ``pomcp`` (``plugins.pomcp:`` in the arena, or ``--set plugins.pomcp.<key>=...``).

    ``exploration``: UCB1 constant in reward units. ``horizon``: steps simulated ahead (capped by the
    steps left). ``rollout``: ``"random"`` (uniform valid moves, Silver & Veness's default) or
    ``"goal"`` (the shortest path to the goal). ``discount``: replaces the arena's in the search when set.
    """

    exploration: float = 5.0
    horizon: int = 50
    rollout: Rollout = "random"
    discount: float | None = None

    def __post_init__(self) -> None:
        check_positive(self.exploration, "exploration", strict=False)
        check_positive(self.horizon, "horizon")
        if self.rollout not in ROLLOUTS:
            raise ValueError(f"rollout must be one of {', '.join(ROLLOUTS)}, got {self.rollout!r}")
        check_discount(self.discount)


@numba.njit(cache=True, inline="always")
def move_target(w, cell, action):
    """The cell action ``action`` leads to from ``cell`` (-1: into a wall)."""
    if action == STAY:
        return cell
    return w.neighbours[cell, action]


@numba.njit(cache=False)  # takes the predator's kernels: see _search.PER_PROCESS
def random_rollout(w, pstep, pmoves, pparams, state, prey, steps, code, radius, los, rewards, rng):
    """Discounted return of uniformly random valid moves for at most ``steps`` steps."""
    total = 0.0
    g = 1.0
    for _ in range(steps):
        count = 1  # stay is always valid
        for k in range(6):
            if w.neighbours[prey, k] >= 0:
                count += 1
        pick = integer(rng, count)
        nxt = prey
        for k in range(6):
            if w.neighbours[prey, k] >= 0:
                if pick == 0:
                    nxt = w.neighbours[prey, k]
                    break
                pick -= 1
        out = play_step(w, pstep, pmoves, pparams, state, prey, nxt, code, radius, los, rng)
        total += step_reward(out, g, rewards)
        if out != ONGOING:
            break
        g *= rewards[1]
        prey = nxt
    return total


@numba.njit(cache=False)  # takes the predator's kernels: see _search.PER_PROCESS
def simulate(w, pstep, pmoves, pparams, code, radius, los, rewards, states, root_cell, horizon, exploration, rollout,
             h_prey, h_visits, a_n, a_q, a_head, o_obs, o_node, o_next, counts, rng):
    """Run one simulation per row of ``states`` (sampled predator states); returns the simulations run.

    ``counts`` = (history nodes, observation entries) in use; node 0 is the root. The caller guarantees
    room for one node and one entry per simulation.
    """
    path_node = np.empty(horizon + 1, dtype=np.int64)
    path_action = np.empty(horizon + 1, dtype=np.int64)
    path_r = np.empty(horizon + 1, dtype=np.float64)
    state = np.empty(states.shape[1], dtype=np.int32)
    return _simulate(borrowed_world(w), pstep, pmoves, borrowed(pparams), code, radius, los, borrowed(rewards),
                     borrowed(states), root_cell, horizon, exploration, rollout, borrowed(h_prey), borrowed(h_visits),
                     borrowed(a_n), borrowed(a_q), borrowed(a_head), borrowed(o_obs), borrowed(o_node), borrowed(o_next),
                     borrowed(counts), borrowed(rng), borrowed(path_node), borrowed(path_action), borrowed(path_r),
                     borrowed(state))


@numba.njit(cache=False)  # takes the predator's kernels: see _search.PER_PROCESS
def _simulate(w, pstep, pmoves, pparams, code, radius, los, rewards, states, root_cell, horizon, exploration, rollout,
              h_prey, h_visits, a_n, a_q, a_head, o_obs, o_node, o_next, counts, rng, path_node, path_action, path_r, state):
    unseen = w.neighbours.shape[0]
    discount = rewards[1]
    for b in range(states.shape[0]):
        for k in range(states.shape[1]):
            state[k] = states[b, k]
        node = 0
        prey = root_cell
        depth = 0
        leaf = 0.0
        while depth < horizon:
            if node != 0 and h_visits[node] == 0:
                if rollout == 0:
                    leaf = random_rollout(w, pstep, pmoves, pparams, state, prey, horizon - depth, code, radius, los, rewards, rng)
                else:
                    leaf = goal_rollout(w, pstep, pmoves, pparams, state, prey, horizon - depth, code, radius, los, rewards, rng)
                break
            # UCB1 over valid moves; untried ones first, from a random offset
            best = -1
            best_score = -np.inf
            logn = np.log(max(h_visits[node], 1))
            offset = integer(rng, ACTIONS)
            for j in range(ACTIONS):
                a = (j + offset) % ACTIONS
                if move_target(w, prey, a) < 0:
                    continue
                n = a_n[node, a]
                if n == 0:
                    best = a
                    break
                score = a_q[node, a] + exploration * np.sqrt(logn / n)
                if score > best_score:
                    best_score = score
                    best = a
            nxt = move_target(w, prey, best)
            out = play_step(w, pstep, pmoves, pparams, state, prey, nxt, code, radius, los, rng)
            path_node[depth] = node
            path_action[depth] = best
            path_r[depth] = step_reward(out, 1.0, rewards)
            depth += 1
            if out != ONGOING:
                break
            obs = state[0] if w.visible[nxt, state[0]] else unseen
            entry = a_head[node, best]
            while entry >= 0 and o_obs[entry] != obs:
                entry = o_next[entry]
            if entry < 0:
                child = counts[0]
                counts[0] += 1
                h_prey[child] = nxt
                h_visits[child] = 0
                for k in range(ACTIONS):
                    a_n[child, k] = 0
                    a_q[child, k] = 0.0
                    a_head[child, k] = -1
                entry = counts[1]
                counts[1] += 1
                o_obs[entry] = obs
                o_node[entry] = child
                o_next[entry] = a_head[node, best]
                a_head[node, best] = entry
            node = o_node[entry]
            prey = nxt
        if depth < horizon and node != 0 and h_visits[node] == 0:
            h_visits[node] = 1  # the node valued by the rollout now counts as visited
        g = leaf
        for d in range(depth - 1, -1, -1):
            g = path_r[d] + discount * g
            nd = path_node[d]
            a = path_action[d]
            h_visits[nd] += 1
            a_n[nd, a] += 1
            a_q[nd, a] += (g - a_q[nd, a]) / a_n[nd, a]
    return states.shape[0]


class HistoryTree:
    """Preallocated, growable arrays of a POMCP tree (history nodes and observation entries)."""

    def __init__(self, nodes: int = 4096):
        self._alloc(nodes)

    def _alloc(self, nodes: int, keep: dict | None = None) -> None:
        new = {
            "h_prey": np.zeros(nodes, np.int32), "h_visits": np.zeros(nodes, np.int64),
            "a_n": np.zeros((nodes, ACTIONS), np.int64), "a_q": np.zeros((nodes, ACTIONS), np.float64),
            "a_head": np.full((nodes, ACTIONS), -1, np.int64),
            "o_obs": np.zeros(nodes, np.int32), "o_node": np.zeros(nodes, np.int64), "o_next": np.full(nodes, -1, np.int64),
        }
        if keep is not None:
            for k, v in keep.items():
                new[k][: len(v)] = v
        self.a = new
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
        self.problem = problem
        self.params = params
        self.world = problem.world
        self.game = make_game(problem, discount=params.discount)
        self.tree = HistoryTree()
        self._rollout = ROLLOUTS.index(params.rollout)

    def reset(self, rng: np.random.Generator) -> None:
        """Nothing is carried between decisions: every decision searches a fresh tree from the belief."""

    def decide(self, observation: Observation, belief, budget: Budget, rng: np.random.Generator) -> Decision:
        """The valid move with the most visits at the root (ties: higher mean return)."""
        prey = int(observation.prey)
        w = self.world
        if prey == w.goal:
            return Decision(cell=prey, info={"reason": "at goal"})
        horizon = horizon_for(observation, self.params.horizon, self.problem.max_steps)
        g = self.game
        code, radius, los = g.capture
        tree = self.tree
        tree.clear(prey)
        kernel_rng = stream(rng)

        def run(n: int) -> int:
            tree.ensure(n)
            states = np.ascontiguousarray(belief.sample(n, rng), dtype=np.int32)
            return simulate(g.w, g.pstep, g.pmoves, g.pparams, code, radius, los, g.rewards, states, prey, horizon,
                            float(self.params.exploration), self._rollout, *tree.args(), kernel_rng)

        sims, elapsed = run_anytime(run, budget)
        visits = tree.a["a_n"][0].copy()
        q = tree.a["a_q"][0].copy()
        targets = np.array([prey if a == STAY else int(w.neighbours[prey, a]) for a in range(ACTIONS)])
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
