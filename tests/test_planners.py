"""TLPPO and POMCP: sanity of their decisions on small arenas, budgets, anytime answers, seeds, params.

Beliefs are tiny stand-ins defined here (the predator's true state, or uniform over hidden cells), so
that these tests judge the planners alone.
"""

from __future__ import annotations

import textwrap

import numpy as np
import pytest

from hexplan import NO_CELL, Budget, ConfigError, Observation
from hexplan.arena import load_arena
from hexplan.assemble import make_component, make_problem
from hexplan.rng import stream
from hexplan_plugins.planners import _search
from hexplan_plugins.planners._search import CAPTURE, GOAL, ONGOING, make_game, run_anytime, valid_moves
from hexplan_plugins.planners.pomcp import Pomcp, PomcpParams
from hexplan_plugins.planners.tlppo import Tlppo, TlppoParams, TreeStore


class KnownPredator:
    """A belief that is certain of the predator's state."""

    def __init__(self, state):
        self.state = np.asarray(state, dtype=np.int32)

    def sample(self, n, rng):
        return np.tile(self.state, (n, 1))


class HiddenUniform:
    """A belief uniform over the free cells the prey does not see (the predator heading where it is)."""

    def __init__(self, world, prey):
        self.cells = np.flatnonzero(world.free & ~world.visible[prey]).astype(np.int32)

    def sample(self, n, rng):
        c = rng.choice(self.cells, size=n)
        return np.stack([c, c], axis=1).astype(np.int32)


def arena(tmp_path, body: str):
    path = tmp_path / "arena.yaml"
    path.write_text(textwrap.dedent(body))
    return load_arena(path)


@pytest.fixture(scope="module")
def open_problem(tmp_path_factory):
    """Radius 4, no obstacles, start west, goal east; a chasing predator as fast as the prey."""
    return make_problem(arena(tmp_path_factory.mktemp("open"), """
        name: open4
        layout: {radius: 4}
        start: [-8, 0]
        goal: [8, 0]
        capture: {rule: same-cell}
        predator: {speed: 1.0, randomness: 0.0}
        """))


@pytest.fixture(scope="module")
def still_problem(tmp_path_factory):
    """As ``open_problem`` but the predator hardly moves (0.01 cells a step)."""
    return make_problem(arena(tmp_path_factory.mktemp("still"), """
        name: still4
        layout: {radius: 4}
        start: [-8, 0]
        goal: [8, 0]
        capture: {rule: same-cell}
        predator: {speed: 0.01, randomness: 0.0}
        """))


@pytest.fixture(scope="module")
def walled_problem(tmp_path_factory):
    """Radius 5 with a wall across the middle, open at both ends (sight lines blocked)."""
    return make_problem(arena(tmp_path_factory.mktemp("walled"), """
        name: walled5
        layout: {radius: 5}
        start: [-10, 0]
        goal: [10, 0]
        obstacles: [{line: [[0, -4], [0, 4]]}]
        predator: {speed: 1.0, randomness: 0.0}
        """))


def planners(problem):
    return [Tlppo(problem, TlppoParams()), Pomcp(problem, PomcpParams())]


def _find(problem, x, y):
    """The id of the cell at doubled coordinates (x, y)."""
    return int(problem.world.grid.id_of(x, y))


# -- the turn kernels -------------------------------------------------------------------------------

def test_play_step_follows_the_engine_turn_order(open_problem):
    g = make_game(open_problem)
    w = g.w
    code, radius, los = g.capture
    rng = stream(np.random.default_rng(0))
    goal = w.goal
    before_goal = int(w.next_hop[goal, w.start])
    # reaching the goal wins even with the predator on the way in
    state = np.array([goal, goal], np.int32)
    assert g.turn.play_step(w, g.pparams, state, before_goal, goal, code, radius, los, rng) == GOAL
    # stepping onto the predator is a capture before it moves
    prey = int(w.start)
    nxt = int(w.next_hop[prey, goal])
    state = np.array([nxt, nxt], np.int32)
    assert g.turn.play_step(w, g.pparams, state, prey, nxt, code, radius, los, rng) == CAPTURE
    # a predator two cells ahead, chasing, closes to one and does not catch: the step goes on
    far = int(w.next_hop[nxt, goal])
    state = np.array([far, far], np.int32)
    out = g.turn.play_step(w, g.pparams, state, prey, nxt, code, radius, los, rng)
    assert out == CAPTURE  # it moved onto the prey's new cell: capture after its sub-step
    state = np.array([int(w.next_hop[far, goal]), nxt], np.int32)
    out = g.turn.play_step(w, g.pparams, state, prey, nxt, code, radius, los, rng)
    assert out == ONGOING and w.distance[state[0], nxt] == 1


# -- sanity -------------------------------------------------------------------------------------------

