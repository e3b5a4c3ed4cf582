"""The ``pomcp`` planner: Silver & Veness's Partially Observable Monte-Carlo Planning over every move.

Each simulation draws a predator state from the belief (the root's particles), descends the tree of
histories choosing moves by UCB1 (the 6 neighbours and "stay", moves into walls excluded), simulates
the step with the predator's own kernels (goal, capture, the predator's sub-steps), and follows the
child of what the prey would then observe: the predator's cell if it sees it, else "unseen". A new
history node is valued by a rollout (random moves, or the shortest path to the goal) up to the
horizon; returns are discounted and averaged along the path.

The tree lives in preallocated arrays: per history node its prey cell and visit count; per (node,
move) a visit count, a mean return and the head of a linked list of (observation, child) entries
(int32 indices and counts, float64 returns). With ``workers`` > 1 the search is root-parallel: one
tree per thread, the roots' statistics merged; with ``reuse`` a decision starts from the last one's
subtree (docs/planners.md, "POMCP at the paper's budget").
The simulations' kernels are the template :mod:`hexplan_plugins.planners._pomcp_kernels`, bound to
the predator's kernels by :func:`hexplan.kernels.bind` (compiled once, then loaded from disk).

References
----------
.. [1] D. Silver and J. Veness, "Monte-Carlo Planning in Large POMDPs", NeurIPS 2010.
"""

from __future__ import annotations

import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import ClassVar, Literal, get_args

import numpy as np

from hexplan import Budget, Decision, Observation, Problem, Waiting, hookimpl
from hexplan.rng import generator_source, stream

from ._options import top_options
from ._store import carried_over

# the search modules import numba: imported when a planner is built or its parameters checked, so
# that loading the plugin (every command does) stays quick

Rollout = Literal["random", "goal", "free-run"]
ROLLOUTS = get_args(Rollout)


