"""The lab's 2022 search, shared by ``tlppo`` and ``pomcp`` (``search: lab-2022``, their ``lab-2022`` profile).

The lab's simulator ran one search for both planners (``../shared/reference/lab-2022.md``, "The
search"); only the options differ: TLPPO's are the options graph over the LPPO set (an LPPO is its own
option, a wait), POMCP's ("flat") the 6-neighbour moves with no wait (:func:`flat_options`). The tree
is open-loop over target cells and rebuilt at every decision; its kernels are the template
:mod:`hexplan_plugins.planners._lab_kernels`, bound to the predator's kernels.

The planners keep what surrounds a search: the belief it samples from, the budget, the forced moves
(``patience`` and the deadline rule, both off in the lab's profile) and the choice of the root edge.
"""

from __future__ import annotations

import numpy as np

from hexplan import Budget, Decision, Observation, Problem, Waiting
from hexplan.kernels import bind
from hexplan.rng import stream

from . import _lab_kernels
from ._search import decision_rewards, fallback_move, forced_move, make_game, run_anytime
from ._options import top_options
from ._store import carried_over

BACKUPS = ("same", "discounted")
CHOICES = ("ucb1", "visits", "value")


def flat_options(w) -> tuple[np.ndarray, np.ndarray]:
    """The options graph of the lab's flat POMCP: every free neighbour of a cell, no wait (CSR arrays)."""
    nb = np.asarray(w.neighbours)
    ptr = np.zeros(len(nb) + 1, dtype=np.int32)
    rows = [row[row >= 0] for row in nb]
    ptr[1:] = np.cumsum([len(r) for r in rows])
    idx = np.concatenate(rows).astype(np.int32) if rows else np.zeros(0, np.int32)
    return ptr, idx


class TargetTree:
    """Growable arrays of an open-loop tree over target cells (nodes and their option edges)."""

    def __init__(self, max_options: int, nodes: int = 4096):
        self.max_options = max(1, int(max_options))
        self.counts = np.array([1, 0], dtype=np.int64)
        self._alloc(nodes)

    def _alloc(self, nodes: int, keep: dict | None = None) -> None:
        edges = nodes * self.max_options
        self.a = carried_over({
            "node_cell": np.zeros(nodes, np.int32), "node_edge0": np.zeros(nodes, np.int64),
            "node_nedge": np.full(nodes, -1, np.int32), "node_visits": np.zeros(nodes, np.int64),
            "edge_target": np.zeros(edges, np.int32), "edge_child": np.full(edges, -1, np.int64),
            "edge_n": np.zeros(edges, np.int64), "edge_q": np.zeros(edges, np.float64),
        }, keep)
        self.capacity = nodes

    def clear(self, root_cell: int) -> None:
        self.counts[:] = (1, 0)
        a = self.a
        a["node_cell"][0] = root_cell
        a["node_nedge"][0] = -1
        a["node_visits"][0] = 0

    def ensure(self, simulations: int, horizon: int) -> None:
        """Room for ``simulations`` more simulations, each adding at most ``horizon + 2`` nodes."""
        need = int(self.counts[0]) + simulations * (horizon + 2) + 1
        if need > self.capacity or int(self.counts[1]) + need * self.max_options > len(self.a["edge_n"]):
            self._alloc(max(need, 2 * self.capacity), keep=self.a)

    def args(self) -> tuple:
        a = self.a
        return (a["node_cell"], a["node_edge0"], a["node_nedge"], a["node_visits"], a["edge_target"], a["edge_child"],
                a["edge_n"], a["edge_q"], self.counts)

    def root(self) -> tuple[int, int]:
        """(first edge, number of edges) of the root (0 edges before any simulation)."""
        return int(self.a["node_edge0"][0]), max(int(self.a["node_nedge"][0]), 0)


