"""Every published number stamped and checked: game digests, the registry, ``hexplan reproduce``.

The repository's own registry is checked here (so CI runs ``hexplan reproduce --check``); the other
tests build a small registry of their own on ``arenas/open.yaml`` (no reference data needed).
"""

from __future__ import annotations

import dataclasses
import shutil
import textwrap
from pathlib import Path

import pytest

from hexplan import reproduce
from hexplan.arena.presets import PRESETS
from hexplan.cli.app import main

ROOT = Path(__file__).resolve().parents[1]
ARENA = ROOT / "arenas" / "open.yaml"


def digest(command: str, cwd: Path = ROOT) -> str:
    return reproduce.command_digest(command, cwd, reproduce.golden_digests(ROOT))


SWEEP = "hexplan sweep arenas/open.yaml -o a.jsonl -p shortest-path -b 1 -n 3 --seed 5 --variant lab:rules=cellworld-2022 --variant paper"


def test_cosmetic_changes_leave_the_digest_alone(tmp_path):
    renamed = tmp_path / "arenas" / "open.yaml"
    renamed.parent.mkdir()
    renamed.write_text(ARENA.read_text().replace("name: open", "name: another-name").replace("description: Open", "description: Wide open"))
    base = digest(SWEEP)
    assert digest(SWEEP.replace("-o a.jsonl", "-o elsewhere/b.jsonl") + " -x dask -w 2 --chunk-size 7 -q") == base  # where and how it runs
    assert digest(SWEEP, tmp_path) == base  # the arena's name and description
    tlppo = "hexplan run arenas/open.yaml -p tlppo -b 100 -n 2 --seed 1"
    assert digest(tlppo + " --set plugins.tlppo.prior=1") == digest(tlppo)  # a parameter set to its default


def test_what_decides_the_episodes_changes_the_digest():
    base = digest(SWEEP)
    changed = [SWEEP.replace("--seed 5", "--seed 6"), SWEEP.replace("-n 3", "-n 4"), SWEEP.replace("-b 1", "-b 2"),
               SWEEP + " --set predator.speed=0.5", SWEEP + " --common-seeds", SWEEP.replace("--variant paper", "--variant paper2")]
    digests = [digest(c) for c in changed]
    assert base not in digests and len(set(digests)) == len(digests)
    tlppo = "hexplan run arenas/open.yaml -p tlppo -b 100 -n 2 --seed 1"
    assert digest(tlppo + " --set plugins.tlppo.prior=0") != digest(tlppo)
    assert digest(tlppo + " --filter occupancy") != digest(tlppo)


def test_a_component_default_changes_the_digest(monkeypatch):
    from hexplan.plugins import registry

    command = "hexplan run arenas/open.yaml -p tlppo -b 100 -n 2 --seed 1"
    before = digest(command)
    component = registry().get("planner", "tlppo")
    original = component.params_type
    changed = dataclasses.make_dataclass("Changed", [("prior", int, dataclasses.field(default=original().prior + 1))],
                                         bases=(original,), frozen=True)
    object.__setattr__(component, "params_type", changed)  # the registry's entry is frozen
    try:
        assert digest(command) != before
    finally:
        object.__setattr__(component, "params_type", original)
    assert digest(command) == before


def test_a_sweep_stamps_its_run_record_with_the_commands_digest(tmp_path):
    from hexplan.sweep import read_results

    out = tmp_path / "r.jsonl"
    command = f"hexplan sweep {ARENA} -p shortest-path -b 1 -n 2 --seed 3 -w 0 -q -o {out}"
    assert main(command.split()[1:]) == 0
    _, runs, episodes = read_results(out)
    assert len(episodes) == 2
    stamp = runs[-1]["stamp"]
    assert stamp["digest"] == digest(command) and stamp["golden"] is True
    assert stamp["hexplan"] and stamp["seed"] == 3 and stamp["commit"]


# --- a registry of our own -----------------------------------------------------------------------------

DOC = """\
# Results

## The open field

| planner | survival |
|---|---|
| shortest path | (numbers) |

Stamp: game digest `{digest}`.

## Old numbers

History (commit abc1234): 0.5.
"""


def make_repository(tmp_path: Path) -> Path:
    """A folder laid out like the repository: its arena, the golden digests, a doc and a registry."""
    (tmp_path / "arenas").mkdir()
    shutil.copyfile(ARENA, tmp_path / "arenas" / "open.yaml")
    (tmp_path / "tests").mkdir()
    shutil.copyfile(ROOT / reproduce.GOLDEN_FILE, tmp_path / reproduce.GOLDEN_FILE)
    (tmp_path / "docs" / "results").mkdir(parents=True)
    (tmp_path / "docs" / "results.md").write_text(DOC.format(digest="none yet"))
    (tmp_path / reproduce.REGISTRY).write_text(textwrap.dedent("""\
        figures:
          open-field:
            status: current
            digest: null
            doc: docs/results.md
            section: The open field
            commands:
              - hexplan sweep arenas/open.yaml -p shortest-path -b 1 -n 2 --seed 4 --variant paper --variant lab:rules=cellworld-2022 -w 0 -q -o open.jsonl
            results: docs/results/open.jsonl.gz
          old:
            status: history
            commit: abc1234
            doc: docs/results.md
            section: Old numbers
            digestible: false
            commands: ["hexplan run arenas/open.yaml -p tlppo -n 1000"]
        """))
    return tmp_path