@dataclass(frozen=True)
class PomcpParams:
    """Parameters of ``pomcp`` (``plugins.pomcp:`` in the arena, or ``--set plugins.pomcp.<key>=...``).

    ``exploration``: UCB1 constant in reward units. ``horizon``: steps simulated ahead (capped by the
    steps left). ``rollout``: how a new history node is valued: ``"random"`` (a rollout of uniform valid
    moves, Silver & Veness's default), ``"goal"`` (a rollout along the shortest path to the goal) or
    ``"free-run"`` (no rollout: the return of walking the shortest path to the goal with no predator, cut
    at the horizon; a heuristic that ignores the predator beyond the tree, many times cheaper).
    ``workers``: root-parallel search: that many independent trees, each in its own thread with its own
    random stream drawn from the decision's, their root statistics summed (``"auto"``: one per core
    available). The same seed and the same number of workers give the same decisions; a different
    number gives different ones. ``reuse``: start each decision from the subtree of the last one under
    the move made and what the prey then saw (Silver & Veness's tree reuse; off by default): its
    simulations count on, and a branch budget counts the new ones (``info["reused"]``: the visits kept).
    ``discount``: replaces the arena's in the search when set.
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
    only one its own search has), and so are ``descent`` and ``backup_path``.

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
    descent: Literal["repeat", "once"] = "repeat"
    backup_path: Literal["simulated", "last-best"] = "simulated"
    profile: Literal["default", "lab-2022"] = "default"
    workers: int | Literal["auto"] = 1
    reuse: bool = False

    def __post_init__(self) -> None:
        from ._search import check_choice, check_discount, check_patience, check_positive

        check_choice(self.search, "search", ("hexplan", "lab-2022"))
        check_choice(self.backup, "backup", ("discounted", "same"))
        from ._lab import check_lab_rules

        check_lab_rules(self)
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
        if self.workers != "auto" and (isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1):
            raise ValueError(f"workers must be a whole number >= 1 or 'auto', got {self.workers!r}")
        if self.search == "lab-2022" and self.workers != 1:
            raise ValueError("workers: the lab's search (search: lab-2022) runs on one core; set workers: 1")
        if self.search == "lab-2022" and self.reuse:
            raise ValueError("reuse is a rule of this module's search (search: hexplan), not of the lab's")

    def worker_count(self) -> int:
        """The number of search threads: ``workers``, or with ``"auto"`` the cores this process may use."""
        if self.workers != "auto":
            return int(self.workers)
        try:
            return max(1, len(os.sched_getaffinity(0)))
        except AttributeError:  # not on Linux
            return max(1, os.cpu_count() or 1)


class HistoryTree:
    """Preallocated, growable arrays of a POMCP tree (history nodes and observation entries).

    Indices and counts are int32 (132 bytes a node against 200 with int64: less memory traffic in a
    tree that outgrows the cache), the mean returns stay float64 (they decide ties and UCB1 scores, and
    float32 would change decisions). A simulation adds at most one node and one entry, so no index or
    count exceeds the simulations of one decision: :meth:`ensure` stops the search at :attr:`MAX_NODES`
    (the tree is then full and the decision reports the simulations that ran).
    """

    MAX_NODES: ClassVar[int] = int(np.iinfo(np.int32).max)

    def __init__(self, actions: int, nodes: int = 4096):
        self.actions = actions
        self.counts = np.array([1, 0], np.int64)  # (nodes, entries) in use
        self._alloc(nodes)

    def _alloc(self, nodes: int, keep: dict | None = None) -> None:
        self.a = carried_over({
            "h_prey": np.zeros(nodes, np.int32), "h_visits": np.zeros(nodes, np.int32),
            "a_n": np.zeros((nodes, self.actions), np.int32), "a_q": np.zeros((nodes, self.actions), np.float64),
            "a_head": np.full((nodes, self.actions), -1, np.int32),
            "o_obs": np.zeros(nodes, np.int32), "o_node": np.zeros(nodes, np.int32), "o_next": np.full(nodes, -1, np.int32),
        }, keep)
        self.capacity = nodes
        a = self.a
        self._args = (a["h_prey"], a["h_visits"], a["a_n"], a["a_q"], a["a_head"], a["o_obs"], a["o_node"], a["o_next"],
                      self.counts)
        self._root = (a["h_prey"], a["h_visits"], a["a_n"][0], a["a_q"][0], a["a_head"][0])  # what clear() resets

    def clear(self, root_cell: int) -> None:
        self.counts[0] = 1
        self.counts[1] = 0
        prey, visits, n, q, head = self._root
        prey[0] = root_cell
        visits[0] = 0
        n.fill(0)
        q.fill(0.0)
        head.fill(-1)

    def ensure(self, simulations: int) -> int:
        """Room for up to ``simulations`` more simulations; how many fit (0: the tree is full)."""
        used = max(self.counts.tolist())  # (numpy's max of two costs more than the rest of this method)
        simulations = max(0, min(simulations, self.MAX_NODES - 1 - used))
        need = used + simulations + 1
        if need > self.capacity:
            self._alloc(min(max(need, 2 * self.capacity), self.MAX_NODES), keep=self.a)
        return simulations

    def args(self) -> tuple:
        """The tree's arrays in the order the kernels take them (nodes, moves, entries, counts)."""
        return self._args

    def child(self, action: int, obs: int) -> int:
        """The root's child after ``action`` and observation ``obs`` (-1: never simulated)."""
        a = self.a
        e = int(a["a_head"][0, action])
        while e >= 0 and int(a["o_obs"][e]) != obs:
            e = int(a["o_next"][e])
        return -1 if e < 0 else int(a["o_node"][e])

    def reroot(self, source: "HistoryTree", child: int, kernel) -> int:
        """This tree becomes ``source``'s subtree under node ``child`` (its root); the nodes kept."""
        used = int(source.counts.max())
        if used + 1 > self.capacity:
            self._alloc(max(used + 1, self.capacity))
        self.counts[:] = 0
        return int(kernel(*source.args()[:-1], child, *self.args()))

    def root_lists(self) -> tuple[list[int], list[float]]:
        """The root's visit counts and mean returns per move, as lists."""
        return self.a["a_n"][0].tolist(), self.a["a_q"][0].tolist()

    def root(self) -> tuple[np.ndarray, np.ndarray]:
        """The root's visit counts and mean returns per move (copies)."""
        return self.a["a_n"][0].astype(np.int64), self.a["a_q"][0].copy()