@pytest.mark.parametrize("which", ["tlppo", "pomcp"])
def test_heads_to_the_goal_when_nothing_threatens(still_problem, which):
    w = still_problem.world
    # a motionless predator in a corner far from the straight line
    corner = _find(still_problem, 4, 4)
    belief = KnownPredator([corner, corner])
    # POMCP's random rollouts rarely find a goal 8 steps away, so every move looks alike to it after
    # a few thousand simulations: it is judged with the shortest-path rollout here
    planner = Tlppo(still_problem, TlppoParams()) if which == "tlppo" else Pomcp(still_problem, PomcpParams(rollout="goal"))
    rng = np.random.default_rng(1)
    prey = int(w.start)
    for step in range(6):
        d = planner.decide(Observation(step, prey), belief, Budget(branches=2000), rng)
        assert w.distance[d.cell, w.goal] == w.distance[prey, w.goal] - 1, (step, prey, d)
        prey = d.cell


@pytest.mark.parametrize("which", ["tlppo", "pomcp"])
def test_does_not_step_towards_a_predator_seen_between_prey_and_goal(open_problem, which):
    w = open_problem.world
    centre = _find(open_problem, 0, 0)
    prey = _find(open_problem, -4, 0)
    assert w.visible[prey, centre]
    belief = KnownPredator([centre, prey])
    planner = dict(zip(["tlppo", "pomcp"], planners(open_problem)))[which]
    rng = np.random.default_rng(2)
    d = planner.decide(Observation(0, prey, predator=centre), belief, Budget(branches=3000), rng)
    assert w.distance[d.cell, centre] >= w.distance[prey, centre], d
    # and the shortest path would have walked straight at it
    assert w.distance[int(w.next_hop[prey, w.goal]), centre] < w.distance[prey, centre]


@pytest.mark.parametrize("which", ["tlppo", "pomcp"])
def test_decisions_are_valid_moves_from_anywhere(walled_problem, which):
    w = walled_problem.world
    planner = dict(zip(["tlppo", "pomcp"], planners(walled_problem)))[which]
    rng = np.random.default_rng(3)
    free = w.free_cells
    for k in range(25):
        prey = int(rng.choice(free))
        belief = HiddenUniform(w, prey) if k % 2 else KnownPredator([int(rng.choice(free)), prey])
        d = planner.decide(Observation(k, prey), belief, Budget(branches=int(rng.integers(1, 200))), rng)
        assert d.cell in valid_moves(w, prey), (prey, d)


@pytest.mark.parametrize("which", ["tlppo", "pomcp"])
def test_branch_budget_is_exact(walled_problem, which):
    w = walled_problem.world
    planner = dict(zip(["tlppo", "pomcp"], planners(walled_problem)))[which]
    rng = np.random.default_rng(4)
    belief = HiddenUniform(w, int(w.start))
    for n in (1, 7, 100, 2500):
        assert planner.decide(Observation(0, int(w.start)), belief, Budget(branches=n), rng).branches == n
        both = planner.decide(Observation(0, int(w.start)), belief, Budget(branches=n, ms=10_000.0), rng)
        assert both.branches == n


@pytest.mark.parametrize("which", ["tlppo", "pomcp"])
def test_tiny_millisecond_budget_still_answers(walled_problem, which):
    w = walled_problem.world
    planner = dict(zip(["tlppo", "pomcp"], planners(walled_problem)))[which]
    rng = np.random.default_rng(5)
    prey = int(w.start)
    d = planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(ms=0.01), rng)
    assert d.cell in valid_moves(w, prey)
    assert d.branches >= 1


@pytest.mark.parametrize("which", ["tlppo", "pomcp"])
def test_reproducible_from_seed(walled_problem, which):
    w = walled_problem.world
    prey = int(w.start)

    def decisions(seed):
        planner = dict(zip(["tlppo", "pomcp"], planners(walled_problem)))[which]
        rng = np.random.default_rng(seed)
        belief = HiddenUniform(w, prey)
        return [(d.cell, d.info) for d in (planner.decide(Observation(i, prey), belief, Budget(branches=300), rng) for i in range(3))]

    assert decisions(11) == decisions(11)
    assert decisions(11) != decisions(12)  # the root values depend on the samples


def test_tree_grows_past_its_first_allocation(walled_problem):
    w = walled_problem.world
    prey = int(w.start)
    tlppo, pomcp = planners(walled_problem)
    rng = np.random.default_rng(6)
    belief = HiddenUniform(w, prey)
    d = pomcp.decide(Observation(0, prey), belief, Budget(branches=20_000), rng)
    assert d.branches == 20_000 and pomcp.tree.capacity > 4096 and d.info["nodes"] > 4096
    d = tlppo.decide(Observation(0, prey), belief, Budget(branches=5_000), rng)
    assert d.branches == 5_000 and int(tlppo.tree.counts[0]) <= tlppo.tree.capacity


# -- TLPPO specifics ----------------------------------------------------------------------------------

