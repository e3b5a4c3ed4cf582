"""POMCP's root-parallel workers, its compact tree and its ``free-run`` leaf values.

Determinism is the contract: the same seed and the same number of workers give the same decisions,
whatever the threads' timing. Speed is measured by ``hexplan bench planners --workers``, never here.
"""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest
from test_planners import HiddenUniform

from hexplan import Budget, ConfigError, Observation
from hexplan.arena import load_arena
from hexplan.assemble import make_component, make_problem
from hexplan.cli.app import main
from hexplan_plugins.planners._search import decision_rewards, free_run
from hexplan_plugins.planners.pomcp import HistoryTree, Pomcp, PomcpParams

ARENA = """
    name: walled5
    layout: {radius: 5}
    start: [-10, 0]
    goal: [10, 0]
    obstacles: [{line: [[0, -4], [0, 2]]}]
    predator: {speed: 1.0, randomness: 0.1}
    """


@pytest.fixture(scope="module")
def problem(tmp_path_factory):
    path = tmp_path_factory.mktemp("walled") / "arena.yaml"
    path.write_text(textwrap.dedent(ARENA))
    return make_problem(load_arena(path))


def decisions(problem, params: PomcpParams, seed: int, budget: Budget = Budget(branches=2_000)) -> list:
    planner = Pomcp(problem, params)
    w = problem.world
    rng = np.random.default_rng(seed)
    out = []
    for step, prey in enumerate((int(w.start), int(w.free_cells[len(w.free_cells) // 2]), int(w.free_cells[5]))):
        d = planner.decide(Observation(step, prey), HiddenUniform(w, prey), budget, rng)
        out.append((d.cell, d.branches, d.info))
    planner.close()
    return out


def test_same_seed_and_workers_give_the_same_decisions(problem):
    two = decisions(problem, PomcpParams(workers=2), 3)
    assert two == decisions(problem, PomcpParams(workers=2), 3)
    assert all(branches == 2_000 and info["workers"] == 2 for _, branches, info in two)
    assert two != decisions(problem, PomcpParams(workers=2), 4)  # the root values depend on the samples
    three = decisions(problem, PomcpParams(workers=3), 3)
    assert three == decisions(problem, PomcpParams(workers=3), 3)
    assert [info for _, _, info in three] != [info for _, _, info in two]


def test_workers_merge_their_roots(problem):
    """The root's visits are the workers' summed: every simulation of every worker counts once."""
    planner = Pomcp(problem, PomcpParams(workers=2))
    w = problem.world
    prey = int(w.start)
    d = planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=1_001), np.random.default_rng(1))
    visits = [int(t.root()[0].sum()) for t in planner.trees]
    assert sorted(visits) == [500, 501] and d.branches == 1_001
    assert d.info["nodes"] == sum(int(t.counts[0]) for t in planner.trees)
    # fewer branches than workers: only as many workers run
    d = planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=1), np.random.default_rng(1))
    assert d.branches == 1 and d.info["nodes"] == 2
    planner.close()


def test_a_forked_child_starts_its_own_threads(problem):
    """After a fork the parent's pool has no threads in the child: the planner must not wait on it."""
    planner = Pomcp(problem, PomcpParams(workers=2))
    w = problem.world
    prey = int(w.start)
    planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=200), np.random.default_rng(1))
    parent_pool = planner._pool
    planner._pool_pid = -1  # as seen from a forked child
    d = planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=200), np.random.default_rng(1))
    assert d.branches == 200 and planner._pool is not parent_pool
    parent_pool.shutdown()
    planner.close()


def test_workers_under_a_time_budget(problem):
    planner = Pomcp(problem, PomcpParams(workers=2))
    w = problem.world
    prey = int(w.start)
    d = planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(ms=30), np.random.default_rng(2))
    assert d.branches > 2 and d.cell in {int(c) for c in w.neighbours[prey] if c >= 0} | {prey}
    planner.close()


def test_one_worker_is_the_serial_search(problem):
    """``workers: 1`` is the search the golden digests record; "auto" picks a count >= 1."""
    assert decisions(problem, PomcpParams(), 5) == decisions(problem, PomcpParams(workers=1), 5)
    assert PomcpParams(workers="auto").worker_count() >= 1