class Pomcp:
    """POMCP over a :class:`hexplan.Problem`; see the module docstring."""

    def __init__(self, problem: Problem, params: PomcpParams):
        from . import _pomcp_kernels
        from ._search import make_game, search_kernels

        workers = params.worker_count() if params.search == "hexplan" else 1
        if problem.world.routes is not None and workers > 1:
            # a large world's routes are computed on demand into one store that the kernels write:
            # threads searching at once would race on it (processes would not)
            from hexplan.errors import InputError

            raise InputError(f"plugins.pomcp.workers: {workers} threads cannot share the on-demand routes of a "
                             f"world of {len(problem.world.free)} cells; use workers: 1 here")
        self.problem = problem
        self.params = params
        self.world = problem.world
        self.game = make_game(problem, discount=params.discount)
        self.kernels = search_kernels(_pomcp_kernels, self.game)
        self.workers = workers
        self.trees = [HistoryTree(_pomcp_kernels.ACTIONS) for _ in range(self.workers)]
        self.tree = self.trees[0]
        self._spares: list[HistoryTree] = []  # reuse: the trees copied into, swapped with self.trees
        self._last: tuple[int, int, int] | None = None  # reuse: prey, step and workers of the last search
        self._last_reused = 0  # reuse: the root visits the current decision kept
        self._active = 1  # the workers the current decision runs
        self._pool: ThreadPoolExecutor | None = None  # started on the first search with workers > 1
        self._pool_pid = 0
        self._sampling = threading.Lock()  # a belief need not be thread-safe: one sample at a time
        self._rollout = ROLLOUTS.index(params.rollout)
        from hexplan._rng_kernels import seed_stream

        from . import _search

        self._search_module = _search  # numba's module, imported here: decide() reads its helpers from it
        self._seed_stream, self._kernel_rng = seed_stream, np.ones(2, np.uint64)
        seed_stream(generator_source(np.random.default_rng(0)), self._kernel_rng)  # loaded now, not in a decision
        # the simulations' rewards with a horizon short of the episode's end, and at it (decision_rewards)
        self._rewards = (_search.rewards_for(self.game, False, params.horizon_value),
                         _search.rewards_for(self.game, True, params.horizon_value))
        code, radius, los = self.game.capture
        # the simulations' arguments that no decision changes, before and after the decision's own
        self._simulate_head = (self.game.w, self.game.pparams, code, radius, los)
        self._fixed_rows = np.zeros((0, len(self.game.pparams)), np.float64)  # every simulation plays the model's parameters
        self._simulate_tail = (float(params.exploration), self._rollout)
        # per cell, the cell each move leads to (-1: a wall), in the kernels' action order
        nb = np.asarray(self.world.neighbours)
        moves = np.empty((nb.shape[0], _pomcp_kernels.ACTIONS), dtype=np.int64)
        for a in range(_pomcp_kernels.ACTIONS):
            moves[:, a] = np.arange(nb.shape[0]) if a == _search.STAY else nb[:, a]
        self._move_targets = moves.tolist()
        self._valid_moves = [[a for a, cell in enumerate(row) if cell >= 0] for row in self._move_targets]
        self._waiting = Waiting(self.world)
        self._report = 0  # options per decision in Decision.options (report_options; 0: none)
        self._lab = None
        if params.search == "lab-2022":
            from ._lab import LabSearch, flat_options

            self._lab = LabSearch(problem, params, *flat_options(self.world), self.game)

    def report_options(self, k: int) -> None:
        """Fill ``Decision.options`` with up to ``k`` root moves from now on (0: stop; see :class:`hexplan.Planner`)."""
        self._report = max(int(k), 0)
        if self._lab is not None:
            self._lab.report = self._report

    def reset(self, rng: np.random.Generator) -> None:
        """Start counting the prey's waiting afresh and forget the last tree (a new episode reuses nothing)."""
        self._waiting.reset()
        self._last = None
        if self._lab is not None:
            self._lab.reset()

    def close(self) -> None:
        """Stop the search threads (if any were started); a later decision starts them again."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __del__(self) -> None:
        pool = getattr(self, "_pool", None)
        if pool is not None:
            pool.shutdown(wait=False)

    def decide(self, observation: Observation, belief, budget: Budget, rng: np.random.Generator) -> Decision:
        """The valid move with the most visits at the root (ties: higher mean return)."""
        if self._lab is not None:
            return self._lab.decide(observation, belief, budget, rng)
        s = self._search_module
        params = self.params
        max_steps = self.problem.max_steps
        prey = int(observation.prey)
        w = self.world
        if prey == w.goal:
            return Decision(cell=prey, info={"reason": "at goal"})
        forced = s.forced_move(w, observation, max_steps, self._waiting, params.patience, params.deadline)
        self._last_reused = 0
        if forced is not None:
            self._last = None
            return Decision(cell=forced[0], info={"reason": forced[1]})
        horizon = s.horizon_for(observation, params.horizon, max_steps)
        rewards = self._rewards[observation.step + horizon >= max_steps]  # decision_rewards, made once
        self._active = 1
        kept = self._reuse(observation) if params.reuse else [False] * self.workers
        if self.workers == 1:
            kernel_rng = self._seed_stream(generator_source(rng), self._kernel_rng)  # stream(rng), into a kept array
            sims, elapsed = self._search(self.tree, belief, budget, rng, kernel_rng, prey, horizon, rewards, kept[0])
            visits, q = self.tree.root_lists()
        else:
            sims, elapsed, visits_a, q_a = self._search_parallel(belief, budget, rng, prey, horizon, rewards, kept)
            visits, q = visits_a.tolist(), q_a.tolist()
        self._last = (prey, int(observation.step), self._active)
        # plain lists: seven moves, where numpy's per-call cost is most of the time
        best = -1
        for a in self._valid_moves[prey]:  # most visits, then the higher mean, then the first
            if best < 0 or visits[a] > visits[best] or (visits[a] == visits[best] and q[a] > q[best]):
                best = a
        if best < 0 or visits[best] == 0:
            return Decision(cell=s.fallback_move(w, prey), branches=sims, elapsed_ms=elapsed)
        nodes = int(self.tree.counts[0]) if self._active == 1 else sum(int(t.counts[0]) for t in self.trees[: self._active])
        info = {"visits": int(visits[best]), "value": float(q[best]), "nodes": nodes}
        if self.workers > 1:
            info["workers"] = self.workers
        if params.reuse:
            info["reused"] = self._last_reused
        options = ()
        if self._report:  # a move's option is its own cell
            moves = self._valid_moves[prey]
            cells = [self._move_targets[prey][a] for a in moves]
            options = top_options(cells, [visits[a] for a in moves], [q[a] for a in moves], self._report, moves.index(best), int)
        return Decision(cell=self._move_targets[prey][best], branches=sims, elapsed_ms=elapsed, info=info, options=options)

    def _reuse(self, observation: Observation) -> list[bool]:
        """Per worker, whether its tree now holds the last decision's subtree under the move made and
        the observation that followed (re-rooted there); the trees not kept are cleared by the search."""
        from ._search import STAY

        kept = [False] * self.workers
        last = self._last
        if last is None or int(observation.step) != last[1] + 1:
            return kept
        before, prey = last[0], int(observation.prey)
        moves = [a for a in range(self.tree.actions) if (before if a == STAY else int(self.world.neighbours[before, a])) == prey]
        if not moves:
            return kept
        seen = int(observation.predator)
        obs = seen if seen >= 0 else int(self.world.neighbours.shape[0])  # the kernels' "unseen"
        while len(self._spares) < self.workers:
            self._spares.append(HistoryTree(self.tree.actions))
        for i in range(last[2]):
            child = self.trees[i].child(moves[0], obs)
            if child <= 0 or int(self.trees[i].a["h_visits"][child]) == 0:
                continue
            self._spares[i].reroot(self.trees[i], child, self.kernels.reroot)
            self.trees[i], self._spares[i] = self._spares[i], self.trees[i]
            kept[i] = True
            self._last_reused += int(self.trees[i].a["h_visits"][0])
        self.tree = self.trees[0]
        return kept

    def _search(self, tree: HistoryTree, belief, budget: Budget, rng: np.random.Generator, kernel_rng: np.ndarray,
                prey: int, horizon: int, rewards: np.ndarray, keep: bool = False) -> tuple[int, float]:
        """Simulations into ``tree`` (cleared first unless ``keep``) until ``budget`` ends; ``(simulations, elapsed ms)``."""
        if not keep:
            tree.clear(prey)
        simulate, head, tail, sampling = self.kernels.simulate, self._simulate_head, self._simulate_tail, self._sampling
        alone = self.workers == 1  # no other thread samples the belief
        fixed = self._fixed_rows

        def run(n: int) -> int:
            n = tree.ensure(n)
            if n == 0:
                return 0
            if alone:
                states, rows = self._search_module.sample_states(belief, n, rng, fixed)
            else:
                with sampling:
                    states, rows = self._search_module.sample_states(belief, n, rng, fixed)
            return simulate(*head, rewards, states, rows, prey, horizon, *tail, *tree.args(), kernel_rng)

        return self._search_module.run_anytime(run, budget)

    def _search_parallel(self, belief, budget: Budget, rng: np.random.Generator, prey: int, horizon: int,
                         rewards: np.ndarray, kept: list[bool]) -> tuple[int, float, np.ndarray, np.ndarray]:
        """Root-parallel search: one tree per worker, each with its own share of a branch budget and its
        own streams drawn from ``rng``; the roots' visits summed and their mean returns pooled."""
        k = self.workers if budget.branches is None else max(1, min(self.workers, int(budget.branches)))
        seeds = rng.integers(0, 2**63, size=self.workers)
        rngs = [np.random.default_rng(int(s)) for s in seeds[:k]]
        streams = [stream(r) for r in rngs]
        shares = [budget] * k
        if budget.branches is not None:
            base, extra = divmod(int(budget.branches), k)
            shares = [Budget(branches=base + (i < extra), ms=budget.ms) for i in range(k)]
        if self._pool is None or self._pool_pid != os.getpid():  # a forked child has none of the parent's threads
            self._pool = ThreadPoolExecutor(max_workers=self.workers - 1, thread_name_prefix="pomcp")
            self._pool_pid = os.getpid()
        trees = self.trees[:k]
        self._active = k
        t0 = time.perf_counter()
        futures = [self._pool.submit(self._search, trees[i], belief, shares[i], rngs[i], streams[i], prey, horizon, rewards, kept[i])
                   for i in range(1, k)]
        results = [self._search(trees[0], belief, shares[0], rngs[0], streams[0], prey, horizon, rewards, kept[0])]
        results += [f.result() for f in futures]
        elapsed = (time.perf_counter() - t0) * 1000.0
        visits = np.zeros(self.tree.actions, np.int64)
        total = np.zeros(self.tree.actions, np.float64)
        for t in trees:
            n, q = t.root()
            visits += n
            total += n * q
        q = np.divide(total, visits, out=np.zeros_like(total), where=visits > 0)
        return sum(r[0] for r in results), elapsed, visits, q


def build(problem: Problem, params: PomcpParams) -> Pomcp:
    """POMCP for ``problem``."""
    return Pomcp(problem, params)


@hookimpl
def register_planners(register):
    register("pomcp", build, params=PomcpParams,
             help="Silver & Veness's POMCP over every move: UCB1, belief particles at the root, rollouts.")
