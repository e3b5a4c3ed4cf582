"""``hexplan bench overhead``: the kernels' CPU time, and two versions compared in alternating processes."""

from __future__ import annotations

import json
from pathlib import Path


def test_baseline_times_both_trees_in_fresh_processes(tmp_path, capsys):
    import hexplan
    from hexplan.cli import main

    arena = tmp_path / "small.yaml"
    arena.write_text("name: small\nlayout: {radius: 4}\nobstacles: [20, 21, 30]\n")
    source = Path(hexplan.__file__).resolve().parents[1]  # this tree as its own baseline: the plumbing, not a speed
    code = main(["bench", "overhead", "-p", "tlppo", "-b", "5", "--decisions", "3", "--arena", str(arena),
                 "--baseline", str(source), "--rounds", "2", "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["version"] for r in out["versions"]] == ["this", "baseline"]
    for r in out["versions"]:
        assert r["tree"] == str(source) and r["decisions"] >= 3 and r["rounds"] == 2  # whole episodes
        assert len(r["kernels_cpu_rounds_us"]) == 2 and all(x > 0 for x in r["kernels_cpu_rounds_us"])
        assert 0 < r["kernels_cpu_us"] and r["kernels_us"] <= r["decide_us"]
    assert len(out["load_average"]) == 3


def test_baseline_that_is_no_source_tree_is_an_input_error(tmp_path):
    from hexplan.cli import main

    assert main(["bench", "overhead", "--baseline", str(tmp_path)]) == 2