@pytest.mark.parametrize("arm", [False, True])
def test_tlppo_root_actions_are_the_cells_options(walled_problem, arm):
    """The root's options are the cell's own, plus the goal itself with the shortest path's arm."""
    w = walled_problem.world
    planner = Tlppo(walled_problem, TlppoParams(shortest_path_arm=arm))
    rng = np.random.default_rng(7)
    for prey in (int(w.start), int(w.free_cells[len(w.free_cells) // 3])):
        d = planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=400), rng)
        targets, visits, _ = planner.tree.root_edges()
        own = w.options(prey).tolist()
        assert sorted(targets.tolist()) == sorted(own + ([int(w.goal)] if arm and int(w.goal) not in own else []))
        assert visits.sum() == 400 + planner.params.prior * len(targets)  # branches and the prior's virtual visits
        option = d.info["option"]
        assert d.cell == (prey if option == prey else int(w.next_hop[prey, option]))


def _choice(planner, prey, targets, q, tried, m2=None, pairs=None, arm_until=0):
    """The root option the kernel ``choose`` decides on (value rule, no prior), where option 0 is the best
    valued of those tried: what the shortest-path rule makes of it. ``tried`` may be visit counts;
    ``m2`` the options' sums of squared deviations, ``pairs`` their paired statistics with the arm;
    ``arm_until`` as the planner passes it at a cell whose root has the arm added."""
    from hexplan_plugins.planners.tlppo import DETOUR_RULES

    p, w = planner.params, planner.world
    n = np.asarray(tried, np.int64)
    m2 = np.zeros(len(targets)) if m2 is None else np.asarray(m2, np.float64)
    pairs = np.zeros((3, len(targets))) if pairs is None else np.asarray(pairs, np.float64)
    return planner.kernels.choose(np.zeros(1, np.int64), np.array([len(targets)], np.int32), np.asarray(targets, np.int32), n,
                                  np.asarray(q, np.float64), np.asarray(w.next_hop), np.asarray(w.distance), prey, int(w.goal),
                                  0, 0, float(p.min_share), False, float(p.detour_margin), bool(p.shortest_path_arm), -1, 0.0,
                                  DETOUR_RULES.index(p.detour_rule), float(p.detour_z), m2, pairs, arm_until)


def test_tlppo_arm_is_a_choice_until_another_option_has_arm_until_branches(walled_problem):
    """``arm_until``: the arm (here the better valued) is chosen while the wait has fewer branches than
    that, and is out of the choice, as a choice and as the margin's fallback, once the wait has them."""
    w = walled_problem.world
    planner = Tlppo(walled_problem, TlppoParams(detour_margin=0.0))
    prey, goal = int(w.start), int(w.goal)
    targets = np.array([prey, goal], np.int32)
    assert _choice(planner, prey, targets, [4.0, 5.0], [29, 100], arm_until=30) == 1
    assert _choice(planner, prey, targets, [4.0, 5.0], [30, 100], arm_until=30) == 0
    assert _choice(planner, prey, targets, [4.0, 5.0], [30, 100], arm_until=0) == 1  # 0: always a choice
    margin = Tlppo(walled_problem, TlppoParams(detour_margin=1.0))
    assert _choice(margin, prey, targets, [5.0, 4.5], [30, 100], arm_until=0) == 1  # the margin falls back on the arm
    assert _choice(margin, prey, targets, [5.0, 4.5], [30, 100], arm_until=30) == 0  # not on a dropped one
    # the planner passes arm_until only where the arm is added: never where the goal is a cell's own option
    own_goal = [c for c in range(w.size) if w.free[c] and (planner.options(c) == goal).any()]
    assert own_goal and not any(planner._arm_added[c] for c in own_goal)
    assert planner._arm_added[prey] == (not (planner.options(prey) == goal).any())


def test_tlppo_lcb_rule_takes_a_detour_on_its_standard_errors(walled_problem):
    """``detour_rule: lcb``: the wait's mean less z standard errors must beat the arm's plus as many."""
    w = walled_problem.world
    planner = Tlppo(walled_problem, TlppoParams(detour_rule="lcb", detour_z=2.0))
    prey, goal = int(w.start), int(w.goal)
    targets = np.array([prey, goal], np.int32)
    n = [100, 100]
    # means 5 and 4, both with variance 1 (m2 = 99): standard errors 0.1, bounds 4.8 > 4.2
    assert _choice(planner, prey, targets, [5.0, 4.0], n, m2=[99.0, 99.0]) == 0
    # variance 25 (standard errors 0.5): 4.0 against 5.0, the arm
    assert _choice(planner, prey, targets, [5.0, 4.0], n, m2=[2475.0, 2475.0]) == 1
    # one branch is no evidence, however good its value
    assert _choice(planner, prey, targets, [9.0, 4.0], [1, 100], m2=[0.0, 99.0]) == 1
    # a fixed margin (0.5) takes the same detour whatever its variance
    margin = Tlppo(walled_problem, TlppoParams(detour_margin=0.5))
    assert _choice(margin, prey, targets, [5.0, 4.0], n, m2=[2475.0, 2475.0]) == 0


def test_tlppo_paired_rule_reads_the_paired_differences(walled_problem):
    """``detour_rule: paired``: the mean difference with the arm less z standard errors must be above 0."""
    w = walled_problem.world
    planner = Tlppo(walled_problem, TlppoParams(detour_rule="paired", detour_z=1.0, close_share=0.5))
    prey, goal = int(w.start), int(w.goal)
    targets = np.array([prey, goal], np.int32)
    # 50 pairs, mean difference 0.5 with variance 1 (m2 = 49): standard error 0.14, the wait
    assert _choice(planner, prey, targets, [5.0, 4.0], [60, 60], pairs=[[50, 0], [0.5, 0], [49.0, 0]]) == 0
    # the same mean with variance 25: standard error 0.71, the arm (the means alone would say wait)
    assert _choice(planner, prey, targets, [5.0, 4.0], [60, 60], pairs=[[50, 0], [0.5, 0], [1225.0, 0]]) == 1
    # no pairs: the arm
    assert _choice(planner, prey, targets, [5.0, 4.0], [60, 60]) == 1


def test_tlppo_pairs_play_the_arm_and_the_options_off_the_path(walled_problem):
    """With ``close_share``, that share of the branches runs in pairs (an option off the shortest path,
    then the arm), each pair's difference counted once under its option; the same seed, the same tree."""
    w = walled_problem.world
    prey = int(w.start)
    for crn, rival in ((True, "ucb1"), (False, "ucb1"), (True, "best")):
        trees = []
        for _ in range(2):
            planner = Tlppo(walled_problem, TlppoParams(detour_rule="paired", close_share=0.5, close_crn=crn, close_rival=rival))
            d = planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=200), np.random.default_rng(5))
            trees.append(planner.tree.root_edges())
            assert d.branches == 200
        targets, visits, _ = trees[0]
        pairs = planner._pairs[:, :len(targets)]
        assert pairs[0].sum() == 50  # 100 branches in pairs
        arm = int(np.flatnonzero(targets == int(w.goal))[0])
        assert pairs[0, arm] == 0
        step = int(w.next_hop[prey, int(w.goal)])
        for i, t in enumerate(targets.tolist()):
            if pairs[0, i] > 0:
                assert t == prey or int(w.next_hop[prey, t]) != step  # only detours and waits are paired
        assert visits[arm] - planner.params.prior >= 50
        for a, b in zip(*trees):
            assert np.array_equal(a, b)


