"""The four example plugin packages (docs/examples/): installed from their folders as a user would, listed,
their own tests (written with hexplan.testing) run, and all four played together in one ``hexplan run``."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {"hexplan-greedy": ("greedy", "planner"), "hexplan-wanderer": ("wanderer", "predator"),
            "hexplan-hidden": ("hidden", "filter"), "hexplan-deadline": ("sim-deadline", "transport")}


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("examples")
    sources = []
    for name in EXAMPLES:
        src = tmp / "src" / name
        shutil.copytree(ROOT / "docs" / "examples" / name, src, ignore=shutil.ignore_patterns("*.egg-info", "build", "__pycache__"))
        sources.append(str(src))
    target = tmp / "site"
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                           "--target", str(target), *sources], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return target


def run(site: Path, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(site)}
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env, cwd=cwd, timeout=600)


def test_every_example_is_listed_with_its_component(site):
    done = run(site, "-m", "hexplan", "plugins", "--json")
    assert done.returncode == 0, done.stderr
    data = json.loads(done.stdout)
    for dist, (name, kind) in EXAMPLES.items():
        plugin = next(p for p in data["plugins"] if p["name"] == name)
        assert plugin["distribution"] == dist and plugin["error"] is None
        assert {"kind": kind, "name": name} in plugin["components"]


def test_the_examples_own_tests_pass(site, tmp_path):
    folders = [str(ROOT / "docs" / "examples" / name / "tests") for name in EXAMPLES]
    done = run(site, "-m", "pytest", "-q", "-p", "no:cacheprovider", "--rootdir", str(tmp_path), *folders, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "passed" in done.stdout and "skipped" not in done.stdout and "failed" not in done.stdout


def test_all_four_play_together_and_an_ignored_rule_is_reported(site, tmp_path):
    arena = tmp_path / "a.yaml"
    arena.write_text("name: a\nlayout: {radius: 5}\nobstacles: [20, 21, 30, 31, 32, 45, 46]\npredator: {plugin: wanderer}\n")
    done = run(site, "-m", "hexplan", "run", str(arena), "-p", "greedy", "--filter", "hidden", "-t", "sim-deadline",
               "-n", "3", "-q", "--json", "--set", "predator.randomness=0.3")
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["episodes"] == 3 and report["transport"] == "sim-deadline" and report["filter"] == "hidden"
    warnings = [line for line in done.stderr.splitlines() if line.startswith("warning:")]
    assert warnings == ["warning: the predator plugin 'wanderer' ignores predator.randomness=0.3: it honours speed only"]
    honoured = run(site, "-m", "hexplan", "run", str(arena), "-p", "greedy", "-n", "1", "-q", "--set", "predator.speed=2")
    assert honoured.returncode == 0 and "warning" not in honoured.stderr, honoured.stderr
