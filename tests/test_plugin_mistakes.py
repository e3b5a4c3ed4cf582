"""A plugin's mistakes are caught where it hands something to the core, and named after it and its package."""

from __future__ import annotations

from pathlib import Path

import pytest

from hexplan import Budget
from hexplan.errors import PluginError
from hexplan.plugins import ComponentConflict, load_registry


def install(site: Path, dist: str, entry: str, module: str, source: str) -> None:
    """A distribution with one ``hexplan`` entry point, laid out as pip would install it."""
    (site / f"{module}.py").write_text(source)
    info = site / f"{dist.replace('-', '_')}-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(f"[hexplan]\n{entry} = {module}\n")


PLANNER = '''
from dataclasses import dataclass
from hexplan import Decision, hookimpl

class Planner:
    def __init__(self, problem, params):
        pass
    def reset(self, rng):
        pass
    def decide(self, observation, belief, budget, rng):
        return {decide}

@hookimpl
def register_planners(register):
    register("{name}", Planner{params})
'''


def test_params_that_are_not_a_dataclass_are_refused_at_registration(tmp_path, monkeypatch):
    install(tmp_path, "hexplan-dicty", "dicty", "dicty_plugin", PLANNER.format(decide="Decision(cell=observation.prey)",
                                                                             name="dicty", params=", params=dict"))
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = load_registry()
    (info,) = [p for p in reg.plugins if p.name == "dicty"]
    assert info.distribution == "hexplan-dicty"
    assert "register_planners: register('dicty', ...): params must be a dataclass" in info.error
    assert "dicty" not in reg.names("planner")


def test_a_decide_returning_an_int_names_the_plugin_and_its_package(tmp_path, monkeypatch):
    from hexplan.agent import Session
    from hexplan.plugins import reset_registry
    from hexplan.testing import make_problem

    install(tmp_path, "hexplan-inty", "inty", "inty_plugin", PLANNER.format(decide="observation.prey", name="inty", params=""))
    monkeypatch.syspath_prepend(str(tmp_path))
    reset_registry()
    try:
        with pytest.raises(PluginError) as err:
            with Session(make_problem({"name": "open", "layout": {"radius": 4}}).arena, "inty", Budget(branches=5)) as session:
                session.play(0, range(1))
    finally:
        reset_registry()
    message = str(err.value)
    assert "planner 'inty' of plugin 'inty' (package hexplan-inty 1.0)" in message
    assert "decide() returned int" in message and "not a hexplan.Decision" in message


def test_two_plugins_with_one_planner_name_is_an_error_naming_both_packages(tmp_path, monkeypatch):
    install(tmp_path, "tlppo-clone", "tlppo-clone", "clone_plugin",
            PLANNER.format(decide="Decision(cell=observation.prey)", name="tlppo", params=""))
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = load_registry()
    with pytest.raises(ComponentConflict) as err:
        reg.get("planner", "tlppo")
    message = str(err.value)
    assert "plugin 'tlppo' (package hexplan 0.1.0)" in message and "plugin 'tlppo-clone' (package tlppo-clone 1.0)" in message
    assert err.value.exit_code == 2 and "--disable-plugins tlppo-clone" in message
    # the documented override: not loading one of them
    monkeypatch.setenv("HEXPLAN_DISABLE_PLUGINS", "tlppo-clone")
    assert load_registry().get("planner", "tlppo").plugin == "tlppo"
    monkeypatch.setenv("HEXPLAN_DISABLE_PLUGINS", "tlppo")
    assert load_registry().get("planner", "tlppo").plugin == "tlppo-clone"