def test_tlppo_welford_sums_of_squares(walled_problem):
    """Each edge's ``edge_m2`` is the sum of its returns' squared deviations (Welford's); copied subtrees
    scale it with their visits. The root's returns are read one branch at a time from its means."""
    w = walled_problem.world
    prey = int(w.start)
    planner = Tlppo(walled_problem, TlppoParams(prior=0))
    tree = planner.tree
    tree.clear(prey)
    tree.ensure(300)
    rng = np.random.default_rng(2)
    states = HiddenUniform(w, prey).sample(300, rng)
    rewards, horizon = planner._rewards[0], 150
    returns: dict[int, list[float]] = {}
    for b in range(300):
        before = tree.a["edge_n"].copy(), tree.a["edge_q"].copy()
        planner.kernels.search(*planner._search_head, rewards, states[b:b + 1], planner._fixed_rows, prey, horizon, *planner._search_tail, *tree.args(),
                               stream(rng), *planner._workspace, *planner._unpaired)
        e0, m = int(tree.a["node_edge0"][0]), int(tree.a["node_nedge"][0])
        e = e0 + int(np.flatnonzero(tree.a["edge_n"][e0:e0 + m] != before[0][e0:e0 + m])[0])
        n = tree.a["edge_n"][e]
        returns.setdefault(e, []).append(tree.a["edge_q"][e] * n - before[1][e] * (n - 1))
    assert any(np.ptp(g) > 1 for g in returns.values())  # returns differ (captures and goals)
    for e, g in returns.items():
        assert tree.a["edge_m2"][e] == pytest.approx(np.var(g) * len(g), abs=1e-6)
    src = planner.tree
    dst = type(src)(src.max_options, nodes=int(src.counts[0]) + 1)
    dst.clear(prey)
    planner.kernels.copy_subtree(*src.arrays(), *dst.args(), 0, 0, 0.5, np.empty((int(src.counts[0]), 2), np.int64))
    kept = dst.a["edge_n"][:int(dst.counts[1])]
    e0 = int(src.a["node_edge0"][0])
    m = int(src.a["node_nedge"][0])
    d0 = int(dst.a["node_edge0"][0])
    for i in range(m):
        if kept[d0 + i] > 0:
            assert dst.a["edge_m2"][d0 + i] == pytest.approx(0.5 * src.a["edge_m2"][e0 + i])


def test_tlppo_shortest_path_arm_is_the_fallback(walled_problem):
    """A first step off the shortest path is taken only when its option beats the arm by the margin."""
    w = walled_problem.world
    planner = Tlppo(walled_problem, TlppoParams(detour_margin=1.0))
    prey, goal = int(w.start), int(w.goal)
    step = int(w.next_hop[prey, goal])
    targets = np.array([prey, goal], np.int32)
    tried = np.ones(2, bool)
    # waiting (target == prey) looks better, but not by the margin: the arm wins
    assert _choice(planner, prey, targets, [5.0, 4.5], tried) == 1
    # by more than the margin: the wait stands
    assert _choice(planner, prey, targets, [5.0, 3.5], tried) == 0
    # an option whose first step is the shortest path's needs no margin
    other = [int(c) for c in w.free_cells if int(c) not in (prey, goal) and int(w.next_hop[prey, int(c)]) == step]
    assert other, "the walled arena has cells behind the shortest path's first step"
    targets = np.array([other[-1], goal], np.int32)
    assert _choice(planner, prey, targets, [5.0, 4.9], tried) == 0
    # the arm untried: no fallback to prefer
    assert _choice(planner, prey, np.array([prey, goal], np.int32), [5.0, 4.5], [True, False]) == 0


