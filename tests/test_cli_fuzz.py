"""The CLI under generated hostile input (issue 13): exit 0 or 2, never a traceback or a hang, and
every exit-2 message names the flag or file its input came from. A bounded example count keeps it
fast; ``HEXPLAN_FUZZ_EXAMPLES=N`` runs more, and docs/scripts/fuzz_cli.py runs (and counts) 10,000."""

from __future__ import annotations

import os
import re

import pytest
from hypothesis import HealthCheck, given, settings

from fuzz_cli_cases import Case, Workspace, cases, hostile_arenas, run_case

EXAMPLES = int(os.environ.get("HEXPLAN_FUZZ_EXAMPLES", "40"))


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    return Workspace(tmp_path_factory.mktemp("fuzz"))


def check(workspace: Workspace, case: Case, salt: int = 0) -> None:
    got = run_case(workspace, case, workspace.root / "cases" / "c", timeout_s=60.0, salt=salt)
    shown = f"{case.argv}\nstatus {got.status}\n{got.err[-2000:]}"
    assert not got.hang, f"no answer within 60 s: {shown}"
    assert not got.traceback, shown
    assert got.status in (0, 2), shown
    assert got.located, f"exit 2 without a position ({case.sources}): {shown}"
    assert got.escaped_to is None, f"wrote {got.escaped_to}: {shown}"
    assert not got.echoed, f"printed a non-arena file's content: {shown}"


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large])
@given(case=cases())
def test_generated_command_lines(workspace, case):
    check(workspace, case)


@pytest.mark.parametrize("argv, source", [
    (["run", "{arena}", "-p", "tlppo", "-q", "--set", "plugins.particle.particles=1000000000"], "--set"),
    (["run", "{arena}", "-p", "tlppo", "-q", "--budget-ms", "inf"], "--budget-ms"),
    (["run", "{arena}", "-p", "tlppo", "-q", "--budget-ms", "1e400"], "--budget-ms"),
    (["run", "{arena}", "-p", "tlppo", "-q", "--seed", "-1"], "--seed"),
    (["run", "{arena}", "-p", "tlppo", "-q", "--log", "/dev/full"], "/dev/full"),
    (["run", "{arena}", "-p", "tlppo", "-q", "--log", "{fifo}"], "{fifo}"),
    (["run", "{arena}", "-p", "tlppo", "-q", "-t", "zenoh", "-o", "connect=[1]"], "--transport-opt"),
    (["run", "{arena}", "-p", "tlppo", "-q", "-t", "zenoh", "-o", "rig=5"], "--transport-opt"),
    (["run", "{arena}", "-p", "tlppo", "-q", "-t", "zenoh", "-o", "start_timeout=.nan"], "--transport-opt"),
    (["run", "{arena}", "-p", "tlppo", "-q", "-t", "zenoh", "-o", "start_timeout=.inf"], "--transport-opt"),
    (["run", "{arena}", "-p", "tlppo", "-q", "--set", "plugins.zenoh.start_timeout=.nan", "-t", "zenoh"], "--set"),
    (["sweep", "{arena}", "-p", "tlppo", "--budgets", "1e400ms", "--out", "{dir}/o.jsonl"], "--budgets"),
    (["sweep", "{arena}", "-p", "tlppo", "--budgets", "150ms", "--seed", "-1", "--out", "{dir}/o.jsonl"], "--seed"),
    (["rig", "{arena}", "--delay", "nan"], "--delay"),
    (["rig", "{arena}", "--tracking-hz", "1e9"], "--tracking-hz"),
    (["rig", "{arena}", "--time-scale", "inf"], "--time-scale"),
    (["rig", "{arena}", "--seed", "-1"], "--seed"),
    (["export", "cellworld", "{arena}", "--out", "{dir}/export", "--name", "../../x"], "--name"),
    (["import", "cellworld", "{cellworld}", "--world", "../../x"], "--world"),
])
def test_the_issues_cases(workspace, argv, source, capsys):
    got = run_case(workspace, Case(argv, [source], "listed"), workspace.root / "cases" / "c")
    assert got.status == 2 and not got.traceback and got.located, (argv, got.status, got.err)
    assert got.escaped_to is None


