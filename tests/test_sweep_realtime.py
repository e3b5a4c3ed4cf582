"""Sweeps in real time: a variant (or the whole sweep) played on a clock, and Fig. 4 drawn from those points only."""

from __future__ import annotations

import json

from test_sweep_support import write_arena

from hexplan.cli import main
from hexplan.cli.commands.plot import realtime_bars
from hexplan.components import Budget
from hexplan.sweep import SweepSpec, Variant, is_real_time, parse_variant, plan, report, run_sweep, summarize
from hexplan_plugins.executors.local import LocalExecutor

# 50 world seconds per wall second: an episode of ~10 steps takes a few tens of milliseconds
FAST_CLOCK = "plugins.sim-realtime.time_scale=50"


def test_transport_is_a_component_key_of_a_variant_not_an_arena_override(tmp_path):
    arena = write_arena(tmp_path)
    rt = parse_variant(f"rt:transport=sim-realtime,{FAST_CLOCK}")
    assert rt.transport == "sim-realtime" and rt.arena_overrides == (("plugins.sim-realtime.time_scale", "50"),)
    spec = SweepSpec(str(arena), ("shortest-path",), (Budget(1),), 2, variants=(Variant(""), rt))
    tasks = plan(spec)
    assert [t.transport for t in tasks] == ["sim", "sim", "sim-realtime", "sim-realtime"]
    assert [t.transport for t in plan(SweepSpec(str(arena), ("shortest-path",), (Budget(1),), 1, transport="sim-realtime"))] == ["sim-realtime"]


def test_real_time_points_are_kept_apart_from_the_lockstep_curves(tmp_path):
    arena = write_arena(tmp_path)
    out = tmp_path / "r.jsonl"
    spec = SweepSpec(str(arena), ("shortest-path",), (Budget(1),), 3, seed=4,
                     variants=(Variant(""), parse_variant(f"rt:transport=sim-realtime,{FAST_CLOCK}")))
    run = run_sweep(spec, LocalExecutor(workers=0), out)
    assert run.done == 6
    by_variant = {r["variant"]: r for r in run.episodes}
    assert by_variant["rt"]["transport"] == "sim-realtime" and by_variant[""]["transport"] == "sim"
    assert "late_decisions" in by_variant["rt"]["faults"]  # the clocked transport's counters are kept per episode
    summary = report(summarize(run.episodes))
    assert [(r["variant"], r["transport"]) for r in summary["real_time"]] == [("rt", "sim-realtime")]
    assert {(c["planner"], c["variant"]) for c in summary["curves"]} == {("shortest-path", "")}
    bars = realtime_bars(summary)
    assert [b["label"] for b in bars] == ["shortest-path (rt)\n1 br"] and "late" in bars[0]["note"]
    assert all(is_real_time(r) == (r["variant"] == "rt") for r in summary["rows"])


def test_lockstep_only_results_draw_the_estimate_not_fig_4(tmp_path, capsys):
    arena = write_arena(tmp_path)
    out = tmp_path / "r.jsonl"
    run_sweep(SweepSpec(str(arena), ("shortest-path",), (Budget(1), Budget(2)), 2, seed=1), LocalExecutor(workers=0), out)
    assert main(["plot", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["real_time"] == [] and summary["curves"][0]["fits_deadline"]["branches"] == 2
    assert main(["plot", str(out), "--markdown"]) == 0
    assert "transport" not in capsys.readouterr().out  # the column appears only with real-time points


def test_sweep_command_takes_a_transport_and_refuses_to_mix_it_on_resume(tmp_path, capsys):
    arena = write_arena(tmp_path)
    out = tmp_path / "r.jsonl"
    args = ["sweep", str(arena), "-p", "shortest-path", "-b", "1", "-n", "2", "--workers", "0", "-q", "--out", str(out), "--set", FAST_CLOCK]
    assert main(args + ["-t", "sim-realtime"]) == 0
    printed = capsys.readouterr().out
    assert "in real time (sim-realtime, 1)" in printed and "late" in printed
    assert main(["plot", str(out), "--markdown"]) == 0
    assert "| sim-realtime |" in capsys.readouterr().out
    assert main(args) == 2  # the same file, now lockstep: another sweep
    assert "--transport sim-realtime (now sim)" in capsys.readouterr().err
    assert main(args + ["-t", "no-such-transport"]) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_common_seeds_pair_the_variants_episode_by_episode(tmp_path, capsys):
    from hexplan.sweep import paired_difference

    arena = write_arena(tmp_path)
    variants = (Variant("a"), Variant("b", (("predator.speed", "0.9"),)))
    own = plan(SweepSpec(str(arena), ("shortest-path",), (Budget(1),), 3, seed=5, variants=variants))
    common = plan(SweepSpec(str(arena), ("shortest-path",), (Budget(1),), 3, seed=5, variants=variants, common_seeds=True))
    assert own[0].seed != own[3].seed and common[0].seed == common[3].seed
    out = tmp_path / "r.jsonl"
    args = ["sweep", str(arena), "-p", "shortest-path", "-b", "1", "-n", "30", "--workers", "0", "-q", "--out", str(out),
            "--common-seeds", "--variant", "a", "--variant", "b:predator.speed=0.9"]
    assert main(args) == 0
    capsys.readouterr()
    assert main(args[:-5] + ["--variant", "a"]) == 2  # the same file without common seeds: another sweep
    assert "--common-seeds on (now off)" in capsys.readouterr().err
    assert main(["plot", str(out), "--by-budget", "1", "--variant", "a,b"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert "Δ" not in lines[2] and "Δ" in lines[3]  # the second row is compared with the first
    # the paired difference is the mean of per-episode differences, over the episodes that pair up
    before = [{"index": i, "seed": i, "outcome": "goal"} for i in range(4)]
    after = [{"index": i, "seed": i, "outcome": "goal" if i else "capture"} for i in range(4)] + [{"index": 9, "seed": 9, "outcome": "goal"}]
    d = paired_difference(before, after)
    assert d["pairs"] == 4 and d["difference"] == -0.25 and d["low"] < -0.25 < d["high"]
    assert paired_difference(before, [{"index": 0, "seed": 77, "outcome": "goal"}]) is None