def test_tlppo_options_rule_override(walled_problem):
    w = walled_problem.world
    visible = Tlppo(walled_problem, TlppoParams(options="visible"))
    arena_rule = Tlppo(walled_problem, TlppoParams())
    assert arena_rule.params.options == "arena"
    added = {(int(c), int(o)) for c, o in visible.forward_options}
    for c in w.free_cells:
        opts = visible.options(int(c))
        assert all(w.visible[c, o] or o == c or (int(c), int(o)) in added for o in opts)
        assert np.array_equal(arena_rule.options(int(c)), w.options(int(c)))
    assert any(not np.array_equal(visible.options(int(c)), w.options(int(c))) for c in w.free_cells)


@pytest.mark.parametrize("rollout", ["goal", "options", "none"])
def test_tlppo_rollouts(walled_problem, rollout):
    w = walled_problem.world
    planner = Tlppo(walled_problem, TlppoParams(rollout=rollout, horizon=60))
    rng = np.random.default_rng(8)
    prey = int(w.start)
    d = planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=200), rng)
    assert d.cell in valid_moves(w, prey)
    assert np.isfinite(d.info["value"])


def test_tlppo_without_a_rollout_a_new_node_is_worth_its_walk_alone(still_problem):
    # rollout "none": each root option, tried once, is worth the steps walked to it, nothing beyond
    w = still_problem.world
    planner = Tlppo(still_problem, TlppoParams(rollout="none", prior=0, horizon=150))
    prey, far = int(w.start), _find(still_problem, 4, -4)  # the predator stays far from every walk
    options = planner.options(prey)
    planner.decide(Observation(0, prey), KnownPredator([far, far]), Budget(branches=len(options)), np.random.default_rng(2))
    targets, visits, q = planner.tree.root_edges()
    step, gamma = planner.game.rewards[:2]
    checked = 0
    for target, n, value in zip(targets, visits, q):
        if target != w.goal:
            d = 1 if target == prey else int(w.distance[prey, target])
            assert n == 1 and value == pytest.approx(sum(step * gamma**k for k in range(d))), (target, value)
            checked += 1
    assert checked >= 2


def test_tlppo_prior_is_the_predator_free_return(walled_problem):
    w = walled_problem.world
    planner = Tlppo(walled_problem, TlppoParams(prior=2))
    step, gamma, _, goal, end, cut = planner.game.rewards
    assert end == 0.0 and cut == 0.0  # each decision sets what a horizon is worth (decision_rewards)
    prey = int(w.start)
    for target in planner.options(prey):
        d = (1 if target == prey else int(w.distance[prey, target])) + int(w.distance[target, w.goal])
        expected = sum(step * gamma**k for k in range(d)) + gamma ** (d - 1) * goal
        got = planner.kernels.free_run_value(planner.game.w, prey, int(target), 150, planner.game.rewards)
        assert got == pytest.approx(expected)
        # cut by the horizon: the steps' cost only, no goal
        cut = planner.kernels.free_run_value(planner.game.w, prey, int(target), d - 1, planner.game.rewards)
        assert cut == pytest.approx(sum(step * gamma**k for k in range(d - 1)))
    # every root option carries the prior's virtual visits besides the branches
    d = planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=50), np.random.default_rng(3))
    targets, visits, _ = planner.tree.root_edges()
    assert visits.sum() == 50 + 2 * len(targets) and visits.min() >= 2
    assert d.info["visits"] <= 50  # what is reported (and chosen on) are branches, not virtual visits


def test_tlppo_prior_spends_few_branches_on_long_ways(still_problem):
    """A predator that cannot threaten: with a prior the first branches go to the short ways, not to
    one try of every option, and even 3 branches head to the goal."""
    w = still_problem.world
    corner = _find(still_problem, 4, 4)
    belief = KnownPredator([corner, corner])
    prey = int(w.start)
    planner = Tlppo(still_problem, TlppoParams(prior=1))
    assert len(planner.options(prey)) > 3
    rng = np.random.default_rng(4)
    for step in range(4):
        d = planner.decide(Observation(step, prey), belief, Budget(branches=3), rng)
        assert w.distance[d.cell, w.goal] == w.distance[prey, w.goal] - 1, (step, prey, d)
        prey = d.cell


def _far_from_options(problem) -> int:
    """A free cell (not an LPPO) all of whose options are at least two steps away."""
    w = problem.world
    for c in w.free_cells:
        opts = w.options(int(c))
        if len(opts) and not w.is_lppo[c] and min(int(w.distance[c, o]) for o in opts) >= 2:
            return int(c)
    pytest.fail("no cell far from its options")


