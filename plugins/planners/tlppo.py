"""The ``tlppo`` planner: Monte-Carlo tree search over Trajectories between Locations where Planning Pays Off.

Espinosa et al.'s TLPPO branches only at LPPOs. From a cell the prey may head to any of that cell's
*options* (the LPPOs of :meth:`hexplan.World.options`; an LPPO is its own option, "wait one step")
and walks the shortest path there; the tree is a tree of such macro-actions. Each branch draws one
predator state from the belief, descends the tree by UCB1 over the options at each LPPO node
(simulating the predator step by step with its own kernels, with capture checks and the goal),
adds one node, and estimates its value by a rollout (by default, the shortest path to the goal with
the predator still simulated) up to the horizon. New options start with ``prior`` virtual visits at
their predator-free return, so that few branches are spent on long detours (docs/planners.md, "Why
TLPPO falls short"). The decision is the first step towards the best root option (``choose``).

The tree is open-loop (a node is a sequence of options, not a history of observations): the prey's
own moves are deterministic, so a node's cell and time are fixed and only the predator varies across
branches. It lives in preallocated arrays, so a branch allocates nothing. The search's kernels are
the template :mod:`hexplan_plugins.planners._tlppo_kernels`, bound to the predator's kernels by
:func:`hexplan.kernels.bind` (compiled once, then loaded from disk).

References
----------
.. [1] J. P. Espinosa, G. Wink, A. Lai, D. Dombeck, M. A. MacIver, "Achieving mouse-level strategic
   evasion performance using real-time computational planning".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal, get_args

import numpy as np

from hexplan import Budget, Decision, Observation, Problem, Waiting, hookimpl
from hexplan.rng import generator_source

from ._options import top_options
from ._store import carried_over

# the search's modules import numba: they are imported when a planner is built or its parameters are
# checked, so that loading the plugin (every command does) stays quick

Rollout = Literal["goal", "options", "none"]
ROLLOUTS = get_args(Rollout)
DetourRule = Literal["margin", "lcb", "paired"]
DETOUR_RULES = get_args(DetourRule)  # the kernels' MARGIN, LCB, PAIRED


@dataclass(frozen=True)
class TlppoParams:
    """Parameters of ``tlppo`` (``plugins.tlppo:`` in the arena, or ``--set plugins.tlppo.<key>=...``).

    ``exploration``: UCB1 constant, in reward units (returns span about capture..goal, -10..10).
    ``horizon``: steps simulated ahead of the decision (capped by the steps left in the episode).
    ``rollout``: value of a new node: ``"goal"`` (walk the shortest path to the goal, the predator
    simulated), ``"options"`` (random options from LPPO to LPPO) or ``"none"`` (0: only the tree counts).
    ``tree_depth``: the most options a branch follows in the tree before its rollout (0: no limit, the
    default until issue 20's sixth look). With 1, the default, the search is flat: each root option is
    valued by its walk and the rollout after it, and no node grows below the root. Against the fast
    predator a tree's second level, its options each tried in turn, blurred the values of the first
    with returns of poor continuations; a flat search gives up routes of several LPPOs that only a
    tree values (docs/planners.md, "Detours on evidence, sixth look").
    ``options``: which LPPOs a cell may branch to: ``"arena"`` (the world's, from the arena's
    ``lppo.options``), ``"unblocked"`` or ``"visible"`` (recomputed over the world's LPPOs).
    ``choose``: the root option decided on: ``"value"`` (the highest mean return among options visited
    at least ``min_visits`` times, by default ``min_share`` of the most visited's) or ``"visits"`` (the
    most visited, the usual MCTS rule).
    ``step_reward``/``discount``/``capture_reward``/``goal_reward``/``timeout_reward``: replace the
    arena's rewards in the search only (reward shaping); ``None`` keeps the arena's.
    ``reuse``: keep the previous decision's subtree under the option taken, its visits scaled by
    ``reuse`` (0: every decision searches a fresh tree; 1: all statistics kept). When the prey is
    still walking to that option, the new root gets it as an extra option if its cell lacks it.
    ``reuse_reset``: when the kept statistics are dropped after all: ``"never"``, or ``"sighting"``
    (a decision at which the predator is in view, or was at the previous decision, searches a fresh
    tree and carries no option for ``commit``: a sighting, or losing one, moves the belief by more
    than the predator's turn, and statistics gathered against the old belief would outweigh the new
    search; docs/planners.md, "Why TLPPO still loses to the fast predator").
    ``reuse_cap``: the kept statistics count for at most this many branches (the kept subtree's visits
    scaled down further to it; 0: no cap). Kept evidence is older than the decision's own: with few
    branches it steadies the choice, with many it only holds the new search back, and a fixed count
    weighs it so at every budget (docs/planners.md, "Detours on evidence, third look").
    ``commit``: while the prey walks to the option it chose, keep heading there unless another
    option's value is higher by more than ``commit`` reward units, or it has too few visits to be
    chosen (``min_visits``) (0: no commitment). The option is added to the root's options as for ``reuse``.
    ``patience``: steps the prey may wait with no predator in view and no progress to the goal before
    it takes one step of the shortest path (0: no limit). Waiting is a choice; waiting forever is not.
    ``horizon_value``: what a simulation cut off by a horizon shorter than the episode is worth:
    ``"free-run"`` (walking on to the goal with no predator) or ``"zero"``; at the episode's end it is
    the timeout reward either way.
    ``detour_margin``: a root option off the shortest path to the goal (a detour, or a wait) is chosen
    only if its value beats the best option on that path by more than this (reward units; 0: off, the
    default since issue 20; it was 1).
    ``shortest_path_arm``: the root gets the goal itself as one more option (unless it has it), whose
    branches walk the shortest path all the way: the fallback's own value, estimated by the same
    search. A first step other than the shortest path's must then beat that arm by ``detour_margin``
    (in place of the best on-path option): with few branches, a route through LPPOs (open, well-seen
    cells) looked as good as the shortest path and was not, against a fast predator in clutter.
    ``arm_until``: the arm is a choice (and the fallback of ``detour_rule``) only until another root
    option has this many branches (0: always). It guards a choice made on thin evidence; once the
    options are each estimated from tens of branches, the arm's walk (which ends the game and grows
    no tree) only stood in their way (docs/planners.md, "Detours on evidence, third look").
    ``detour_rule``: what evidence a detour (or a wait) needs against that fallback: ``"margin"`` (a
    value higher by ``detour_margin``), ``"lcb"`` (its mean less ``detour_z`` standard errors above the
    fallback's mean plus as many: each edge keeps its returns' variance, Welford's) or ``"paired"``
    (the mean of paired differences with the arm, less ``detour_z`` standard errors, above 0; needs
    ``shortest_path_arm`` and ``close_share``).
    ``close_share``: the share of a decision's branches, at its end, spent in pairs on the arm and the
    root's options off the shortest path, the close decision (0: none): ``close_rival`` picks which,
    ``"ucb1"`` (UCB1 among them) or ``"best"`` (the best valued of those tried: the choice's rival). With
    ``close_crn`` the two branches of a pair share the belief's sample and the random stream (common
    random numbers), so that their difference is the prey's route's alone.
    ``prior``: virtual visits each new option starts with, at the return of walking there and on to
    the goal with no predator (0: options start unvisited and are each tried once first). A prior
    makes few branches go to the options that are short ways to the goal and spends the rest
    checking them against the belief's predators.
    ``deadline``: take the shortest path when no other move can reach the goal in time (the lab's
    planner had no such rule).

    ``search``: ``"hexplan"`` (this module's search) or ``"lab-2022"``: the lab's 2022 search
    (:mod:`._lab`): open-loop over target cells, descending whenever the prey reaches its target,
    ``horizon`` time steps and no rollout beyond them, then the ``horizon_value``; it reads
    ``exploration``, ``horizon``, ``backup``, ``choose``, ``horizon_value``, ``patience``, ``deadline``,
    ``options`` and the rewards. ``backup`` (lab search): ``"same"`` (the lab's: the simulation's total
    return averaged into every edge of its path) or ``"discounted"`` (each edge the return from its own
    descent on). ``choose`` adds ``"ucb1"`` (lab search: the lab's final choice, UCB1 with its
    exploration term, so an unvisited option wins: a bug of its program). ``descent`` and
    ``backup_path`` (lab search): two rules of the lab's C++ that ``lab-2022.md`` does not state, as
    :func:`._lab.check_lab_rules` says; off (``"repeat"``, ``"simulated"``) in both profiles.

    ``profile``: a named parameter set; the keys the arena or ``--set`` gives still override it.
    ``lab-2022`` (:attr:`PROFILES`) is the lab's 2022 TLPPO as ``../shared/reference/lab-2022.md`` states
    it: its search with a 50-step horizon and the incompleteness reward -10, same-value backup, UCB1
    with c = 1 and ties at random, its final choice, no prior, no patience, no deadline rule, and its
    rewards ("reward2"); its tree has no depth limit (``tree_depth`` 0). Its belief is the particle
    filter's own ``lab-2022`` profile. ``fixed-margin`` is hexplan's defaults before issue 20
    (``detour_margin`` 1, ``prior`` 3, no reuse, the arm always a choice, a tree of any depth): the
    settings of the results recorded before them.
    """

    PROFILES: ClassVar[dict[str, dict]] = {
        "default": {},
        "lab-2022": {"search": "lab-2022", "horizon": 50, "rollout": "none", "exploration": 1.0, "backup": "same",
                     "choose": "ucb1", "prior": 0, "patience": 0, "horizon_value": "timeout", "deadline": False, "detour_margin": 0.0,
                     "shortest_path_arm": False, "reuse": 0.0, "commit": 0.0, "step_reward": -0.1, "discount": 0.99, "capture_reward": -10.0,
                     "goal_reward": 10.0, "timeout_reward": -10.0, "tree_depth": 0},
        "fixed-margin": {"detour_margin": 1.0, "prior": 3, "reuse": 0.0, "reuse_reset": "never", "reuse_cap": 0, "arm_until": 0,
                         "tree_depth": 0},
    }

    exploration: float = 1.0
    horizon: int = 150
    rollout: Rollout = "goal"
    tree_depth: int = 1
    options: Literal["arena", "unblocked", "visible"] = "arena"
    choose: Literal["value", "visits", "ucb1"] = "value"
    min_visits: int | None = None
    min_share: float = 0.5
    step_reward: float | None = None
    discount: float | None = None
    capture_reward: float | None = None
    goal_reward: float | None = None
    timeout_reward: float | None = None
    reuse: float = 0.7
    reuse_reset: Literal["never", "sighting"] = "sighting"
    commit: float = 0.0
    prior: int = 1
    horizon_value: Literal["free-run", "zero", "timeout"] = "free-run"
    patience: int = 20
    detour_margin: float = 0.0
    detour_rule: DetourRule = "margin"
    detour_z: float = 1.0
    close_share: float = 0.0
    close_crn: bool = True
    close_rival: Literal["ucb1", "best"] = "ucb1"
    shortest_path_arm: bool = True
    arm_until: int = 30
    reuse_cap: int = 100
    deadline: bool = True
    search: Literal["hexplan", "lab-2022"] = "hexplan"
    backup: Literal["discounted", "same"] = "discounted"
    profile: Literal["default", "lab-2022", "fixed-margin"] = "default"
    descent: Literal["repeat", "once"] = "repeat"
    backup_path: Literal["simulated", "last-best"] = "simulated"

    def __post_init__(self) -> None:
        from ._search import check_choice, check_discount, check_patience, check_positive

        check_choice(self.search, "search", ("hexplan", "lab-2022"))
        check_choice(self.backup, "backup", ("discounted", "same"))
        from ._lab import check_lab_rules

        check_lab_rules(self)
        if self.search == "hexplan" and (self.backup == "same" or self.choose == "ucb1"):
            raise ValueError("backup: same and choose: ucb1 are rules of the lab's search: set search: lab-2022")
        check_positive(self.exploration, "exploration", strict=False)
        check_positive(self.horizon, "horizon")
        if self.rollout not in ROLLOUTS:
            raise ValueError(f"rollout must be one of {', '.join(ROLLOUTS)}, got {self.rollout!r}")
        if self.options not in ("arena", "unblocked", "visible"):
            raise ValueError(f"options must be arena, unblocked or visible, got {self.options!r}")
        check_choice(self.choose, "choose", ("value", "visits", "ucb1"))
        if self.min_visits is not None:
            check_positive(self.min_visits, "min_visits")
        if not 0.0 < self.min_share <= 1.0:
            raise ValueError(f"min_share must be in (0, 1], got {self.min_share!r}")
        check_discount(self.discount)
        if not 0.0 <= self.reuse <= 1.0:
            raise ValueError(f"reuse must be in [0, 1], got {self.reuse!r}")
        check_positive(self.commit, "commit", strict=False)
        if self.prior < 0:
            raise ValueError(f"prior must be >= 0, got {self.prior!r}")
        if self.tree_depth < 0:
            raise ValueError(f"tree_depth must be >= 0, got {self.tree_depth!r}")
        check_choice(self.horizon_value, "horizon_value", ("free-run", "zero", "timeout"))
        check_choice(self.reuse_reset, "reuse_reset", ("never", "sighting"))
        if self.reuse_cap < 0:
            raise ValueError(f"reuse_cap must be >= 0, got {self.reuse_cap!r}")
        if self.arm_until < 0:
            raise ValueError(f"arm_until must be >= 0, got {self.arm_until!r}")
        check_patience(self.patience)
        check_positive(self.detour_margin, "detour_margin", strict=False)
        check_choice(self.detour_rule, "detour_rule", DETOUR_RULES)
        check_choice(self.close_rival, "close_rival", ("ucb1", "best"))
        check_positive(self.detour_z, "detour_z", strict=False)
        if not 0.0 <= self.close_share < 1.0:
            raise ValueError(f"close_share must be in [0, 1), got {self.close_share!r}")
        if self.close_share > 0 and not self.shortest_path_arm:
            raise ValueError("close_share pairs options with the shortest path's arm: set shortest_path_arm: true")
        if self.detour_rule == "paired" and not (self.shortest_path_arm and self.close_share > 0):
            raise ValueError("detour_rule: paired compares with the arm in paired branches: set shortest_path_arm: true "
                             "and close_share > 0")


@dataclass(slots=True)  # made at every decision: slots, not frozen (a frozen init sets each field through object)
class _Carry:
    """A decision as the next one sees it: the step it was made at, the cell it sent the prey to, the
    option it headed for, that option's edge (child node, visits, mean return, sum of squared
    deviations) in its tree, and whether the predator was in view."""

    step: int
    cell: int
    target: int
    child: int
    n: int
    q: float
    m2: float = 0.0
    seen: bool = False


def search_workspace(horizon: int, state_size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The working arrays of the search kernel for horizons up to ``horizon``: a branch's path (edges and
    nodes; rewards and discounts) and the state it simulates."""
    depth = int(horizon) + 2
    return np.zeros((2, depth), np.int64), np.zeros((2, depth), np.float64), np.zeros(int(state_size), np.int32)


def pairs_workspace(max_options: int) -> tuple[np.ndarray, np.ndarray]:
    """The search kernel's arrays for paired branches (``close_share``): the root's edges to pair with
    the arm, and per root option the paired differences' count, mean and sum of squared deviations."""
    return np.zeros(max_options, np.int64), np.zeros((3, max_options), np.float64)


class TreeStore:
    """Preallocated, growable arrays of one search tree (nodes and their option edges)."""

    def __init__(self, max_options: int, nodes: int = 1024):
        self.max_options = max(1, max_options)
        self.counts = np.zeros(2, np.int64)  # (nodes, edges) in use
        self._alloc(nodes)

    def _alloc(self, nodes: int, keep: dict | None = None) -> None:
        edges = nodes * self.max_options
        self.a = carried_over({
            "node_cell": np.zeros(nodes, np.int32), "node_time": np.zeros(nodes, np.int32),
            "node_edge0": np.zeros(nodes, np.int64), "node_nedge": np.full(nodes, -1, np.int32),
            "node_visits": np.zeros(nodes, np.int64),
            "edge_target": np.zeros(edges, np.int32), "edge_child": np.full(edges, -1, np.int64),
            "edge_n": np.zeros(edges, np.int64), "edge_q": np.zeros(edges, np.float64), "edge_m2": np.zeros(edges, np.float64),
        }, keep)
        self.capacity = nodes
        self.edge_capacity = edges
        a = self.a
        self._args = (a["node_cell"], a["node_time"], a["node_edge0"], a["node_nedge"], a["node_visits"],
                      a["edge_target"], a["edge_child"], a["edge_n"], a["edge_q"], a["edge_m2"], self.counts)
        self.root_args = (a["node_edge0"], a["node_nedge"], a["edge_target"], a["edge_n"], a["edge_q"])  # choose's

    def clear(self, root_cell: int) -> None:
        self.counts[0] = 1
        self.counts[1] = 0
        a = self.a
        a["node_cell"][0] = root_cell
        a["node_time"][0] = 0
        a["node_nedge"][0] = -1
        a["node_visits"][0] = 0

    def reserve(self, nodes: int) -> None:
        """Room for ``nodes`` nodes and their edges (contents are not kept)."""
        if nodes > self.capacity:
            self._alloc(max(nodes, 2 * self.capacity))

    def ensure(self, branches: int) -> None:
        """Room for ``branches`` more branches (each adds at most one node and one node's edges)."""
        need_nodes = int(self.counts[0]) + branches + 1
        need_edges = int(self.counts[1]) + (branches + 1) * self.max_options
        if need_nodes > self.capacity or need_edges > self.edge_capacity:
            size = max(need_nodes, -(-need_edges // self.max_options), 2 * self.capacity)
            self._alloc(size, keep=self.a)

    def args(self) -> tuple:
        """The tree's arrays in the order the kernels take them (nodes, edges, counts)."""
        return self._args

    def arrays(self) -> tuple:
        """The tree's arrays without ``counts`` (the source of ``copy_subtree``)."""
        return self._args[:-1]

    def root_lists(self) -> tuple[list[int], list[int], list[float]]:
        """(targets, visits, mean returns) of the root's options, as lists."""
        a = self.a
        e0, m = int(a["node_edge0"][0]), int(a["node_nedge"][0])
        if m <= 0:
            return [], [], []
        return a["edge_target"][e0:e0 + m].tolist(), a["edge_n"][e0:e0 + m].tolist(), a["edge_q"][e0:e0 + m].tolist()

    def root_edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(targets, visits, mean returns) of the root's options."""
        a = self.a
        e0, m = int(a["node_edge0"][0]), int(a["node_nedge"][0])
        if m <= 0:
            return np.zeros(0, np.int32), np.zeros(0, np.int64), np.zeros(0)
        sl = slice(e0, e0 + m)
        return a["edge_target"][sl].copy(), a["edge_n"][sl].copy(), a["edge_q"][sl].copy()


class Tlppo:
    """TLPPO over a :class:`hexplan.Problem`; see the module docstring."""

    def __init__(self, problem: Problem, params: TlppoParams):
        self.problem = problem
        self.params = params
        self.world = problem.world
        from hexplan.world.lppo import tlppo_options

        from . import _search, _tlppo_kernels
        from ._search import make_game, search_kernels

        self._search = _search  # numba's module, imported here: decide() reads its helpers from it
        from hexplan._rng_kernels import seed_stream

        self._seed_stream, self._kernel_rng = seed_stream, np.ones(2, np.uint64)

        self.game = make_game(problem, params.step_reward, params.discount, params.capture_reward, params.goal_reward,
                              params.timeout_reward)
        self.kernels = search_kernels(_tlppo_kernels, self.game)
        w = self.world
        if params.options == "arena":
            ptr, idx, self.forward_options = w.options_ptr, w.options_idx, w.forward_options
        else:
            goal = w.goal if problem.arena.lppo.forward else None
            ptr, idx, self.forward_options = tlppo_options(w.lppo, w.distance, w.next_hop, w.visible, w.free,
                                                           params.options, goal)
        self.opt_ptr = np.ascontiguousarray(ptr, dtype=np.int32)
        self.opt_idx = np.ascontiguousarray(idx, dtype=np.int32)
        self._option_counts = np.diff(self.opt_ptr).tolist()  # per cell (a list: read at every decision)
        max_options = int(np.diff(self.opt_ptr).max()) if len(self.opt_ptr) > 1 else 1
        carries = params.reuse > 0 or params.commit > 0
        # a carried option and the shortest path's arm may each be one more than the root cell's own
        extra = carries + bool(params.shortest_path_arm)
        self.tree = TreeStore(max_options + extra)
        self._spare = TreeStore(max_options + extra) if params.reuse > 0 else None
        self._rollout = ROLLOUTS.index(params.rollout)
        code, radius, los = self.game.capture
        # the search's arguments that no decision changes, before and after the decision's own
        self._search_head = (self.game.w, self.game.pparams, code, radius, los)
        self._fixed_rows = np.zeros((0, len(self.game.pparams)), np.float64)  # every branch plays the model's parameters
        self._search_tail = (float(params.exploration), self._rollout, int(params.prior), int(params.tree_depth), self.opt_ptr, self.opt_idx)
        # the search's own working arrays, made once (no allocation in the kernel: one compile less)
        self._workspace = search_workspace(params.horizon, self.game.state_size)
        self._rivals, self._pairs = pairs_workspace(self.tree.max_options)
        self._unpaired = (-1, self._rivals, 0, False, self._pairs, False)  # the search's last arguments, without pairs
        # the choice's arguments (the kernel ``choose``) around the prey's cell and the carried option
        p = params
        # what set_root and choose read of the world: its two tables as the kernels have them (a large
        # world's are empty, its routes on demand behind next_hop: hexplan.world.routes)
        tables = self.game.w.distance, self.game.w.next_hop
        self._distance_goal = (*tables, int(w.goal))
        self._choose_mid = (tables[1], tables[0], int(w.goal), int(p.prior), int(p.min_visits or 0), float(p.min_share), p.choose == "visits",
                            float(p.detour_margin), bool(p.shortest_path_arm))
        self._commit = float(p.commit)
        self._goal, self._arm = int(w.goal), bool(p.shortest_path_arm)  # root_targets'
        # what reuse reads at every decision (_root, _carry), as plain numbers
        self._keep, self._reuse_cap, self._prior = float(p.reuse), int(p.reuse_cap), int(p.prior)
        self._reset_at_sighting = p.reuse_reset == "sighting"
        self._step_gamma = (float(self.game.rewards[0]), float(self.game.rewards[1]))
        # per cell: whether a root there gets the arm added (the goal is not one of its own options)
        self._arm_until = int(p.arm_until)
        owner = np.repeat(np.arange(len(self._option_counts)), self._option_counts)
        added = np.full(len(self._option_counts), bool(p.shortest_path_arm))
        added[owner[self.opt_idx == w.goal]] = False
        added[w.goal] = False
        self._arm_added = added.tolist()
        self._rule = (DETOUR_RULES.index(p.detour_rule), float(p.detour_z))
        # the search's rewards with a horizon short of the episode's end, and at it (decision_rewards)
        self._rewards = (_search.rewards_for(self.game, False, p.horizon_value), _search.rewards_for(self.game, True, p.horizon_value))
        self._fresh_targets: dict[int, np.ndarray | None] = {}  # per prey cell: a fresh root's options (None: its own)
        self._walking_roots: dict[tuple[int, int], tuple[np.ndarray, int]] = {}  # per (cell, carried option), _walking_root's
        self._stack = np.empty((1024, 2), dtype=np.int64)  # the subtree walks' scratch (copy_subtree, reroot_*), grown as the trees grow
        self._last: _Carry | None = None
        self._unreachable = 0  # nodes of the tree left behind by re-rooting it in place (_carry)
        self._waiting = Waiting(self.world)
        self._report = 0  # options per decision in Decision.options (report_options; 0: none)
        self._lab = None
        if params.search == "lab-2022":
            from ._lab import LabSearch

            self._lab = LabSearch(problem, params, self.opt_ptr, self.opt_idx, self.game)
        else:
            self._load_kernels()

    def report_options(self, k: int) -> None:
        """Fill ``Decision.options`` with up to ``k`` root options from now on (0: stop; see :class:`hexplan.Planner`)."""
        self._report = max(int(k), 0)
        if self._lab is not None:
            self._lab.report = self._report

    def _load_kernels(self) -> None:
        """Call once, on a throwaway root, the kernels a decision calls around its search (loaded from disk
        now, not in the first decision that needs them: a root with the arm may come late in an episode)."""
        start = int(self.world.start)
        self._seed_stream(generator_source(np.random.default_rng(0)), self._kernel_rng)
        self._set_root(self.tree, start, self._root_targets(start), 1, self.game.rewards.copy())
        self._choose(start, -1)
        if self.params.reuse > 0:  # reuse's carried roots (the roots they set up are cleared by the next decision)
            one = (self.game.rewards.copy(), start, np.array([start], np.int32), 1, int(self.params.prior))
            self.kernels.carry_walking(*self._distance_goal, *one, *self.tree.arrays(), *self._spare.args(), 0, 0, 0.0, 0.0, -1, 1.0,
                                       self._stack)
            self.kernels.reroot_walking(*self._distance_goal, *one, *self.tree.args(), 0, 0, 0.0, 0.0, -1, 1.0, self._stack)
            self.kernels.reroot_at(*self.tree.args(), 0, 1.0, self._stack)
            self.tree.clear(start)
        self.kernels.pair_targets(*self.tree.root_args[:3], *self._choose_mid[:2], start, self._choose_mid[2], self._rivals)

    def _choose(self, prey: int, carried: int) -> int:
        """The kernel ``choose`` on the root of ``self.tree`` (its edge offset; -1: none)."""
        return self.kernels.choose(*self.tree.root_args, *self._choose_mid[:2], prey, *self._choose_mid[2:], carried, self._commit,
                                   *self._rule, self.tree.a["edge_m2"], self._pairs,
                                   self._arm_until if self._arm_added[prey] else 0)

    def options(self, cell: int) -> np.ndarray:
        return self.opt_idx[self.opt_ptr[cell] : self.opt_ptr[cell + 1]]

    def setup(self) -> dict:
        """The options rule in use and the ``(cell, option)`` pairs added to keep a way forward."""
        rule = self.problem.arena.lppo.options if self.params.options == "arena" else self.params.options
        return {"options": rule, "forward_options": self.forward_options.tolist()}

    def reset(self, rng: np.random.Generator) -> None:
        """Forget the previous episode's last decision (what ``reuse`` and ``commit`` carry) and its waiting."""
        self._last = None
        self._waiting.reset()
        if self._lab is not None:
            self._lab.reset()

    def _root(self, observation: Observation, steps_left: int, rewards: np.ndarray) -> _Carry | None:
        """Set up the tree's root for ``observation``; the previous decision when it carries over.

        Without ``reuse`` or ``commit``, or when the prey is not where the previous decision sent it
        (a new episode, a lost step), the root is fresh and its options are expanded by the search.
        ``steps_left`` and ``rewards`` are the decision's search horizon and rewards (a root set up
        here gets the prior the search would give it).
        """
        prey = int(observation.prey)
        last, self._last = self._last, None
        self._unreachable = 0
        if (last is None or last.step + 1 != observation.step or last.cell != prey
                or (self._reset_at_sighting and (last.seen or observation.predator >= 0))):
            self._fresh_root(prey, steps_left, rewards)
            return None
        walking = prey != last.target
        if self._keep > 0:
            self._carry(last, prey, walking, steps_left, rewards)
        elif walking:
            self._set_root(self.tree, prey, self._walking_root(prey, last.target)[0], steps_left, rewards)
        else:
            self._fresh_root(prey, steps_left, rewards)
        return last if walking else None

    def _carry(self, last: _Carry, prey: int, walking: bool, steps_left: int, rewards: np.ndarray) -> None:
        """``reuse``: the root at ``prey`` keeps ``last``'s option (walking on) or its subtree (reached).

        While the tree is at most half full it is re-rooted in place, and what the new root no longer
        reaches stays behind, unused. Otherwise what it reaches is copied into the spare tree, which
        compacts it. Both keep the same statistics.
        """
        tree = self.tree
        nodes, edges = tree.counts.tolist()
        if len(self._stack) < nodes:
            self._stack = np.empty((2 * nodes, 2), dtype=np.int64)
        stack = self._stack
        keep, cap = self._keep, self._reuse_cap
        if cap > 0:
            kept = last.n if walking else (int(tree.a["node_visits"][last.child]) if last.child >= 0 else 0)
            if kept * keep > cap:
                keep = cap / kept
        if not walking and last.child < 0:
            tree.clear(prey)
            return
        if walking:
            targets, e = self._walking_root(prey, last.target)
            step, gamma = self._step_gamma
            # the step already taken was survived: its reward comes out of the option's mean
            carried = (e, int(last.n * keep + 0.5), (last.q - step) / gamma, last.m2 * keep / gamma ** 2, last.child, keep, stack)
            root = (*self._distance_goal, rewards, prey, targets, steps_left, self._prior)
        if 2 * nodes <= tree.capacity and 2 * edges <= tree.edge_capacity:
            reached = (self.kernels.reroot_walking(*root, *tree.args(), *carried) if walking
                       else self.kernels.reroot_at(*tree.args(), last.child, keep, stack))
            self._unreachable = nodes - reached
            return
        new = self._spare
        new.reserve(nodes + 1)
        if walking:
            self.kernels.carry_walking(*root, *tree.arrays(), *new.args(), *carried)
        else:
            new.clear(prey)
            new.a["node_nedge"][0] = -1
            self.kernels.copy_subtree(*tree.arrays(), *new.args(), last.child, 0, keep, stack)
        self.tree, self._spare = new, tree

    def _fresh_root(self, prey: int, steps_left: int, rewards: np.ndarray) -> None:
        """A root with no statistics: left for the search to expand, unless the shortest path's arm
        must be added to the cell's own options (those roots' targets are kept per cell)."""
        targets = self._fresh_targets.get(prey, False)
        if targets is False:
            targets = self._root_targets(prey)
            targets = self._fresh_targets[prey] = None if len(targets) == self._option_counts[prey] else targets
        if targets is None:
            self.tree.clear(prey)
        else:
            self._set_root(self.tree, prey, targets, steps_left, rewards)

    def _set_root(self, store: TreeStore, prey: int, targets: np.ndarray, steps_left: int, rewards: np.ndarray) -> None:
        """Clear ``store`` to a root at ``prey`` with options ``targets`` and the prior the search gives
        the options it expands (the kernel ``set_root``)."""
        self.kernels.set_root(*self._distance_goal, rewards, prey, targets, steps_left, self._prior, *store.args())

    def _walking_root(self, prey: int, carried: int) -> tuple[np.ndarray, int]:
        """The options of a root at ``prey`` on the way to ``carried`` (:meth:`_root_targets`) and the
        index of ``carried`` among them, made once per pair."""
        key = (prey, carried)
        got = self._walking_roots.get(key)
        if got is None:
            got = self._walking_roots[key] = self.kernels.root_targets(self.opt_ptr, self.opt_idx, prey, carried, self._goal, self._arm)
        return got

    def _root_targets(self, prey: int) -> np.ndarray:
        """The options of a fresh root: the cell's own and the shortest path's arm (a new, writable
        array: the kernel ``set_root`` is compiled for those)."""
        return self.kernels.root_targets(self.opt_ptr, self.opt_idx, prey, -1, self._goal, self._arm)[0]

    def decide(self, observation: Observation, belief, budget: Budget, rng: np.random.Generator) -> Decision:
        """The first step towards the best root option (see ``TlppoParams.choose``)."""
        if self._lab is not None:
            return self._lab.decide(observation, belief, budget, rng)
        s = self._search
        params = self.params
        max_steps = self.problem.max_steps
        prey = int(observation.prey)
        w = self.world
        if prey == w.goal or self._option_counts[prey] == 0:
            return Decision(cell=s.fallback_move(w, prey), info={"reason": "no options"})
        forced = s.forced_move(w, observation, max_steps, self._waiting, params.patience, params.deadline)
        if forced is not None:
            self._last = None
            return Decision(cell=forced[0], info={"reason": forced[1]})
        horizon = s.horizon_for(observation, params.horizon, max_steps)
        rewards = self._rewards[observation.step + horizon >= max_steps]  # decision_rewards, made once
        carried = self._root(observation, horizon, rewards)
        tree = self.tree
        kernel_rng = self._seed_stream(generator_source(rng), self._kernel_rng)  # stream(rng), into a kept array
        search, head, tail, workspace = self.kernels.search, self._search_head, self._search_tail, self._workspace

        unpaired = self._unpaired

        fixed = self._fixed_rows

        def run(n: int) -> int:
            tree.ensure(n)
            states, rows = s.sample_states(belief, n, rng, fixed)
            return search(*head, rewards, states, rows, prey, horizon, *tail, *tree.args(), kernel_rng, *workspace, *unpaired)

        share = params.close_share
        if share <= 0:
            branches, elapsed = s.run_anytime(run, budget)
        else:
            branches, elapsed = self._search_then_pair(run, budget, share, prey, belief, rng, search, head, tail, rewards, horizon,
                                                       kernel_rng, workspace)
        a = tree.a
        best = self._choose(prey, -1 if carried is None else carried.target)
        if best < 0:
            return Decision(cell=s.fallback_move(w, prey), branches=branches, elapsed_ms=elapsed)
        e = int(a["node_edge0"][0]) + best
        target, visits, value = int(a["edge_target"][e]), max(int(a["edge_n"][e]) - params.prior, 0), float(a["edge_q"][e])
        cell = prey if target == prey else int(w.next_hop[prey, target])
        if params.reuse > 0 or params.commit > 0:
            self._last = _Carry(int(observation.step), cell, target, int(a["edge_child"][e]), visits, value, float(a["edge_m2"][e]),
                                observation.predator >= 0)
        return Decision(cell=cell, branches=branches, elapsed_ms=elapsed,
                        info={"option": target, "visits": visits, "value": value, "nodes": int(tree.counts[0]) - self._unreachable},
                        options=self._root_options(prey, best) if self._report else ())

    def _root_options(self, prey: int, chosen: int) -> tuple:
        """The root's most visited options and the ``chosen`` one as ``Decision.options`` (the prior's
        virtual visits left out)."""
        targets, visits, values = self.tree.root_lists()
        prior, hop = self.params.prior, self.world.next_hop
        return top_options(targets, [max(n - prior, 0) for n in visits], values, self._report, chosen,
                           lambda t: prey if t == prey else int(hop[prey, t]))

    def _search_then_pair(self, run, budget: Budget, share: float, prey: int, belief, rng, search, head, tail, rewards, horizon,
                          kernel_rng, workspace) -> tuple[int, float]:
        """The search of ``run`` for the budget less ``share`` of it, then that share in pairs of branches
        on the arm and the root's options off the shortest path (``close_share``); (branches, ms)."""
        s, tree = self._search, self.tree
        first = Budget(branches=None if budget.branches is None else max(1, budget.branches - 2 * int(budget.branches * share / 2)),
                       ms=None if budget.ms is None else budget.ms * (1.0 - share))
        branches, elapsed = s.run_anytime(run, first)
        self._pairs[:] = 0.0
        arm, n_rivals = self.kernels.pair_targets(*tree.root_args[:3], *self._choose_mid[:2], prey, self._choose_mid[2], self._rivals)
        left = Budget(branches=None if budget.branches is None else budget.branches - branches,
                      ms=None if budget.ms is None else budget.ms - elapsed)
        if arm < 0 or (left.branches is not None and left.branches < 2) or (left.ms is not None and left.ms <= 0):
            return branches, elapsed
        crn = bool(self.params.close_crn)
        pairs = (arm, self._rivals, n_rivals, crn, self._pairs, self.params.close_rival == "best")

        def run_pairs(n: int) -> int:
            k = max(1, n // 2)
            tree.ensure(2 * k)
            sample, sample_rows = s.sample_states(belief, k if crn else 2 * k, rng, self._fixed_rows)
            states = np.repeat(sample, 2, axis=0) if crn else sample
            rows = np.repeat(sample_rows, 2, axis=0) if crn and sample_rows.shape[0] else sample_rows
            return search(*head, rewards, states, rows, prey, horizon, *tail, *tree.args(), kernel_rng, *workspace, *pairs)

        more, ms = s.run_anytime(run_pairs, left, first_chunk=2)
        return branches + more, elapsed + ms


def build(problem: Problem, params: TlppoParams) -> Tlppo:
    """TLPPO for ``problem``."""
    return Tlppo(problem, params)


@hookimpl
def arena_warnings(arena, world, warn):
    """Dead ends of the options graph of ``plugins.tlppo.options``, when it overrides the arena's rule."""
    from hexplan.lint import options_warning
    from hexplan.world.lppo import tlppo_options

    rule = (arena.plugins.get("tlppo") or {}).get("options", "arena")
    if rule not in ("unblocked", "visible") or rule == arena.lppo.options:
        return
    goal = world.goal if arena.lppo.forward else None
    ptr, idx, forward = tlppo_options(world.lppo, world.distance, world.next_hop, world.visible, world.free, rule, goal)
    options_warning(world, ptr, idx, forward, rule, arena.lppo.forward, "plugins.tlppo.options", warn)


@hookimpl
def register_planners(register):
    register("tlppo", build, params=TlppoParams,
             help="MCTS over shortest-path trajectories between LPPOs (Espinosa et al.), UCB1, belief-sampled branches.")
