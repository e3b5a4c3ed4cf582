"""The particle filter's batch loop (issue 14): borrowed views change nothing, and the predator's table
turns (``PredatorModel.table``/``table_turns``) follow the exact one-turn distribution.

Statistical checks are seeded (the same draws every run) and use 20,000 independent turns per row:
a chi-square goodness-of-fit test against :class:`ReactiveTransition`'s exact rows, captures a bin of
their own; and, for the filter as a whole, ``hexplan bench filters``' comparison with its numpy reference.
"""

from __future__ import annotations

import dataclasses
import json

import numba
import numpy as np
import pytest
from hexplan_plugins.filters import _kernels
from hexplan_plugins.predators import reactive
from hexplan_plugins.predators._reactive_table import (
    AT_FIRST, AT_LIST, AT_NEIGHBOURS, AT_NEXT, AT_VISIBLE, N_CELLS, NO_HOP, build_table,
)
from hexplan_plugins.predators._reactive_transition import _destinations
from scipy import stats
from test_small_arena_support import OBSTACLES, problem_for

from hexplan.cli.app import main
from hexplan.rules import capture_args, captured

# the reactive predator's sub-step form (the only one with a table), with random moves, several
# sub-steps, visible destinations and its own cell among them
SUBSTEP_RULES = [
    ("rules=paper",),
    ("predator.speed=1.5", "predator.randomness=0.2"),
    ("predator.speed=2", "predator.destinations=visible", "capture.rule=same-cell", "predator.own_cell=included"),
]


def table_of(problem):
    return _kernels.model_table(problem.predator, problem.world.arrays())


@pytest.mark.parametrize("rules", SUBSTEP_RULES)
def test_the_table_holds_the_worlds_arrays_and_the_destination_lists(tmp_path, rules):
    problem = problem_for(tmp_path, *rules)
    w, params = problem.world.arrays(), problem.predator.params
    table = table_of(problem)
    n = int(table[N_CELLS])
    assert table.dtype == np.int32 and n == len(w.positions)
    pairs = np.arange(n * n)
    bits = table[table[AT_VISIBLE]:].view(np.uint32)
    sees = (bits[pairs >> 5] >> (pairs & 31).astype(np.uint32)) & 1
    np.testing.assert_array_equal(sees.reshape(n, n).astype(bool), w.visible)
    halves = table[table[AT_NEXT]:].view(np.uint32)
    hops = ((halves[pairs >> 1] >> (16 * (pairs & 1)).astype(np.uint32)) & 0xFFFF).astype(np.int64)
    np.testing.assert_array_equal(np.where(hops == NO_HOP, -1, hops).reshape(n, n), w.next_hop)
    np.testing.assert_array_equal(table[table[AT_NEIGHBOURS]: table[AT_NEIGHBOURS] + 6 * n].reshape(n, 6), w.neighbours)
    scratch = np.zeros(max(len(w.destination_cells), len(w.free_cells)), dtype=np.int32)
    want_visible = problem.arena.predator.destinations == "visible"
    own = problem.arena.predator.own_cell == "included"
    for c in w.free_cells:
        k = _destinations(w, want_visible, own, int(c), scratch)
        a, b = table[table[AT_FIRST] + c], table[table[AT_FIRST] + c + 1]
        np.testing.assert_array_equal(table[table[AT_LIST] + a: table[AT_LIST] + b], scratch[:k])
    assert build_table(w, params) is not None


@pytest.mark.parametrize("rules", ["rules=paper", "rules=cellworld-2022"])
def test_the_numpy_destination_lists_are_the_exact_transitions(tmp_path, rules):
    """The table's lists (numpy, no kernel compiled to build a table) are ``_destinations``' for every
    cell, occluded ones and both destination rules included."""
    from hexplan_plugins.predators._reactive_table import destination_lists

    w = problem_for(tmp_path, rules).world.arrays()
    scratch = np.zeros(max(len(w.destination_cells), len(w.free_cells), 1), dtype=np.int32)
    for want_visible in (False, True):
        for own in (False, True):
            lists = destination_lists(w, want_visible, own)
            for c in range(len(w.positions)):
                k = _destinations(w, want_visible, own, c, scratch)
                np.testing.assert_array_equal(lists[c], scratch[:k])


def test_no_table_for_the_turn_form_or_replaced_kernels(tmp_path):
    lab = problem_for(tmp_path, "rules=cellworld-2022")
    assert table_of(lab).shape == (0,)  # the turn form keeps step
    paper = problem_for(tmp_path, "rules=paper")
    replaced = dataclasses.replace(paper.predator, step=reactive.turn_step)
    assert replaced.table(replaced, paper.world.arrays()) is None
    assert table_of(dataclasses.replace(paper, predator=replaced)).shape == (0,)


