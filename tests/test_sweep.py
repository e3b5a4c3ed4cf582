"""The sweep machinery: the grid, seeds, the results file, resume after a crash, and the summary."""

from __future__ import annotations

import json
import math

import pytest
from test_sweep_support import FailingChunk, comparable, shortest_path_chunk, write_arena

from hexplan.agent import episode_seed as agent_episode_seed
from hexplan.components import Budget
from hexplan.sweep import (
    SweepError,
    SweepSpec,
    Variant,
    branches_to_reach,
    budget_label,
    curves,
    episode_seed,
    make_chunks,
    parse_budgets,
    parse_variant,
    plan,
    point_seed,
    read_results,
    fits_deadline,
    report,
    run_sweep,
    summarize,
    wilson,
)
from hexplan_plugins.executors.local import LocalExecutor


def labels(text: str) -> list[str]:
    return [budget_label(b) for b in parse_budgets(text)]


def test_budgets_fill_the_1_2_5_series_and_take_times():
    assert labels("5,10,...,200") == ["5", "10", "20", "50", "100", "200"]
    assert labels("5..2000") == ["5", "10", "20", "50", "100", "200", "500", "1000", "2000"]
    assert labels("1000,20k,150ms,1000/150ms,1000") == ["1000", "20000", "150ms", "1000/150ms"]
    assert labels("3,...,30") == ["3", "5", "10", "20", "30"]


@pytest.mark.parametrize("bad", ["", "0", "-5", "abc", "10,...", "...,10", "200,...,100", "5..1", "150xs", "100/fast"])
def test_bad_budgets_are_user_errors(bad):
    with pytest.raises(SweepError):
        parse_budgets(bad)


def test_variants_keep_commas_inside_values():
    v = parse_variant("visible:lppo.options=visible,predator.spawn.cells=[1,2,3],rules=paper")
    assert v == Variant("visible", (("lppo.options", "visible"), ("predator.spawn.cells", "[1,2,3]"), ("rules", "paper")))
    assert parse_variant("base") == Variant("base", ())
    for bad in ("", ":a=1", "na me:a=1", "x:novalue"):
        with pytest.raises(SweepError):
            parse_variant(bad)


def test_spec_rejects_duplicates_and_empty_grids(tmp_path):
    arena = str(write_arena(tmp_path))
    with pytest.raises(SweepError, match="twice"):
        SweepSpec(arena, ("a", "a"), (Budget(5),), 1)
    with pytest.raises(SweepError, match="episodes"):
        SweepSpec(arena, ("a",), (Budget(5),), 0)
    with pytest.raises(SweepError, match="unique"):
        SweepSpec(arena, ("a",), (Budget(5),), 1, variants=(Variant("x"), Variant("x")))


def test_seeds_depend_on_the_unit_only(tmp_path):
    arena = str(write_arena(tmp_path))
    small = SweepSpec(arena, ("tlppo",), (Budget(10),), 5, seed=7)
    big = SweepSpec(arena, ("pomcp", "tlppo"), (Budget(5), Budget(10), Budget(100)), 9, seed=7,
                    variants=(Variant(""), Variant("b", (("rules", "paper"),))))

    def units(spec):
        return {(t.planner, budget_label(t.budget), t.variant, t.index): agent_episode_seed(t.seed, t.index) for t in plan(spec)}

    big_units = units(big)
    assert all(big_units[k] == seed for k, seed in units(small).items())  # adding points changes no other unit
    assert len(set(big_units.values())) == len(big_units)  # every unit its own stream
    assert len({t.seed for t in plan(big)}) == 2 * 3 * 2  # one run seed per point, shared by its episodes
    assert episode_seed(7, "tlppo", "10", "", 3) == big_units[("tlppo", "10", "", 3)]
    assert episode_seed(7, "tlppo", "10", "", 0) != episode_seed(8, "tlppo", "10", "", 0)
    assert point_seed(7, "tlppo", "10", "b") != point_seed(7, "tlppo", "10", "")


