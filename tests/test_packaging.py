"""A non-editable install (``pip install .``) carries what the commands need: the shipped arenas."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """hexplan installed from this checkout into a folder of its own, as a wheel would be."""
    site = tmp_path_factory.mktemp("site")
    done = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation", "--target", str(site), str(ROOT)],
        capture_output=True, text=True, timeout=600,
    )
    assert done.returncode == 0, done.stderr
    return site


def run_installed(site: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(site)}
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, env=env, cwd=cwd, timeout=300)


def test_the_installed_package_ships_the_arenas(installed, tmp_path):
    shown = run_installed(installed, "-c", "import hexplan, hexplan.shipped as s; print(hexplan.__file__); "
                          "print(s.shipped_arena('cluttered')); print(','.join(s.arena_names()))", cwd=tmp_path)
    assert shown.returncode == 0, shown.stderr
    module, cluttered, names = shown.stdout.splitlines()
    assert Path(module).is_relative_to(installed), "the test must exercise the installed copy, not the checkout"
    assert Path(cluttered).is_relative_to(installed)
    assert set(names.split(",")) == {p.stem for p in (ROOT / "arenas").glob("*.yaml")}
    valid = run_installed(installed, "-m", "hexplan", "validate", cluttered, cwd=tmp_path)
    assert valid.returncode == 0, valid.stderr


def test_bench_transport_finds_its_default_arena_when_installed(installed, tmp_path):
    done = run_installed(installed, "-m", "hexplan", "bench", "transport", "--only", "overhead", "--decisions", "3", "--json",
                         cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert Path(report["arena"]).is_relative_to(installed)
    assert report["overhead"]["decisions"] == 3


def test_the_installed_package_ships_the_viewer_page(installed, tmp_path):
    log = tmp_path / "run.jsonl"
    log.write_text(json.dumps({"type": "run", "version": 1, "arena": {"name": "a", "radius": 2, "spacing": 1.0, "start": 0, "goal": 18}})
                   + "\n" + json.dumps({"type": "step", "episode": 0, "step": 0, "prey": 0, "predator": 5, "seen": -1, "decision": 1}) + "\n")
    out = tmp_path / "replay.html"
    done = run_installed(installed, "-m", "hexplan", "view", str(log), "--out", str(out), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    html = out.read_text()
    assert "new EventSource" in html and ".cell.obstacle" in html and '"episodes":[{"index":0' in html  # script, style, data