class LabSearch:
    """One planner's lab-2022 search over the options graph ``(opt_ptr, opt_idx)``.

    ``params`` is the planner's parameter dataclass; it reads ``horizon`` (time steps, not capped by the
    episode's end: the lab's search did not know it), ``exploration`` (UCB1's c), ``backup``, ``choose``
    (``ucb1``: the lab's final choice, exploration term included, so an unvisited root option wins),
    ``horizon_value``, ``patience`` and ``deadline``. ``game`` carries the rewards (see :func:`make_game`).
    """

    def __init__(self, problem: Problem, params, opt_ptr: np.ndarray, opt_idx: np.ndarray, game=None):
        if params.backup not in BACKUPS:
            raise ValueError(f"backup must be one of {', '.join(BACKUPS)}, got {params.backup!r}")
        if params.choose not in CHOICES:
            raise ValueError(f"choose must be one of {', '.join(CHOICES)}, got {params.choose!r}")
        self.problem = problem
        self.params = params
        self.world = problem.world
        self.game = game if game is not None else make_game(problem)
        pm = problem.predator
        self.kernels = bind(_lab_kernels, predator_step=pm.step, predator_moves=pm.moves)
        self.opt_ptr = np.ascontiguousarray(opt_ptr, dtype=np.int32)
        self.opt_idx = np.ascontiguousarray(opt_idx, dtype=np.int32)
        most = int(np.diff(self.opt_ptr).max()) if len(self.opt_ptr) > 1 else 1
        self.tree = TargetTree(most)
        self._waiting = Waiting(self.world)
        self.report = 0  # options per decision in Decision.options (the planner's report_options)

    def reset(self) -> None:
        self._waiting.reset()

    def decide(self, observation: Observation, belief, budget: Budget, rng: np.random.Generator) -> Decision:
        p = self.params
        w = self.world
        prey = int(observation.prey)
        if prey == w.goal or self.opt_ptr[prey + 1] == self.opt_ptr[prey]:
            return Decision(cell=fallback_move(w, prey), info={"reason": "no options"})
        forced = forced_move(w, observation, self.problem.max_steps, self._waiting, p.patience, p.deadline)
        if forced is not None:
            return Decision(cell=forced[0], info={"reason": forced[1]})
        horizon = int(p.horizon)
        rewards = decision_rewards(self.game, observation, horizon, self.problem.max_steps, p.horizon_value)
        code, radius, los = self.game.capture
        tree = self.tree
        tree.clear(prey)
        kernel_rng = stream(rng)
        backup = _lab_kernels.SAME if p.backup == "same" else _lab_kernels.DISCOUNTED

        def run(n: int) -> int:
            states = np.ascontiguousarray(belief.sample(n, rng), dtype=np.int32)
            if len(states) == 0:
                return 0  # no particle left: the shortest path (the lab's rule)
            tree.ensure(len(states), horizon)
            return self.kernels.search(self.game.w, self.game.pparams, code, radius, los, rewards, states, prey, horizon,
                                       float(p.exploration), backup, self.opt_ptr, self.opt_idx, *tree.args(), kernel_rng)

        sims, elapsed = run_anytime(run, budget)
        e0, m = tree.root()
        a = tree.a
        n, q = a["edge_n"][e0:e0 + m], a["edge_q"][e0:e0 + m]
        if m == 0 or sims == 0:
            return Decision(cell=fallback_move(w, prey), branches=sims, elapsed_ms=elapsed, info={"reason": "no particles"})
        if p.choose == "ucb1":
            best = int(self.kernels.choose_ucb1(e0, m, a["node_visits"][0], a["edge_n"], a["edge_q"], float(p.exploration),
                                                kernel_rng)) - e0
        elif p.choose == "visits":
            best = int(np.lexsort((-q, -n))[0])
        else:
            visited = np.flatnonzero(n > 0)
            best = int(visited[np.argmax(q[visited])])
        target = int(a["edge_target"][e0 + best])
        cell = prey if target == prey else int(w.next_hop[prey, target])
        options = ()
        if self.report:
            def cell_of(t: int) -> int:
                hop = prey if t == prey else int(w.next_hop[prey, t])
                return hop if hop >= 0 else prey

            options = top_options(a["edge_target"][e0:e0 + m].tolist(), n.tolist(), q.tolist(), self.report, best, cell_of)
        return Decision(cell=cell if cell >= 0 else prey, branches=sims, elapsed_ms=elapsed,
                        info={"option": target, "visits": int(n[best]), "value": float(q[best]), "nodes": int(tree.counts[0])},
                        options=options)
