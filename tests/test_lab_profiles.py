"""The lab's 2022 planners and belief as declared variants (issue 9): the ``lab-2022`` profiles of
``tlppo``, ``pomcp`` and ``particle``, and the rules of the lab's search at unit level: the same value
backed up along the path, the horizon in time steps with its incompleteness reward, UCB1 with ties at
random and the final choice with its exploration term, the particle counts tied to the budget."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest
from hexplan_plugins.filters.particle import lab_counts
from hexplan_plugins.planners import _lab_kernels
from hexplan_plugins.planners._lab import LabSearch, flat_options

from hexplan import Budget, ConfigError, Observation
from hexplan.agent import Session, make_filter, make_planner
from hexplan.arena import load_arena, parse_overrides
from hexplan.assemble import make_problem
from hexplan.rng import stream

ARENA = """
    name: lab
    rules: cellworld-2022
    layout: {radius: 6}
    start: [-12, 0]
    goal: [12, 0]
    obstacles:
      - blob: {center: [-4, 2], radius: 1}
      - blob: {center: [4, -2], radius: 1}
"""


def arena_for(tmp_path, *sets):
    path = tmp_path / "arena.yaml"
    path.write_text(textwrap.dedent(ARENA))
    return load_arena(path, parse_overrides(sets))


def test_the_tlppo_profile_sets_the_labs_parameters_and_keys_still_override(tmp_path):
    problem = make_problem(arena_for(tmp_path, "plugins.tlppo.profile=lab-2022"))
    p = make_planner("tlppo", problem).params
    assert (p.search, p.horizon, p.backup, p.choose, p.exploration, p.prior, p.patience, p.horizon_value, p.deadline) == (
        "lab-2022", 50, "same", "ucb1", 1.0, 0, 0, "timeout", False)
    assert (p.step_reward, p.discount, p.capture_reward, p.goal_reward, p.timeout_reward) == (-0.1, 0.99, -10.0, 10.0, -10.0)
    over = make_planner("tlppo", make_problem(arena_for(tmp_path, "plugins.tlppo.profile=lab-2022",
                                                        "plugins.tlppo.horizon=30", "plugins.tlppo.choose=value"))).params
    assert (over.horizon, over.choose, over.backup) == (30, "value", "same")
    default = make_planner("tlppo", problem := make_problem(arena_for(tmp_path))).params
    assert (default.search, default.horizon, default.profile) == ("hexplan", 150, "default")


def test_the_pomcp_and_particle_profiles(tmp_path):
    problem = make_problem(arena_for(tmp_path, "plugins.pomcp.profile=lab-2022", "plugins.particle.profile=lab-2022"))
    p = make_planner("pomcp", problem).params
    assert (p.search, p.horizon, p.backup, p.choose, p.exploration, p.patience, p.horizon_value, p.deadline) == (
        "lab-2022", 50, "same", "ucb1", 1.0, 0, "timeout", False)
    f = make_filter("particle", problem).params
    assert (f.updates, f.count) == ("lab-2022", "lab-2022")


@pytest.mark.parametrize("sets, message", [
    (("plugins.tlppo.profile=lab2022",), "lab-2022"),
    (("plugins.tlppo.backup=same",), "search: lab-2022"),
    (("plugins.pomcp.choose=ucb1",), "search: lab-2022"),
    (("plugins.tlppo.descent=once",), "search: lab-2022"),
    (("plugins.pomcp.profile=lab-2022", "plugins.pomcp.backup_path=last-best", "plugins.pomcp.backup=discounted"), "backup: same"),
])
def test_bad_profiles_and_lab_rules_outside_the_lab_search_are_located_errors(tmp_path, sets, message):
    with pytest.raises(ConfigError) as err:
        make_planner(sets[0].split(".")[1], make_problem(arena_for(tmp_path, *sets)))
    assert message in str(err.value) and sets[0].split("=")[0].rsplit(".", 1)[0] in str(err.value)


def lab_search(tmp_path, *sets, planner="tlppo"):
    problem = make_problem(arena_for(tmp_path, f"plugins.{planner}.profile=lab-2022", *sets))
    return problem, make_planner(planner, problem)._lab


def far_state(problem, prey, hops=8):
    """A predator state at least ``hops`` hops from ``prey``, with no destination yet."""
    w = problem.world
    cell = int(next(c for c in w.free_cells if w.distance[prey, c] >= hops and not w.visible[prey, c]))
    state = np.zeros(problem.predator.state_size, dtype=np.int32)
    state[0] = state[1] = cell
    return state


def run_one(lab: LabSearch, problem, root, state, horizon, backup, end, seed=0, once=False, last_best=False, clear=True):
    """One simulation of the lab's search from ``root``; the tree after it (``clear=False``: added to it)."""
    tree = lab.tree
    if clear:
        tree.clear(root)
    tree.ensure(1, horizon)
    rewards = np.array([-0.1, 0.99, -10.0, 10.0, end, 0.0])
    code, radius, los = lab.game.capture
    lab.kernels.search(lab.game.w, lab.game.pparams, code, radius, los, rewards, state[None, :].copy(), root, horizon,
                       1.0, backup, once, last_best, lab.opt_ptr, lab.opt_idx, *tree.args(), stream(np.random.default_rng(seed)))
    return tree