def _walk_two_decisions(problem, params, seed=5, budget=200):
    """Two decisions in a row from a cell far from its options (uniform hidden belief)."""
    w = problem.world
    planner = Tlppo(problem, params)
    rng = np.random.default_rng(seed)
    prey = _far_from_options(problem)
    first = planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=budget), rng)
    assert first.cell != first.info["option"]  # the prey walks to an option it does not reach in one step
    second = planner.decide(Observation(1, first.cell), HiddenUniform(w, first.cell), Budget(branches=budget), rng)
    return planner, first, second


def test_tlppo_commit_keeps_the_option_walked_to(walled_problem):
    # a huge margin, every visited option eligible: the option chosen first is kept while the prey walks to it
    planner, first, second = _walk_two_decisions(walled_problem, TlppoParams(commit=1000.0, min_visits=1))
    w = walled_problem.world
    target = first.info["option"]
    targets, _, _ = planner.tree.root_edges()
    assert target in targets.tolist()  # added to the root when the cell's own options lack it
    assert second.info["option"] == target and second.cell == int(w.next_hop[first.cell, target])
    # no commitment: over a few seeds the second decision changes its mind at least once
    assert any(_walk_two_decisions(walled_problem, TlppoParams(), seed=s)[2].info["option"] != target
               for s in range(5, 15))
    # a new episode forgets the carried option
    planner.reset(np.random.default_rng(0))
    assert planner._last is None


@pytest.mark.parametrize("depth", [1, 2])
def test_tlppo_tree_depth_bounds_the_tree(walled_problem, depth):
    """``tree_depth``: a branch leaves the tree for its rollout after that many options, so no node
    grows deeper; 0 leaves the tree unbounded (it grows deeper with the same branches)."""
    w = walled_problem.world
    prey = int(w.start)

    def deepest(tree_depth: int) -> tuple[int, int]:
        planner = Tlppo(walled_problem, TlppoParams(tree_depth=tree_depth, reuse=0))
        planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=400), np.random.default_rng(3))
        a, tree = planner.tree.a, planner.tree
        depth_of = {0: 0}
        for node in range(int(tree.counts[0])):  # children come after their parents
            m = int(a["node_nedge"][node])
            for e in range(int(a["node_edge0"][node]), int(a["node_edge0"][node]) + max(m, 0)):
                if a["edge_child"][e] >= 0:
                    depth_of[int(a["edge_child"][e])] = depth_of[node] + 1
        return max(depth_of.values()), int(tree.counts[0])

    bounded, nodes = deepest(depth)
    assert bounded == depth - 1  # the root's options at depth 1 grow no child; at 2, one level of nodes
    assert (nodes == 1) == (depth == 1)
    unbounded, _ = deepest(0)
    assert unbounded > depth


def test_tlppo_reuse_carries_the_subtree(walled_problem):
    w = walled_problem.world
    prey = _far_from_options(walled_problem)

    def carried_visits(reuse):
        # a tree (``tree_depth`` 0): a flat search has no subtree to carry; root visits: branches only
        planner = Tlppo(walled_problem, TlppoParams(reuse=reuse, prior=0, tree_depth=0))
        rng = np.random.default_rng(5)
        d = planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=200), rng)
        before = planner._last
        # one branch more: the root holds the carried option's visits and that branch
        planner.decide(Observation(1, d.cell), HiddenUniform(w, d.cell), Budget(branches=1), rng)
        targets, visits, _ = planner.tree.root_edges()
        assert visits.sum() == int(before.n * reuse + 0.5) + 1
        assert visits[targets.tolist().index(before.target)] >= int(before.n * reuse + 0.5)
        return planner, before

    planner, before = carried_visits(1.0)
    assert before.n > 10 and int(planner.tree.counts[0]) > 2  # the subtree came along, not the root alone
    carried_visits(0.5)
    # a decision that does not follow on (another step, another cell) starts afresh
    planner.decide(Observation(7, prey), HiddenUniform(w, prey), Budget(branches=10), np.random.default_rng(1))
    assert planner.tree.root_edges()[1].sum() == 10


def test_tlppo_reuse_reset_drops_the_statistics_around_a_sighting(walled_problem):
    # reuse_reset: sighting: a decision at which the predator is in view, or was at the previous one,
    # searches a fresh tree; between two unseen decisions the subtree is carried as without it
    w = walled_problem.world
    prey = _far_from_options(walled_problem)

    def root_visits(reset, seen_first, seen_second):
        planner = Tlppo(walled_problem, TlppoParams(reuse=1.0, prior=0, reuse_reset=reset, tree_depth=0))  # a tree, to carry
        rng = np.random.default_rng(5)
        hidden = HiddenUniform(w, prey)
        predator = int(hidden.cells[0])
        first = planner.decide(Observation(0, prey, predator if seen_first else NO_CELL), hidden, Budget(branches=200), rng)
        carried = planner._last.n
        planner.decide(Observation(1, first.cell, predator if seen_second else NO_CELL), HiddenUniform(w, first.cell),
                       Budget(branches=1), rng)
        return int(planner.tree.root_edges()[1].sum()), carried

    visits, carried = root_visits("never", False, True)
    assert carried > 10 and visits == carried + 1  # kept across a sighting without the rule
    assert root_visits("sighting", False, False)[0] == root_visits("never", False, False)[0] > 1
    assert root_visits("sighting", False, True)[0] == 1  # the predator comes into view: a fresh tree
    assert root_visits("sighting", True, False)[0] == 1  # it goes out of view: a fresh tree too