def test_chunks_hold_one_point_and_shrink_with_the_budget(tmp_path):
    arena = str(write_arena(tmp_path))
    spec = SweepSpec(arena, ("p",), (Budget(5), Budget(20_000)), 60)
    chunks = make_chunks(plan(spec))
    assert all(len({(t.planner, budget_label(t.budget), t.variant) for t in c}) == 1 for c in chunks)
    sizes = {b: sorted(len(c) for c in chunks if c[0].budget.branches == b) for b in (5, 20_000)}
    assert sizes[5] == [10, 50] and sizes[20_000] == [2] * 30
    assert sorted((t.budget.branches, t.index) for c in chunks for t in c) == sorted((t.budget.branches, t.index) for t in plan(spec))


def spec_for(tmp_path, episodes=6, seed=3, planners=("sp",), budgets=(1, 4, 100), variants=(Variant(""),)):
    return SweepSpec(str(write_arena(tmp_path)), planners, tuple(Budget(b) for b in budgets), episodes, seed=seed, variants=variants)


def test_a_sweep_streams_every_unit_once_with_its_key(tmp_path):
    spec = spec_for(tmp_path, variants=(Variant(""), Variant("same-cell", (("capture.rule", "same-cell"),))))
    out = tmp_path / "r.jsonl"
    run = run_sweep(spec, LocalExecutor(workers=0), out, fn=shortest_path_chunk, chunk_size=4)
    header, runs, episodes = read_results(out)
    assert header["seed"] == 3 and len(runs) == 1
    assert run.done == len(episodes) == 2 * 3 * 6
    assert len({(r["planner"], r["budget"], r["variant"], r["index"]) for r in episodes}) == len(episodes)
    assert {r["outcome"] for r in episodes} <= {"goal", "capture", "timeout"}
    assert {r["seed"] for r in episodes} == {agent_episode_seed(t.seed, t.index) for t in plan(spec)}
    assert {r["point_seed"] for r in episodes} == {t.seed for t in plan(spec)}


def test_resume_runs_only_what_is_missing(tmp_path):
    out = tmp_path / "r.jsonl"
    first = run_sweep(spec_for(tmp_path, episodes=4), LocalExecutor(workers=0), out, fn=shortest_path_chunk)
    again = run_sweep(spec_for(tmp_path, episodes=4), LocalExecutor(workers=0), out, fn=shortest_path_chunk)
    assert (first.done, again.done, again.skipped) == (12, 0, 12)
    more = run_sweep(spec_for(tmp_path, episodes=7, budgets=(1, 4, 100, 1000)), LocalExecutor(workers=0), out, fn=shortest_path_chunk)
    assert (more.skipped, more.done) == (12, 7 * 4 - 12)
    clean = tmp_path / "clean.jsonl"
    run_sweep(spec_for(tmp_path, episodes=7, budgets=(1, 4, 100, 1000)), LocalExecutor(workers=0), clean, fn=shortest_path_chunk, chunk_size=3)
    assert comparable(read_results(out)[2]) == comparable(read_results(clean)[2])


def test_a_crash_loses_nothing_finished_and_a_rerun_completes_it(tmp_path):
    out = tmp_path / "r.jsonl"
    spec = spec_for(tmp_path, episodes=6)
    with pytest.raises(SweepError, match="(?s)planner exploded.*rerun"):
        run_sweep(spec, LocalExecutor(workers=0), out, fn=FailingChunk(budget=4, bad=4), chunk_size=2)
    saved = read_results(out)[2]
    # chunks of budget 1 (3) and the first two of budget 4 (2) finished before the failing one
    assert len(saved) == 6 + 4
    # a process killed while writing leaves a torn last line: it is ignored and cut off
    with open(out, "a") as f:
        f.write('{"record": "episode", "planner": "sp", "bud')
    assert len(read_results(out)[2]) == 10
    rest = run_sweep(spec, LocalExecutor(workers=0), out, fn=shortest_path_chunk)
    assert (rest.skipped, rest.done) == (10, 8)
    clean = tmp_path / "clean.jsonl"
    run_sweep(spec, LocalExecutor(workers=0), clean, fn=shortest_path_chunk)
    assert comparable(read_results(out)[2]) == comparable(read_results(clean)[2])
    assert all(json.loads(line) for line in out.read_text().splitlines())