@pytest.mark.parametrize("horizon", [3, 7])
def test_same_value_backed_up_along_the_path_over_a_horizon_of_time_steps(tmp_path, horizon):
    """Far from the goal and the predator, a simulation runs ``horizon`` steps of -0.1 each, discounted by
    0.99, then the incompleteness reward -10: every edge of its path gets that same total."""
    problem, lab = lab_search(tmp_path, planner="pomcp")
    root = int(problem.world.start)
    tree = run_one(lab, problem, root, far_state(problem, root), horizon, _lab_kernels.SAME, -10.0)
    expected = sum(-0.1 * 0.99 ** t for t in range(horizon)) + 0.99 ** horizon * -10.0
    a, edges = tree.a, int(tree.counts[1])
    visited = np.flatnonzero(a["edge_n"][:edges] > 0)
    # the flat POMCP descends at every step: one edge per time step, the horizon counts steps
    assert len(visited) == horizon
    assert np.all(a["edge_n"][visited] == 1)
    np.testing.assert_allclose(a["edge_q"][visited], expected, rtol=0, atol=1e-12)
    # the discounted backup gives each edge the return from its own descent on instead
    tree = run_one(lab, problem, root, far_state(problem, root), horizon, _lab_kernels.DISCOUNTED, -10.0)
    q = np.sort(tree.a["edge_q"][:int(tree.counts[1])][tree.a["edge_n"][:int(tree.counts[1])] > 0])
    tails = np.sort([sum(-0.1 * 0.99 ** t for t in range(horizon - k)) + 0.99 ** (horizon - k) * -10.0
                     for k in range(horizon)])
    np.testing.assert_allclose(q, tails, rtol=0, atol=1e-12)


def test_no_rollout_beyond_the_horizon_and_the_end_reward_is_declared(tmp_path):
    problem, lab = lab_search(tmp_path, planner="pomcp")
    root = int(problem.world.start)
    tree = run_one(lab, problem, root, far_state(problem, root), 4, _lab_kernels.SAME, 0.0)
    q = tree.a["edge_q"][: int(tree.counts[1])][tree.a["edge_n"][: int(tree.counts[1])] > 0]
    np.testing.assert_allclose(q, sum(-0.1 * 0.99 ** t for t in range(4)), atol=1e-12)


def test_the_goal_ends_a_simulation_with_its_reward(tmp_path):
    """Next to the goal, the prey's hop onto it is rewarded at the following step's check (the lab's loop
    checks the goal at the start of a step): -0.1 then -0.1 + 10, discounted once."""
    problem, lab = lab_search(tmp_path, planner="pomcp")
    w = problem.world
    root = int(next(c for c in w.free_cells if w.distance[c, w.goal] == 1))
    reached = 0
    for seed in range(40):  # the root's first option is drawn at random: some draws take the goal
        tree = run_one(lab, problem, root, far_state(problem, root), 50, _lab_kernels.SAME, -10.0, seed)
        a = tree.a
        e0, m = tree.root()
        (hit,) = [e for e in range(e0, e0 + m) if a["edge_n"][e] > 0]
        if a["edge_target"][hit] == w.goal:
            assert a["edge_q"][hit] == pytest.approx(-0.1 + 0.99 * (-0.1 + 10.0), abs=1e-12)
            reached += 1
    assert reached > 0