def test_tlppo_copy_subtree_copies_every_visited_node(walled_problem):
    planner = Tlppo(walled_problem, TlppoParams(tree_depth=0))  # a tree: the flat default has one node
    w = walled_problem.world
    prey = int(w.start)
    planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=500), np.random.default_rng(9))
    src = planner.tree
    dst = type(src)(src.max_options, nodes=int(src.counts[0]) + 1)
    dst.clear(prey)
    stack = np.empty((int(src.counts[0]), 2), np.int64)
    copied = planner.kernels.copy_subtree(*src.arrays(), *dst.args(), 0, 0, 1.0, stack)
    assert copied == int(src.counts[0]) == int(dst.counts[0])  # every node of a fresh tree is reachable
    assert int(dst.counts[1]) == int(src.counts[1])
    assert np.array_equal(np.sort(dst.a["node_cell"][:copied]), np.sort(src.a["node_cell"][:copied]))
    assert np.array_equal(dst.root_edges()[1], src.root_edges()[1])


def _reachable(store) -> list[tuple]:
    """The tree ``store`` holds from its root, in the order of its edges: what a search reads of it."""
    a, out = store.a, []

    def visit(node: int) -> None:
        m = int(a["node_nedge"][node])
        out.append(("node", int(a["node_cell"][node]), int(a["node_time"][node]), int(a["node_visits"][node]), m))
        e0 = int(a["node_edge0"][node])
        for e in range(e0, e0 + max(m, 0)):
            child = int(a["edge_child"][e])
            out.append(("edge", int(a["edge_target"][e]), int(a["edge_n"][e]), float(a["edge_q"][e]), float(a["edge_m2"][e]), child >= 0))
            if child >= 0:
                visit(child)

    visit(0)
    return out


@pytest.mark.parametrize("keep", [1.0, 0.7, 0.2])
def test_tlppo_reroot_in_place_keeps_what_the_copy_keeps(walled_problem, keep):
    """Reuse re-roots the tree in place (``reroot_walking``, ``reroot_at``) while it has room, and copies
    it into the spare (``carry_walking``, ``copy_subtree``) to compact it: both leave the same tree."""
    w = walled_problem.world
    prey = _far_from_options(walled_problem)
    planner = Tlppo(walled_problem, TlppoParams(reuse=0.7, tree_depth=0))  # a tree, with subtrees to move
    planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=500), np.random.default_rng(9))
    src, k, last = planner.tree, planner.kernels, planner._last
    stack = np.empty((int(src.counts[0]), 2), np.int64)
    args = (*planner._distance_goal, planner._rewards[0])

    def clone():
        other = TreeStore(src.max_options, src.capacity)
        for name, array in src.a.items():
            other.a[name][:] = array
        other.counts[:] = src.counts
        return other

    # walking on towards the chosen option
    cell = int(w.next_hop[prey, last.target])
    assert cell != last.target and last.child >= 0
    targets, e = planner._walking_root(cell, last.target)
    carried = (e, int(last.n * keep + 0.5), last.q, last.m2 * keep, last.child, keep, stack)
    copied = TreeStore(src.max_options, src.capacity)
    k.carry_walking(*args, cell, targets, 40, 1, *src.arrays(), *copied.args(), *carried)
    in_place = clone()
    reached = k.reroot_walking(*args, cell, targets, 40, 1, *in_place.args(), *carried)
    tree = _reachable(copied)
    assert tree == _reachable(in_place)
    assert reached == int(copied.counts[0]) == sum(row[0] == "node" for row in tree) > 2  # the subtree came along
    # having reached an option: its node becomes the root
    e0, m = int(src.a["node_edge0"][0]), int(src.a["node_nedge"][0])
    child = int(src.a["edge_child"][e0 + int(np.argmax(src.a["edge_n"][e0:e0 + m]))])
    assert child > 0
    copied = TreeStore(src.max_options, src.capacity)
    copied.clear(int(src.a["node_cell"][child]))
    copied.a["node_nedge"][0] = -1
    k.copy_subtree(*src.arrays(), *copied.args(), child, 0, keep, stack)
    in_place = clone()
    reached = k.reroot_at(*in_place.args(), child, keep, stack)
    tree = _reachable(copied)
    assert tree == _reachable(in_place)
    assert reached == int(copied.counts[0]) == sum(row[0] == "node" for row in tree) > 1
    if keep < 0.25:  # an option with the prior and one branch rounds to none: it starts afresh, its subtree cut off
        assert any(row[0] == "edge" and row[2] == 0 for row in tree)


