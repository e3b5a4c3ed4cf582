"""``hexplan plot``: the three figures from a results file, and the points they are drawn from."""

from __future__ import annotations

import json

from PIL import Image
from test_sweep_support import shortest_path_chunk, write_arena

from hexplan.cli import main
from hexplan.cli.commands.plot import realtime_bars
from hexplan.components import Budget
from hexplan.sweep import SweepSpec, Variant, report, run_sweep, summarize
from hexplan_plugins.executors.local import LocalExecutor


def results(tmp_path):
    spec = SweepSpec(str(write_arena(tmp_path)), ("a", "b"), tuple(Budget(b) for b in (1, 10, 100, 1000)), 8, seed=2,
                     variants=(Variant(""), Variant("slow", (("predator.speed", "0.2"),))))
    out = tmp_path / "r.jsonl"
    run_sweep(spec, LocalExecutor(workers=0), out, fn=shortest_path_chunk)
    return out


def test_one_figure_of_three_panels_or_three_files(tmp_path, capsys):
    out = results(tmp_path)
    baseline = tmp_path / "baseline.jsonl"  # one budget: drawn as a level, and a bar of its own
    run_sweep(SweepSpec(str(tmp_path / "small.yaml"), ("floor",), (Budget(1),), 8, seed=2), LocalExecutor(workers=0), baseline, fn=shortest_path_chunk)
    fig = tmp_path / "figs" / "sweep.png"
    assert main(["plot", str(out), str(baseline), "--out", str(fig), "--paper", "--title", "test", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert "floor" in {b["label"] for b in realtime_bars(summary)}
    wide = Image.open(fig)
    assert wide.width > 2.5 * wide.height
    assert main(["plot", str(out), "--out", str(tmp_path / "f.svg"), "--separate"]) == 0
    for suffix in ("survival", "time", "realtime"):
        assert (tmp_path / f"f-{suffix}.svg").read_text().lstrip().startswith("<?xml")
    assert "wrote" in capsys.readouterr().err


def test_json_summary_has_every_point_and_curve(tmp_path, capsys):
    out = results(tmp_path)
    assert main(["plot", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert len(summary["rows"]) == 2 * 2 * 4 and all(r["episodes"] == 8 for r in summary["rows"])
    assert {(c["planner"], c["variant"]) for c in summary["curves"]} == {("a", ""), ("a", "slow"), ("b", ""), ("b", "slow")}
    assert summary["level"] == 0.86 and summary["deadline_ms"] == 150.0


def test_variant_filter_keeps_only_the_named_variants(tmp_path, capsys):
    out = results(tmp_path)
    assert main(["plot", str(out), "--json", "--variant", "slow"]) == 0
    assert {(c["planner"], c["variant"]) for c in json.loads(capsys.readouterr().out)["curves"]} == {("a", "slow"), ("b", "slow")}
    assert main(["plot", str(out), "--json", "--variant", "-"]) == 0
    assert {c["variant"] for c in json.loads(capsys.readouterr().out)["curves"]} == {""}
    assert main(["plot", str(out), "--json", "--variant", "fast"]) == 2
    assert "the results have: -, slow" in capsys.readouterr().err


def test_markdown_table_and_archived_results(tmp_path, capsys):
    import gzip

    out = results(tmp_path)
    archived = tmp_path / "r.jsonl.gz"
    archived.write_bytes(gzip.compress(out.read_bytes()))
    assert main(["plot", str(archived), "--markdown"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("| planner | variant | branches |") and len(lines) == 2 + 2 * 2 * 4
    assert main(["plot", str(out), "--markdown"]) == 0
    assert capsys.readouterr().out.strip().splitlines() == lines


def point(planner, branches, survived, p99):
    return [{"planner": planner, "budget": str(branches), "branches": branches, "ms": None, "variant": "",
             "outcome": "goal" if i < survived else "capture", "steps": 5, "decision_ms": [p99 * 0.5] * 98 + [p99] * 2}
            for i in range(10)]


def test_lockstep_bar_is_the_largest_budget_within_the_deadline():
    recs = point("slow", 10, 3, 20.0) + point("slow", 100, 6, 120.0) + point("slow", 1000, 9, 900.0) + point("fast", 10, 5, 1.0)
    rows = summarize(recs)
    bars = {b["label"]: b for b in realtime_bars(report(rows))}
    assert bars["slow"]["branches"] == 100 and bars["slow"]["survival"] == 0.6
    assert bars["fast"]["branches"] == 10
    assert realtime_bars(report(rows, deadline_ms=10.0))[0]["label"] == "fast"  # nothing of 'slow' fits 10 ms


def test_plot_errors_are_messages(tmp_path, capsys):
    empty = tmp_path / "empty.jsonl"
    empty.write_text("")
    assert main(["plot", str(empty), "--out", str(tmp_path / "x.png")]) == 2
    assert main(["plot", str(tmp_path / "missing.jsonl"), "--out", str(tmp_path / "x.png")]) == 2
    out = results(tmp_path)
    assert main(["plot", str(out), "--out", str(tmp_path / "x.nosuchformat")]) == 2
    assert main(["plot", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "no episodes" in err and "cannot read" in err and "nothing to do" in err


def test_by_budget_table_has_a_row_per_variant_in_the_order_given(tmp_path, capsys):
    out = results(tmp_path)
    assert main(["plot", str(out), "--by-budget", "10,1000", "--variant", "slow", "--variant", "-"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0] == "| planner | variant | 10 branches | 1000 branches |"
    assert [line.split(" | ")[1] for line in lines[2:]] == ["slow", "slow", "-", "-"]  # slow first, as asked
    assert all("(n=8)" in line for line in lines[2:])
    assert main(["plot", str(out), "--by-budget", "7"]) == 2
    assert "no points at budget(s) 7; the results have: 1, 10, 100, 1000" in capsys.readouterr().err