def test_ucb1_final_choice_prefers_an_unvisited_option_and_breaks_ties_at_random(tmp_path):
    _, lab = lab_search(tmp_path)
    k = lab.kernels
    rng = stream(np.random.default_rng(4))
    n = np.array([10, 0, 3, 0], dtype=np.int64)
    q = np.array([5.0, -9.0, 1.0, -9.0])
    picks = {int(k.choose_ucb1(0, 4, 13, n, q, 1.0, rng)) for _ in range(200)}
    assert picks == {1, 3}  # the bug: an unvisited option wins, whatever its value, either of them
    # all visited: q + sqrt(2 ln N / n), not the best mean: a little-visited option can beat the best q
    n = np.array([100, 2], dtype=np.int64)
    q = np.array([1.0, 0.0])
    scores = q + np.sqrt(2 * math.log(102) / n)
    assert np.argmax(scores) == 1 and np.argmax(q) == 0
    assert int(k.choose_ucb1(0, 2, 102, n, q, 1.0, rng)) == 1
    # equal scores: each is chosen
    n = np.array([4, 4, 4], dtype=np.int64)
    q = np.array([2.0, 2.0, 2.0])
    assert {int(k.choose_ucb1(0, 3, 12, n, q, 1.0, rng)) for _ in range(200)} == {0, 1, 2}


def test_the_flat_pomcp_has_no_wait(tmp_path):
    problem, lab = lab_search(tmp_path, planner="pomcp")
    w = problem.world
    ptr, idx = flat_options(w)
    for c in w.free_cells:
        opts = idx[ptr[c]:ptr[c + 1]]
        assert c not in opts
        assert sorted(opts.tolist()) == sorted(int(x) for x in w.neighbours[c] if x >= 0)


def test_the_tlppo_profile_waits_at_an_lppo(tmp_path):
    problem, lab = lab_search(tmp_path)
    w = problem.world
    lppo = int(next(c for c in w.lppo if c not in (w.start, w.goal)))
    assert lppo in lab.opt_idx[lab.opt_ptr[lppo]:lab.opt_ptr[lppo + 1]]


@pytest.mark.parametrize("budget, expected", [
    (5, (5, 5)), (10, (10, 10)), (20, (10, 20)), (100, (10, 100)), (200, (20, 200)), (1000, (100, 1000)),
    (50_000, (5000, 50_000)), (100_000, (5000, 50_000)), (1_000_000, (5000, 50_000)),
])
def test_the_labs_particle_counts(budget, expected):
    assert lab_counts(budget) == expected


def test_the_runs_budget_reaches_the_filter(tmp_path):
    arena = arena_for(tmp_path, "plugins.particle.profile=lab-2022", "plugins.tlppo.profile=lab-2022")
    session = Session(arena, "tlppo", 1000)
    assert (session.belief.n, session.belief.attempts) == (100, 1000)
    assert session.problem.budget == Budget(branches=1000)
    session.close()
    # a filter built without a run's budget keeps its own counts
    belief = make_filter("particle", make_problem(arena))
    assert belief.n == 1000


