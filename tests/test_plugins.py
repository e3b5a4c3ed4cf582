"""The plugin core: entry-point discovery, isolation of broken plugins, restriction, unknown names."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from hexplan.errors import UnknownComponent
from hexplan.plugins import load_registry

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "examples" / "hexplan-greedy"


def hexplan(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    full_env = {**os.environ, **(env or {})}
    return subprocess.run([sys.executable, "-m", "hexplan", *args], capture_output=True, text=True, env=full_env, timeout=300)


def make_broken_plugin(site: Path) -> None:
    """A distribution whose entry point raises at import, laid out as pip would install it."""
    (site / "broken_hexplan_plugin.py").write_text("raise RuntimeError('this plugin is broken on purpose')\n")
    dist = site / "broken_hexplan_plugin-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-hexplan-plugin\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[hexplan]\nbroken = broken_hexplan_plugin\n")


def test_builtins_are_entry_points_of_the_hexplan_distribution():
    reg = load_registry()
    reactive = next(p for p in reg.plugins if p.name == "reactive")
    assert reactive.distribution == "hexplan" and reactive.error is None
    assert ("predator", "reactive") in reactive.components
    assert reg.get("predator", "reactive").plugin == "reactive"


def test_unknown_component_lists_the_available_ones():
    reg = load_registry()
    with pytest.raises(UnknownComponent) as err:
        reg.get("predator", "reactiv")
    assert "did you mean 'reactive'" in str(err.value)
    assert "available: " in str(err.value) and "reactive" in err.value.available


def test_environment_restricts_and_disables(monkeypatch):
    monkeypatch.setenv("HEXPLAN_LOAD_PLUGINS", "reactive")
    assert [p.name for p in load_registry().plugins] == ["reactive"]
    monkeypatch.setenv("HEXPLAN_LOAD_PLUGINS", "")
    assert load_registry().plugins == []
    monkeypatch.delenv("HEXPLAN_LOAD_PLUGINS")
    monkeypatch.setenv("HEXPLAN_DISABLE_PLUGINS", "reactive")
    reg = load_registry()
    assert "reactive" not in [p.name for p in reg.plugins] and reg.names("predator") == []


def test_third_party_package_installed_from_a_folder_adds_a_planner(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(EXAMPLE, src, ignore=shutil.ignore_patterns("*.egg-info", "build", "__pycache__"))
    site = tmp_path / "site"
    done = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation", "--target", str(site), str(src)],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, done.stderr
    env = {"PYTHONPATH": str(site)}
    listed = hexplan("plugins", "--json", env=env)
    assert listed.returncode == 0, listed.stderr
    data = json.loads(listed.stdout)
    greedy = next(p for p in data["plugins"] if p["name"] == "greedy")
    assert greedy["distribution"] == "hexplan-greedy" and greedy["version"] == "0.2.0"
    assert {"kind": "planner", "name": "greedy"} in greedy["components"]
    assert "greedy" in data["components"]["planner"]
    # the plugin's planner plays through the same door as the built-ins
    arena = tmp_path / "open.yaml"
    arena.write_text("name: open\n")
    played = hexplan("run", str(arena), "--planner", "greedy", "--episodes", "2", "--seed", "1", "--json", env=env)
    assert played.returncode == 0, played.stderr
    assert json.loads(played.stdout)["episodes"] == 2


def test_a_broken_plugin_is_reported_and_the_rest_still_work(tmp_path):
    make_broken_plugin(tmp_path)
    env = {"PYTHONPATH": str(tmp_path)}
    listed = hexplan("plugins", "--json", env=env)
    assert listed.returncode == 0, listed.stderr
    data = json.loads(listed.stdout)
    broken = next(p for p in data["plugins"] if p["name"] == "broken")
    assert broken["distribution"] == "broken-hexplan-plugin"
    assert "RuntimeError: this plugin is broken on purpose" in broken["error"]
    assert "reactive" in data["components"]["predator"]
    table = hexplan("plugins", env=env)
    assert table.returncode == 0
    assert "broken" in table.stderr and "broken-hexplan-plugin" in table.stderr and "Traceback" not in table.stderr
    # other commands are unaffected
    assert hexplan("--help", env=env).returncode == 0


def test_every_command_reports_a_failed_plugin_once_and_unknown_names_say_why(tmp_path):
    make_broken_plugin(tmp_path)
    env = {"PYTHONPATH": str(tmp_path)}
    arena = tmp_path / "open.yaml"
    arena.write_text("name: open\n")
    line = "warning: plugin 'broken' from broken-hexplan-plugin failed to load: RuntimeError: this plugin is broken on purpose"
    valid = hexplan("validate", str(arena), env=env)
    assert valid.returncode == 0 and [x for x in valid.stderr.splitlines() if x.startswith("warning:")][0].startswith(line)
    assert valid.stderr.count("failed to load") == 1
    played = hexplan("run", str(arena), "-p", "broken", "-n", "1", "-q", env=env)
    assert played.returncode == 2 and "Traceback" not in played.stderr
    assert "unknown planner 'broken'" in played.stderr and "plugin 'broken' from broken-hexplan-plugin failed to load" in played.stderr


def test_an_unknown_name_says_which_plugins_were_left_out(tmp_path):
    arena = tmp_path / "open.yaml"
    arena.write_text("name: open\n")
    done = hexplan("--plugins", "tlppo,reactive,sim,particle", "run", str(arena), "-p", "shortest-path", "-n", "1", "-q")
    assert done.returncode == 2
    assert "unknown planner 'shortest-path'" in done.stderr
    assert "plugin 'shortest-path' is installed but not loaded (--plugins/--disable-plugins" in done.stderr
