"""Tuning and confirmation seeds kept apart: ``sweep --confirm`` plays a disjoint seed stream, recorded in its file."""

from __future__ import annotations

import json

from test_sweep_support import write_arena

from hexplan.cli import main
from hexplan.components import Budget
from hexplan.sweep import CONFIRM_STREAM, SweepSpec, Variant, episode_seed, plan


def test_confirmation_episodes_share_no_seed_with_tuning_episodes(tmp_path):
    arena = write_arena(tmp_path)
    variants = (Variant("a"), Variant("b", (("predator.speed", "0.9"),)))
    tuning = plan(SweepSpec(str(arena), ("shortest-path",), (Budget(1), Budget(10)), 300, seed=2026, variants=variants))
    confirm = plan(SweepSpec(str(arena), ("shortest-path",), (Budget(1), Budget(10)), 300, seed=2026, variants=variants, confirm=True))
    assert [t.index for t in tuning] == [t.index for t in confirm]  # the same units...
    assert not {t.seed for t in tuning} & {t.seed for t in confirm}  # ...from other point seeds
    tuned = {episode_seed(2026, "shortest-path", "1", v, i) for v in ("a", "b", "") for i in range(300)}
    confirmed = {episode_seed(2026, "shortest-path", "1", v, i, CONFIRM_STREAM) for v in ("a", "b", "") for i in range(300)}
    assert len(confirmed) == 900 and not tuned & confirmed
    # paired variants stay paired within the confirmation stream
    common = plan(SweepSpec(str(arena), ("shortest-path",), (Budget(1),), 2, seed=2026, variants=variants, common_seeds=True, confirm=True))
    assert common[0].seed == common[2].seed and common[0].seed not in {t.seed for t in tuning}


def test_sweep_confirm_is_recorded_and_kept_apart(tmp_path, capsys):
    arena = write_arena(tmp_path)
    tune, check = tmp_path / "tune.jsonl", tmp_path / "confirm.jsonl"
    args = ["sweep", str(arena), "-p", "shortest-path", "-b", "1", "-n", "4", "--workers", "0", "-q", "--seed", "7"]
    assert main(args + ["--out", str(tune)]) == 0
    assert main(args + ["--out", str(check), "--confirm"]) == 0
    assert "confirmation episodes" in capsys.readouterr().err
    lines = [json.loads(line) for line in check.read_text().splitlines()]
    assert lines[0]["record"] == "sweep" and lines[0]["seeds"] == CONFIRM_STREAM
    episodes = [r for r in lines if r["record"] == "episode"]
    assert len(episodes) == 4 and {r["seeds"] for r in episodes} == {CONFIRM_STREAM}
    tuned = [json.loads(line) for line in tune.read_text().splitlines()]
    assert "seeds" not in tuned[0] and not {r["seed"] for r in episodes} & {r.get("seed") for r in tuned}
    # a confirmation file does not take tuning episodes, nor the reverse
    assert main(args + ["--out", str(check)]) == 2
    assert "confirmation episodes go to a results file of their own" in capsys.readouterr().err
    assert main(args + ["--out", str(tune), "--confirm"]) == 2
    capsys.readouterr()
    # nor does a summary merge the two into one point
    assert main(["plot", str(tune), str(check), "--markdown"]) == 2
    assert "mix tuning and confirmation" in capsys.readouterr().err
    assert main(["plot", str(check), "--markdown"]) == 0