def test_the_labs_belief_updates(tmp_path):
    arena = arena_for(tmp_path, "plugins.particle.profile=lab-2022")
    session = Session(arena, "shortest-path", 200)
    belief, problem = session.belief, session.problem
    w = problem.world
    rng = np.random.default_rng(8)
    start = int(w.start)
    belief.reset(Observation(step=0, prey=start), rng)
    held = belief.states[: belief.count]
    assert 0 < belief.count <= belief.n == 20
    assert not w.visible[start, held[:, 0]].any()
    # a sighting: every particle is the observed state, heading for the prey
    prey = int(w.next_hop[start, w.goal])
    seen = int(next(c for c in w.free_cells if w.visible[prey, c] and c != prey))
    belief.update(Observation(step=1, prey=prey, predator=seen), rng)
    assert belief.count == belief.n
    assert np.all(belief.states[:, 0] == seen) and np.all(belief.states[:, 1] == prey)
    # unseen afterwards: survivors and replays from the sighting, none in the prey's sight
    nxt = int(w.next_hop[prey, w.goal])
    belief.update(Observation(step=2, prey=nxt), rng)
    held = belief.states[: belief.count]
    assert belief.count <= belief.n
    assert not w.visible[nxt, held[:, 0]].any()
    assert np.all(w.distance[seen, held[:, 0]] <= 1)  # one turn of a 0.4-speed robot from where it was seen
    assert belief.sample(5, rng).shape == (5 if belief.count else 0, problem.predator.state_size)
    session.close()


@pytest.mark.parametrize("planner", ["tlppo", "pomcp"])
def test_the_lab_planners_play_legal_moves(tmp_path, planner):
    arena = arena_for(tmp_path, f"plugins.{planner}.profile=lab-2022", "plugins.particle.profile=lab-2022")
    session = Session(arena, planner, 50)
    results = session.play(3, range(2))
    session.close()
    assert [r["outcome"] in ("goal", "capture", "timeout") for r in results] == [True, True]


def test_the_labs_backup_follows_each_nodes_last_choice_past_the_simulated_path(tmp_path):
    """The lab's ``update_reward`` (``backup_path: last-best``): a short simulation through the same root
    edge as a longer one before it also backs up the deeper edges the longer one chose."""
    problem, lab = lab_search(tmp_path, planner="pomcp")
    root = int(problem.world.start)
    counts = {}
    for last_best in (False, True):
        tree = run_one(lab, problem, root, far_state(problem, root), 5, _lab_kernels.SAME, -10.0, last_best=last_best)
        a = tree.a
        first = np.flatnonzero(a["edge_n"][: int(tree.counts[1])] > 0)
        assert len(first) == 5  # one edge a step (the flat POMCP descends at every step)
        e0, m = tree.root()
        (taken,) = [e for e in range(e0, e0 + m) if a["edge_n"][e] > 0]
        for e in range(e0, e0 + m):  # make the second simulation take the same root edge
            if e != taken:
                a["edge_n"][e], a["edge_q"][e] = 10**6, -1e9
        tree = run_one(lab, problem, root, far_state(problem, root), 1, _lab_kernels.SAME, -10.0, seed=1,
                       last_best=last_best, clear=False)
        counts[last_best] = sorted(int(n) for n in a["edge_n"][first])
    assert counts[False] == [1, 1, 1, 1, 2]  # the simulated path: the root edge only
    assert counts[True] == [2, 2, 2, 2, 2]  # the last choices: the whole earlier path


def test_one_descent_a_step_makes_a_wait_below_the_root_cost_a_step(tmp_path):
    """TLPPO's LPPOs are their own options (a wait): with ``descent: repeat`` a wait chosen below the
    root is followed by another descent in the same step; with ``once`` (the lab's loop) it holds the prey
    a step, so a simulation's path never has more edges than its steps plus the root's."""
    problem, lab = lab_search(tmp_path, planner="tlppo")
    w = problem.world
    waits = [c for c in range(w.size) if lab.opt_ptr[c + 1] > lab.opt_ptr[c] and c in lab.opt_idx[lab.opt_ptr[c]:lab.opt_ptr[c + 1]]
             and any(w.distance[c, x] >= 8 and not w.visible[c, x] for x in w.free_cells)]
    assert waits, "the arena has LPPOs that are their own option"
    horizon = 3
    most = {}
    for once in (False, True):
        levels = []
        for seed in range(400):
            root = int(waits[seed % len(waits)])
            tree = run_one(lab, problem, root, far_state(problem, root), horizon, _lab_kernels.SAME, -10.0, seed=seed, once=once)
            levels.append(int((tree.a["edge_n"][: int(tree.counts[1])] > 0).sum()))
        most[once] = max(levels)
    assert most[True] <= horizon + 1 < most[False]
