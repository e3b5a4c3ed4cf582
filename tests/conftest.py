"""Suite-wide rule: a test file whose every test is skipped (or that is skipped at collection) fails the run.

A skip shows its reason with ``-ra``, but a whole file skipped hides every test in it behind one line
(a missing dev dependency did that to 36 tests once). Such a run fails, naming the files and reasons.
``HEXPLAN_ALLOW_SKIPPED_FILES=1`` allows it, for a machine without the lab's reference data.
"""

from __future__ import annotations

import os

import pytest


def pytest_configure(config: pytest.Config) -> None:
    # A suite started in the background by a shell (``cmd &``, nohup) inherits SIGINT ignored, and the
    # Ctrl-C tests (tests/test_ctrl_c.py, test_executors.py) then test nothing a terminal would send:
    # give the process Python's own handler, as it has in the foreground.
    import signal

    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


_outcomes: dict[str, dict[str, str]] = {}  # file -> test id -> "skipped" / "ran"
_reasons: dict[str, str] = {}
_skipped_modules: dict[str, str] = {}


def _reason(report: pytest.TestReport | pytest.CollectReport) -> str:
    longrepr = report.longrepr
    return str(longrepr[2] if isinstance(longrepr, tuple) and len(longrepr) == 3 else longrepr)


def pytest_collectreport(report: pytest.CollectReport) -> None:
    if report.skipped and report.nodeid.endswith(".py"):
        _skipped_modules[report.nodeid] = _reason(report)


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    file = report.nodeid.split("::", 1)[0]
    tests = _outcomes.setdefault(file, {})
    if report.skipped:
        tests[report.nodeid] = "skipped"
        _reasons.setdefault(file, _reason(report))
    elif report.when == "call":
        tests.setdefault(report.nodeid, "ran")


def hidden_files() -> dict[str, str]:
    """Files none of whose tests ran, with the first skip reason."""
    hidden = dict(_skipped_modules)
    for file, tests in _outcomes.items():
        if tests and all(v == "skipped" for v in tests.values()):
            hidden[file] = _reasons.get(file, "")
    return hidden


def pytest_terminal_summary(terminalreporter, exitstatus, config) -> None:
    hidden = hidden_files()
    if not hidden:
        return
    allowed = os.environ.get("HEXPLAN_ALLOW_SKIPPED_FILES") == "1"
    terminalreporter.section("test files skipped as a whole" + (" (allowed by HEXPLAN_ALLOW_SKIPPED_FILES)" if allowed else ""),
                             red=not allowed, yellow=allowed)
    for file, reason in sorted(hidden.items()):
        terminalreporter.line(f"{file}: every test skipped: {reason}")
    if not allowed:
        terminalreporter.line("a whole file skipped hides its tests: the run fails (HEXPLAN_ALLOW_SKIPPED_FILES=1 to allow)")


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if hidden_files() and os.environ.get("HEXPLAN_ALLOW_SKIPPED_FILES") != "1" and exitstatus == pytest.ExitCode.OK:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