def test_compact_tree_stops_at_its_index_range(problem, monkeypatch):
    tree = HistoryTree(7, nodes=8)
    assert all(a.dtype in (np.int32, np.float64) for a in tree.a.values()) and tree.a["a_q"].dtype == np.float64
    monkeypatch.setattr(HistoryTree, "MAX_NODES", 100)
    tree.clear(0)
    assert tree.ensure(1_000) == 98 and tree.capacity == 100
    # a search whose tree fills up stops there, and says how many simulations it ran
    planner = Pomcp(problem, PomcpParams())
    w = problem.world
    prey = int(w.start)
    d = planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=5_000), np.random.default_rng(0))
    assert d.branches < 100 and d.info["nodes"] <= 100


def test_free_run_leaf_values(problem):
    """The ``free-run`` leaf: the walk to the goal with no predator, cut at the horizon."""
    planner = Pomcp(problem, PomcpParams(rollout="free-run"))
    g = planner.game
    w = problem.world
    leaf = planner.kernels.free_run_leaf
    cell = int(w.free_cells[3])
    d = int(w.distance[cell, w.goal])
    gamma, step = g.rewards[1], g.rewards[0]
    far = decision_rewards(g, Observation(0, cell), d + 5, 1000, "free-run")
    assert leaf(g.w, cell, d + 5, far) == pytest.approx(free_run(g.w, cell, far))
    # cut 3 steps short: three steps' costs, then the free run from 3 steps closer
    assert leaf(g.w, cell, d - 3, far) == pytest.approx(free_run(g.w, cell, far))
    zero = decision_rewards(g, Observation(0, cell), d - 3, 1000, "zero")
    walked = sum(step * gamma ** k for k in range(d - 3))
    assert leaf(g.w, cell, d - 3, zero) == pytest.approx(walked)
    timeout = decision_rewards(g, Observation(0, cell), d - 3, 1000, "timeout")
    assert leaf(g.w, cell, d - 3, timeout) == pytest.approx(walked + gamma ** (d - 3) * g.timeout)
    d0 = planner.decide(Observation(0, int(w.start)), HiddenUniform(w, int(w.start)), Budget(branches=3_000), np.random.default_rng(0))
    assert d0.branches == 3_000 and d0.cell != int(w.start)  # nothing threatens in the tree's view: it walks


def test_workers_parameter_is_checked(problem, tmp_path):
    for bad in (0, -1, "two", True):
        with pytest.raises(ValueError, match="workers"):
            PomcpParams(workers=bad)
    with pytest.raises(ValueError, match="lab-2022"):
        PomcpParams(search="lab-2022", workers=2)
    path = tmp_path / "a.yaml"
    path.write_text(textwrap.dedent(ARENA) + "plugins: {pomcp: {workers: 0}}\n")
    with pytest.raises(ConfigError, match="workers"):
        a = load_arena(path)
        make_component("planner", "pomcp", a, make_problem(a))