@pytest.mark.parametrize("rules", SUBSTEP_RULES)
@pytest.mark.parametrize("step", ["table", "kernel"])
def test_one_turn_of_the_batch_follows_the_exact_transition(tmp_path, rules, step):
    """20,000 states at a cell with no destination yet (as after a spawn: the first sub-step draws one)
    through one ``propagate``: their end cells against the exact row, by a chi-square test."""
    problem = problem_for(tmp_path, *rules)
    model, w = problem.predator, problem.world.arrays()
    capture = capture_args(problem.capture)
    t = model.transition(model, w, capture)
    kernels = _kernels.kernels_for(model)
    table = table_of(problem) if step == "table" else _kernels.NO_TABLE
    assert (table.shape[0] > 0) == (step == "table")
    rng = np.random.default_rng(5)
    stream = np.array([2024, 14], dtype=np.uint64)
    draws = 20_000
    pvalues = []
    for prey in rng.choice(t.cells, 3, replace=False):
        for cell in rng.choice(t.cells, 8, replace=False):
            if captured(w, int(prey), int(cell), *capture):
                continue
            states = np.full((draws, model.state_size), int(cell), dtype=np.int32)
            alive = np.zeros(draws, dtype=np.bool_)
            kept = kernels.propagate(w, model.params, states, int(prey), -1, True, False, *capture, stream, alive, table)
            assert kept == alive.sum()
            exact = t.row(int(cell), int(prey))
            observed = np.append(np.bincount(states[alive, 0], minlength=t.size), draws - kept)
            expected = np.append(exact, max(0.0, 1.0 - exact.sum())) * draws
            assert observed[:-1][exact == 0].sum() == 0  # nothing ends where the exact turn cannot
            big = expected >= 5
            obs = np.append(observed[big], observed[~big].sum())
            exp = np.append(expected[big], expected[~big].sum())
            if exp[-1] == 0:
                obs, exp = obs[:-1], exp[:-1]
            if len(exp) > 1:
                pvalues.append(stats.chisquare(obs, exp * obs.sum() / exp.sum()).pvalue)
    assert len(pvalues) >= 8  # rows with a single outcome (a pursuit) have nothing to test
    # each row alone at 1 in 1,000, and together (Fisher's method) at 1 in 1,000: seeded, so no flakes
    assert min(pvalues) > 1e-3 / len(pvalues), pvalues
    assert stats.combine_pvalues(pvalues).pvalue > 1e-3, pvalues


@numba.njit(cache=True)
def counted_propagate(w, params, states, prey, seen, advance, condition, code, radius, los, rng, alive):
    """The batch loop as it was before borrowed views: the reactive kernels, the world's counted arrays."""
    kept = 0
    for i in range(states.shape[0]):
        s = states[i]
        ok = not captured(w, prey, s[0], code, radius, los)
        if ok and advance:
            for _ in range(reactive.moves(params, rng)):
                reactive.step(w, params, s, prey, rng)
                if captured(w, prey, s[0], code, radius, los):
                    ok = False
                    break
        if ok:
            ok = _kernels.consistent(w, s[0], prey, seen, condition, code, radius, los)
        alive[i] = ok
        kept += ok
    return kept


@pytest.mark.parametrize("rules", [("rules=paper",), ("rules=cellworld-2022",), SUBSTEP_RULES[1]])
def test_borrowed_views_give_the_same_states_and_stream(tmp_path, rules):
    """``propagate`` without a table (borrowed views, per-cell masks) plays exactly the counted loop:
    the same states, flags and random stream, with fewer and with more states than cells."""
    problem = problem_for(tmp_path, *rules)
    model, w = problem.predator, problem.world.arrays()
    capture = capture_args(problem.capture)
    kernels = _kernels.kernels_for(model)
    rng = np.random.default_rng(8)
    for n in (7, 3 * len(w.positions)):
        start = np.zeros((n, model.state_size), dtype=np.int32)
        kernels.spawn_many(w, model.params, int(w.free_cells[0]), np.array([3, 4], dtype=np.uint64), start)
        for prey in rng.choice(w.free_cells, 4, replace=False):
            seen = int(rng.choice(w.free_cells)) if rng.random() < 0.3 else -1
            for advance, condition in ((True, True), (True, False), (False, True)):
                a, b = start.copy(), start.copy()
                alive_a, alive_b = np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.bool_)
                sa, sb = np.array([99, 7], dtype=np.uint64), np.array([99, 7], dtype=np.uint64)
                ka = kernels.propagate(w, model.params, a, int(prey), seen, advance, condition, *capture, sa, alive_a,
                                       _kernels.NO_TABLE)
                kb = counted_propagate(w, model.params, b, int(prey), seen, advance, condition, *capture, sb, alive_b)
                assert ka == kb
                np.testing.assert_array_equal(a, b)
                np.testing.assert_array_equal(alive_a, alive_b)
                np.testing.assert_array_equal(sa, sb)