def test_params_are_validated(tmp_path):
    with pytest.raises(ValueError, match="rollout"):
        TlppoParams(rollout="bogus")
    with pytest.raises(ValueError, match="horizon"):
        PomcpParams(horizon=0)
    with pytest.raises(ValueError, match="reuse"):
        TlppoParams(reuse=1.5)
    with pytest.raises(ValueError, match="commit"):
        TlppoParams(commit=-1.0)
    with pytest.raises(ValueError, match="reuse_reset"):
        TlppoParams(reuse_reset="always")
    with pytest.raises(ValueError, match="prior"):
        TlppoParams(prior=-1)
    with pytest.raises(ValueError, match="tree_depth"):
        TlppoParams(tree_depth=-1)
    with pytest.raises(ConfigError, match=r"arena.yaml:\d+:\d+: plugins.pomcp.rollout: .*(random|goal)"):
        arena(tmp_path, """
            name: bad
            layout: {radius: 3}
            plugins: {pomcp: {rollout: randm}}
            """)
    with pytest.raises(ConfigError, match="plugins.tlppo.*horizon must be > 0"):
        arena(tmp_path, """
            name: bad
            layout: {radius: 3}
            plugins: {tlppo: {horizon: -3}}
            """)
    with pytest.raises(ConfigError, match="exploration"):
        arena(tmp_path, """
            name: bad
            layout: {radius: 3}
            plugins: {tlppo: {exploraton: 2.0}}
            """)


def test_registered_planners_build(walled_problem):
    for name, cls in (("tlppo", Tlppo), ("pomcp", Pomcp)):
        planner = make_component("planner", name, walled_problem.arena, walled_problem)
        assert isinstance(planner, cls)


# -- budgets ------------------------------------------------------------------------------------------

class FakeClock:
    """A clock that advances ``per_branch`` seconds for every branch the search runs."""

    def __init__(self, per_branch):
        self.t = 0.0
        self.per_branch = per_branch

    def __call__(self):
        return self.t

    def search(self, n):
        self.t += n * self.per_branch
        return n


def test_run_anytime_stops_near_the_deadline():
    clock = FakeClock(per_branch=1e-5)  # 10 us a branch: 100 per millisecond
    done, elapsed = run_anytime(clock.search, Budget(ms=20.0), clock=clock)
    assert 2000 <= done <= 2000 * 1.3
    assert elapsed == pytest.approx(done * 1e-2)


def test_run_anytime_branch_limit_wins_over_time():
    clock = FakeClock(per_branch=1e-5)
    done, _ = run_anytime(clock.search, Budget(branches=150, ms=1000.0), clock=clock)
    assert done == 150
    done, _ = run_anytime(clock.search, Budget(branches=100_000, ms=1.0), clock=clock)
    assert done < 200


def test_run_anytime_always_runs_one_branch():
    clock = FakeClock(per_branch=1.0)
    done, _ = run_anytime(clock.search, Budget(ms=0.001), clock=clock)
    assert done == 1


def test_fallback_is_the_shortest_path(open_problem):
    w = open_problem.world
    assert _search.fallback_move(w, int(w.start)) == int(w.next_hop[w.start, w.goal])


def test_oracle_diagnostic_belief_is_the_simulators_state(tmp_path):
    """docs/scripts/tlppo_variants.py's oracle belief: every sample is the simulator's true state."""
    import importlib.util
    from pathlib import Path

    script = Path(__file__).parents[1] / "docs" / "scripts" / "tlppo_variants.py"
    spec = importlib.util.spec_from_file_location("tlppo_variants", script)
    variants = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(variants)
    path = tmp_path / "walled.yaml"
    path.write_text(textwrap.dedent("""
        name: walled5
        layout: {radius: 5}
        start: [-10, 0]
        goal: [10, 0]
        obstacles: [{line: [[0, -4], [0, 4]]}]
        """))
    session = variants.session_for(str(path), "oracle", 20, "paper")
    session.warm_up()  # its throwaway decision comes before any episode: nothing true to compare with
    world = session.transport.world
    checked = []
    decide = session.planner.decide

    def checking(observation, belief, budget, rng):
        states = belief.sample(5, rng)
        assert observation.truth == -1  # planners never receive the truth: the oracle reads the simulator
        assert (states == world.predator_state).all()
        assert belief.probabilities()[world.predator_state[0]] == 1.0
        checked.append(observation.step)
        return decide(observation, belief, budget, rng)

    session.planner.decide = checking
    session.play(0, range(2))
    assert len(checked) > 5


def test_tlppo_detour_rule_params_are_validated():
    with pytest.raises(ValueError, match="detour_rule"):
        TlppoParams(detour_rule="bayes")
    with pytest.raises(ValueError, match="close_share"):
        TlppoParams(close_share=1.0)
    with pytest.raises(ValueError, match="shortest_path_arm"):
        TlppoParams(close_share=0.5, shortest_path_arm=False)
    with pytest.raises(ValueError, match="close_share > 0"):
        TlppoParams(detour_rule="paired")
    with pytest.raises(ValueError, match="detour_z"):
        TlppoParams(detour_rule="lcb", detour_z=-1.0)
    with pytest.raises(ValueError, match="close_rival"):
        TlppoParams(close_rival="worst")
    assert TlppoParams(detour_rule="paired", close_share=0.25).close_crn