def run_check(root: Path, capsys) -> tuple[int, str]:
    capsys.readouterr()
    status = main(["reproduce", "--check", "--registry", str(root / reproduce.REGISTRY)])
    return status, capsys.readouterr().out


def test_rerun_stamps_the_figure_then_check_passes_and_a_changed_rule_default_fails_it(tmp_path, capsys, monkeypatch):
    root = make_repository(tmp_path)
    status, out = run_check(root, capsys)
    assert status == 1 and "UNSTAMPED  open-field" in out and "history    old" in out

    work = tmp_path / "work"
    work.mkdir()
    shutil.copytree(root / "arenas", work / "arenas")
    assert main(["reproduce", "open-field", "--registry", str(root / reproduce.REGISTRY), "--workdir", str(work)]) == 0
    assert (root / "docs/results/open.jsonl.gz").is_file()
    recorded = reproduce.load_registry(root / reproduce.REGISTRY).get("open-field").digest
    assert recorded

    status, out = run_check(root, capsys)
    assert status == 1 and "does not show the figure's digest" in out  # the doc's stamp line is still missing
    (root / "docs" / "results.md").write_text(DOC.format(digest=recorded))
    status, out = run_check(root, capsys)
    assert status == 0, out
    assert "ok         open-field" in out and "0 failing" in out

    # a second rerun resumes: nothing is played again, the digest stays
    assert main(["reproduce", "open-field", "--registry", str(root / reproduce.REGISTRY), "--workdir", str(work)]) == 0
    assert "0 episodes run" in capsys.readouterr().err

    # one rule default changes: the check fails and names the figure and the doc section showing it
    monkeypatch.setitem(PRESETS["paper"]["capture"], "radius", 2.0)
    status, out = run_check(root, capsys)
    assert status == 1
    assert "STALE      open-field: docs/results.md § The open field" in out and f"recorded {recorded}" in out


def test_history_must_be_marked_in_its_section(tmp_path, capsys):
    root = make_repository(tmp_path)
    (root / "docs" / "results.md").write_text(DOC.format(digest="x").replace("History (commit abc1234): 0.5.", "0.5."))
    status, out = run_check(root, capsys)
    assert status == 1 and "PROBLEM    old: docs/results.md § Old numbers: the section does not mark its numbers as history of commit abc1234" in out


def test_a_bad_registry_is_an_input_error_naming_every_problem(tmp_path, capsys):
    path = tmp_path / "registry.yaml"
    path.write_text("figures:\n  a: {doc: x.md, status: maybe, commands: [c]}\n  b: {status: history, doc: y.md, section: s, commands: [c]}\n")
    assert main(["reproduce", "--check", "--registry", str(path)]) == 2
    err = capsys.readouterr().err
    assert "figures.a: 'section' is required" in err and "figures.a: status must be one of" in err
    assert "figures.b: a history figure names the commit" in err


# --- the repository's own registry ---------------------------------------------------------------------

needs_reference = pytest.mark.skipif(reproduce.reference_folder(ROOT) is None,
                                     reason="the lab's reference data (HEXPLAN_REFERENCE or ../shared/reference) makes the 21_05 arena")


@needs_reference
def test_every_documented_figure_is_current_or_marked(capsys):
    status, out = run_check(ROOT, capsys)
    assert status == 0, out


@needs_reference
def test_changing_one_rule_default_names_the_stale_figures_of_the_docs(capsys, monkeypatch):
    monkeypatch.setitem(PRESETS["paper"]["capture"], "radius", 2.0)
    status, out = run_check(ROOT, capsys)
    assert status == 1
    assert "STALE      planners-21_05-survival: docs/planners.md § Survival on the lab's 21_05 world" in out
    assert "STALE      rl-21_05-baselines: docs/rl.md § A training recipe and a measured answer" in out


def test_an_option_the_digest_does_not_know_is_refused_not_ignored(monkeypatch):
    # as if `run` had gained an option that decides episodes (here: --seed, forgotten)
    monkeypatch.setitem(reproduce.KNOWN_PARAMS, "run", reproduce.KNOWN_PARAMS["run"] - {"seed"})
    assert digest("hexplan run arenas/open.yaml -p shortest-path -n 2")  # left at its default: nothing to cover
    with pytest.raises(reproduce.ReproduceError, match="does not cover seed"):
        digest("hexplan run arenas/open.yaml -p shortest-path -n 2 --seed 5")