def test_the_filter_uses_the_table_unless_told_otherwise(tmp_path):
    from hexplan.assemble import make_component

    problem = problem_for(tmp_path, "rules=paper")
    assert make_component("filter", "particle", problem.arena, problem).table.shape[0] > 0
    kernel = problem_for(tmp_path, "rules=paper", "plugins.particle.step=kernel")
    assert make_component("filter", "particle", kernel.arena, kernel).table.shape[0] == 0
    with pytest.raises(Exception, match="step"):
        bad = problem_for(tmp_path, "rules=paper", "plugins.particle.step=fast")
        make_component("filter", "particle", bad.arena, bad)


def test_bench_filters_compares_with_the_numpy_reference(tmp_path, capsys):
    path = tmp_path / "arena.yaml"
    path.write_text(f"name: filt\nrules: paper\nlayout: {{radius: 5}}\nobstacles: {OBSTACLES}\n")
    assert main(["bench", "filters", "--arena", str(path), "-n", "1", "-f", "particle", "--particles", "400",
                 "--particles", "2000", "--repeats", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    rows = out["reference"]
    assert [r["size"] for r in rows] == [400, 2000]
    for r in rows:
        assert r["table"] and r["updates"] > 0 and r["runs"] == 6
        assert r["hexplan_ms"] > 0 and r["numpy_ms"] > 0
        assert 0 < r["p"] <= 1 and r["same"] == (r["p"] >= 0.01)
        assert r["same"], r  # the two implement one distribution: a seeded run that fails points at a bug
    assert len(out["load"]) == 3


def test_bench_filters_says_when_the_reference_cannot_play_the_predator(tmp_path, capsys):
    path = tmp_path / "arena.yaml"
    path.write_text(f"name: filt\nrules: cellworld-2022\nlayout: {{radius: 5}}\nobstacles: {OBSTACLES}\n")
    assert main(["bench", "filters", "--arena", str(path), "-n", "1", "-f", "particle", "--particles", "300"]) == 0
    assert "skipped: the reactive predator's turn form" in capsys.readouterr().out


def test_the_permutation_test_tells_different_distributions_apart():
    from hexplan.bench.filters import permutation_tv

    rng = np.random.default_rng(0)
    p = np.full(20, 1 / 20)
    q = p.copy()
    q[:5] += 0.02
    q[5:10] -= 0.02
    same = [rng.multinomial(2000, p) / 2000 for _ in range(16)]
    other = [rng.multinomial(2000, q) / 2000 for _ in range(8)]
    strata = np.zeros(8, dtype=int)
    assert permutation_tv(np.array(same[:8]), np.array(same[8:]), strata, rng)[2] > 0.01
    assert permutation_tv(np.array(same[:8]), np.array(other), strata, rng)[2] < 0.01


def test_bench_filters_times_episodes_before_and_after(tmp_path, capsys):
    path = tmp_path / "arena.yaml"
    path.write_text(f"name: filt\nrules: paper\nlayout: {{radius: 5}}\nobstacles: {OBSTACLES}\n")
    assert main(["bench", "filters", "--arena", str(path), "-n", "1", "-f", "particle", "--no-reference",
                 "--episode-runs", "2", "--episode-budget", "10", "--json"]) == 0
    e = json.loads(capsys.readouterr().out)["episodes"]
    assert e["before"] == "plugins.particle.step=kernel" and e["episodes"] == 2 and e["budget"] == 10
    for k in ("before", "after"):
        assert e["cpu_s"][k] > 0 and e["steps"][k] > 0 and 0 <= e["survived"][k] <= 2
    assert e["speedup"] == pytest.approx(e["cpu_s"]["before"] / e["cpu_s"]["after"])


def test_bench_filters_rejects_a_missing_before_interpreter(tmp_path, capsys):
    assert main(["bench", "filters", "--before-python", str(tmp_path / "nope"), "--episode-runs", "1"]) == 2
    err = capsys.readouterr().err
    assert "nope" in err and "Traceback" not in err