def test_ctrl_c_keeps_the_finished_chunks(tmp_path):
    out = tmp_path / "r.jsonl"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec_for(tmp_path), LocalExecutor(workers=0), out, fn=FailingChunk(budget=100, bad=0, exc=KeyboardInterrupt), chunk_size=3)
    assert len(read_results(out)[2]) == 12


def test_a_results_file_of_another_sweep_is_refused(tmp_path):
    out = tmp_path / "r.jsonl"
    run_sweep(spec_for(tmp_path, episodes=2), LocalExecutor(workers=0), out, fn=shortest_path_chunk)
    with pytest.raises(SweepError, match="seed 3 .now 4."):
        run_sweep(spec_for(tmp_path, episodes=2, seed=4), LocalExecutor(workers=0), out, fn=shortest_path_chunk)
    other = spec_for(tmp_path, episodes=2, variants=(Variant("", (("capture.rule", "same-cell"),)),))
    with pytest.raises(SweepError, match="variant ''"):
        run_sweep(other, LocalExecutor(workers=0), out, fn=shortest_path_chunk)
    same = spec_for(tmp_path, episodes=2)
    (tmp_path / "small.yaml").write_text((tmp_path / "small.yaml").read_text().replace("39]", "41]"))
    with pytest.raises(SweepError, match="arena .* hash"):
        run_sweep(same, LocalExecutor(workers=0), out, fn=shortest_path_chunk)


def test_wilson_interval_matches_known_values():
    lo, hi = wilson(5, 10)
    assert (round(lo, 4), round(hi, 4)) == (0.2366, 0.7634)
    lo, hi = wilson(0, 10)
    assert lo == 0.0 and round(hi, 4) == 0.2775
    lo, hi = wilson(86, 100)
    assert lo < 0.86 < hi and round(lo, 3) == 0.779
    assert wilson(0, 0) == (0.0, 1.0)


def rec(planner, budget, outcome, times=(1.0,), variant=""):
    return {"planner": planner, "budget": str(budget), "branches": budget, "ms": None, "variant": variant,
            "outcome": outcome, "steps": 3, "decision_ms": list(times)}


def test_summary_counts_survival_and_percentiles():
    recs = [rec("a", 10, "goal", [1.0, 2.0])] * 3 + [rec("a", 10, "capture", [100.0])] + [rec("a", 10, "timeout")] \
        + [rec("a", 100, "goal", [10.0])] * 9 + [rec("a", 100, "capture", [300.0])] + [rec("b", 10, "capture")] * 2
    rows = summarize(recs, planners=["b", "a"])
    assert [(r["planner"], r["budget"]) for r in rows] == [("b", "10"), ("a", "10"), ("a", "100")]
    a10 = rows[1]
    assert (a10["episodes"], a10["goal"], a10["capture"], a10["timeout"]) == (5, 3, 1, 1)
    assert a10["survival"] == 0.6 and (a10["ci_low"], a10["ci_high"]) == wilson(3, 5)
    assert a10["decision_p50_ms"] == 1.5 and a10["decisions"] == 8
    assert math.isclose(a10["us_per_branch"], (3 * 3.0 + 100 + 1) * 1000 / (8 * 10))
    curve = curves(rows)[("a", "")]
    reach = branches_to_reach(curve, 0.86)
    assert reach["first"] == 100 and reach["significant"] is None
    # 0.6 at 10, 0.9 at 100: 0.86 is crossed at 10 ** (1 + 0.26 / 0.3) on a log axis
    assert math.isclose(reach["interpolated"], 10 ** (1 + 0.26 / 0.3))
    assert fits_deadline(curve, 150.0)["budget"] == "10"  # p99 at 100 branches is near 300 ms
    full = report(rows)
    assert {(c["planner"], c["reach"]["first"]) for c in full["curves"]} == {("a", 100), ("b", None)}