def test_bench_workers_rows(tmp_path, capsys):
    path = tmp_path / "a.yaml"
    path.write_text("name: tiny\nlayout: {radius: 3}\npredator: {speed: 0.5}\n")
    code = main(["bench", "planners", "--arena", str(path), "--planners", "pomcp", "--budgets", "20", "--workers", "1,2",
                 "--episode-decisions", "2", "--decisions", "3", "--max-episodes", "3", "--no-pomdp-py", "--json"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    rows = report["worlds"][str(path)]["rows"]
    assert [r["workers"] for r in rows] == [1, 2]
    assert all(2 <= r["decisions"] <= 4 and r["cpu_s_per_decision"] > 0 and r["reused_mean"] is None for r in rows)
    assert len(report["load_average"]) == 3
    assert main(["bench", "planners", "--workers", "0"]) == 2
    assert "--workers" in capsys.readouterr().err


# -- tree reuse (plugins.pomcp.reuse) -------------------------------------------------------------------

def fields(tree: HistoryTree) -> dict[str, np.ndarray]:
    a = tree.a
    return {"visits": a["h_visits"], "move_visits": a["a_n"], "move_head": a["a_head"], "prey": a["h_prey"], "q": a["a_q"],
            "obs": a["o_obs"], "child": a["o_node"], "next": a["o_next"]}


def subtree(tree: HistoryTree, node: int) -> list[int]:
    """The nodes under ``node`` (itself included), by the entry lists."""
    f, out, todo = fields(tree), [], [node]
    while todo:
        n = todo.pop()
        out.append(n)
        for action in range(tree.actions):
            e = int(f["move_head"][n, action])
            while e >= 0:
                todo.append(int(f["child"][e]))
                e = int(f["next"][e])
    return out


def test_reroot_keeps_the_subtree_exactly(problem):
    planner = Pomcp(problem, PomcpParams())
    w = problem.world
    prey = int(w.start)
    planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=3_000), np.random.default_rng(8))
    old = planner.tree
    visits, _ = old.root()
    action = int(np.argmax(visits))
    f = fields(old)
    e = int(f["move_head"][0, action])
    child = int(f["child"][e])
    new = HistoryTree(old.actions, nodes=16)
    kept = new.reroot(old, child, planner.kernels.reroot)
    nodes = subtree(old, child)
    assert kept == len(nodes) == int(new.counts[0]) and int(new.counts[1]) == kept - 1
    g = fields(new)
    assert sorted(int(f["visits"][n]) for n in nodes) == sorted(g["visits"][:kept].tolist())
    np.testing.assert_array_equal(g["move_visits"][0], f["move_visits"][child])
    np.testing.assert_array_equal(g["q"][0], f["q"][child])
    assert int(g["prey"][0]) == int(f["prey"][child])
    assert sorted(subtree(new, 0)) == list(range(kept))


def episode(problem, params: PomcpParams, seed: int, steps: int = 4) -> list:
    """Decisions along a walk to the goal (the prey taking each decision's move; the predator unseen)."""
    planner = Pomcp(problem, params)
    w = problem.world
    rng = np.random.default_rng(seed)
    planner.reset(rng)
    prey, out = int(w.start), []
    for step in range(steps):
        d = planner.decide(Observation(step, prey), HiddenUniform(w, prey), Budget(branches=1_500), rng)
        out.append((d.cell, d.info))
        prey = d.cell
    planner.close()
    return out


def test_reuse_carries_the_subtree_and_stays_reproducible(problem):
    for workers in (1, 2):
        params = PomcpParams(reuse=True, workers=workers, patience=0)
        first = episode(problem, params, 9)
        assert first == episode(problem, params, 9)
        reused = [info["reused"] for _, info in first]
        assert reused[0] == 0 and max(reused[1:]) > 0  # the move made and "unseen" were simulated
        assert all(info["visits"] <= 1_500 + r for (_, info), r in zip(first, reused))
    plain = episode(problem, PomcpParams(patience=0), 9)
    assert all("reused" not in info for _, info in plain)
    with pytest.raises(ValueError, match="reuse"):
        PomcpParams(search="lab-2022", reuse=True)


def test_reuse_starts_afresh_after_a_forced_move_or_a_jump(problem):
    planner = Pomcp(problem, PomcpParams(reuse=True, patience=0))
    w = problem.world
    rng = np.random.default_rng(2)
    prey = int(w.start)
    d = planner.decide(Observation(0, prey), HiddenUniform(w, prey), Budget(branches=1_000), rng)
    # a step not following the last decision (a new episode, or steps missed): nothing is kept
    d2 = planner.decide(Observation(5, d.cell), HiddenUniform(w, d.cell), Budget(branches=1_000), rng)
    assert d2.info["reused"] == 0
    # the deadline forces the shortest path: the next decision searches a fresh tree
    forced = planner.decide(Observation(problem.max_steps - 2, d2.cell), HiddenUniform(w, d2.cell), Budget(branches=1_000), rng)
    assert forced.info["reason"] == "deadline"
    assert planner._last is None  # the move made was not the search's: its tree says nothing of what follows


def test_threads_are_refused_on_a_worlds_on_demand_routes(problem):
    """A large world's route store is written by the kernels that read it: threads would race on it."""
    from dataclasses import replace

    from hexplan.errors import InputError

    large = replace(problem, world=replace(problem.world, routes=object()))
    with pytest.raises(InputError, match="on-demand routes"):
        Pomcp(large, PomcpParams(workers=2))