def test_unknown_transport_options_are_errors_with_suggestions(workspace):
    got = run_case(workspace, Case(["run", "{arena}", "-p", "tlppo", "-q", "-t", "zenoh", "-o", "start_timout=3"],
                                   ["--transport-opt"], "listed"), workspace.root / "cases" / "c")
    assert got.status == 2 and "did you mean 'start_timeout'?" in got.err, got.err
    got = run_case(workspace, Case(["run", "{arena}", "-p", "shortest-path", "-q", "-o", "x=1"], ["--transport-opt"], "listed"),
                   workspace.root / "cases" / "c")
    assert got.status == 2 and "x: not a sim option; it takes: (none)" in got.err, got.err


def test_a_malformed_cellworld_folder_is_a_located_error(workspace):
    for rel, text, expect in [("world_implementation/hexagonal.mice", "[1,", "hexagonal.mice:1:4: not JSON"),
                              ("world_implementation/hexagonal.mice", '{"cell_locations": [{"x": 0, "y": 0}, 1, 2, 3, {"x": 0, "y": 0}]}',
                               "expected a spacing"),
                              ("cell_group/hexagonal.w.occlusions", '[1, "a"]', 'hexagonal.w.occlusions: [1]: expected a cell id')]:
        got = run_case(workspace, Case(["import", "cellworld", "{cellworld}", "--world", "w"], [rel], "import", {f"cellworld/{rel}": text}),
                       workspace.root / "cases" / "c")
        assert got.status == 2 and expect in got.err and "nan" not in got.out, got.err
    got = run_case(workspace, Case(["import", "cellworld", "{cellworld}", "--world", "w"], ["hexagonal.mice"], "import",
                                   links={"world_implementation/hexagonal.mice": "/dev/zero"}), workspace.root / "cases" / "c")
    assert got.status == 2 and "not a regular file" in got.err, got.err


def test_a_log_that_fails_mid_run_keeps_what_was_written(workspace, monkeypatch):
    import json

    import hexplan.agent

    class FillsUp:
        """The log file of a disk that fills up once episode 0 is written."""

        def __init__(self, inner):
            self.inner, self.name, self.lines = inner, inner.name, 0

        def write(self, text):
            record = json.loads(text)
            if record.get("type") != "run" and record.get("episode") != 0:
                raise OSError(28, "No space left on device")
            self.lines += 1
            return self.inner.write(text)

        def flush(self):
            self.inner.flush()

        def close(self):
            self.inner.close()

    opened = []
    real = hexplan.agent.open_for_writing
    monkeypatch.setattr(hexplan.agent, "open_for_writing", lambda path: opened.append(FillsUp(real(path))) or opened[-1])
    case_dir = workspace.root / "cases" / "c"
    got = run_case(workspace, Case(["run", "{arena}", "-p", "shortest-path", "-q", "-n", "3", "--log", "{dir}/log.jsonl"],
                                   ["{dir}/log.jsonl"], "listed"), case_dir)
    assert got.status == 2 and "cannot write the log: No space left on device" in got.err and not got.traceback, got.err
    lines = (case_dir / "log.jsonl").read_text().splitlines()
    assert len(lines) == opened[0].lines and len(lines) > 2  # the header and every record of episode 0, flushed
    assert [json.loads(line)["type"] for line in lines][-1] == "end"
    assert re.search(r"survival .*\([01]/1\)", got.out), got.out  # the finished episode's summary is still printed


def test_render_refuses_hostile_logs(workspace):
    for salt in range(0, 13 * len(workspace.log_lines), len(workspace.log_lines) - 1):
        check(workspace, Case(["render", "{dir}/log.jsonl", "--out", "{dir}/x.png"], ["{dir}/log.jsonl"], "render",
                              {"log.jsonl": "{log}"}), salt)


#: Hostile arena files per run of the suite (issue 26): ``HEXPLAN_FUZZ_ARENAS=N`` runs more.
ARENA_EXAMPLES = int(os.environ.get("HEXPLAN_FUZZ_ARENAS", "100"))


@settings(max_examples=ARENA_EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large])
@given(case=hostile_arenas())
def test_generated_hostile_arena_files(workspace, case):
    """extends loops and non-arena targets, set chains, PyYAML's failing constructors, deep nesting, many
    values, costly obstacles: each exits 0 or 2 with a position, echoes nothing it should not, and is
    answered within the load budget's time."""
    got = run_case(workspace, case, workspace.root / "cases" / "c", timeout_s=60.0)
    shown = f"{case.kind}: {case.files.get('mutant.yaml', '')[:300]!r}\nstatus {got.status}\n{got.err[-1500:]}"
    assert not got.hang and not got.traceback and got.status in (0, 2), shown
    assert got.located and not got.echoed and got.escaped_to is None, shown
