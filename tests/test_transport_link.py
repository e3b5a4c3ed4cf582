"""Zenoh session settings: loopback only and no scouting by default; docs/rig.md's example configs load."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from hexplan.errors import ConfigError
from hexplan_plugins.transports._link import is_loopback, parse_endpoint, session_config

DOCS = Path(__file__).resolve().parents[1] / "docs" / "rig.md"


def test_defaults_are_loopback_and_no_discovery():
    config = session_config("client", connect=["tcp/127.0.0.1:7447"])
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False
    assert json.loads(config.get_json("scouting/gossip/enabled")) is False
    assert json.loads(config.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(config.get_json("listen/endpoints")) == []


@pytest.mark.parametrize("endpoint", ["tcp/10.1.2.3:7447", "tcp/0.0.0.0:7447", "tls/rig.example.org:7447"])
def test_remote_endpoints_need_consent(endpoint):
    with pytest.raises(ConfigError, match="loopback"):
        session_config("peer", listen=[endpoint])
    session_config("peer", listen=[endpoint], allow_remote=True)


@pytest.mark.parametrize("endpoint", ["127.0.0.1:7447", "tcp/127.0.0.1", "tcp/127.0.0.1:99999", "carrier-pigeon/x:1", "tcp/:7447"])
def test_malformed_endpoints_are_config_errors(endpoint):
    with pytest.raises(ConfigError):
        parse_endpoint(endpoint)


def test_loopback_addresses():
    assert all(is_loopback(h) for h in ("127.0.0.1", "127.3.2.1", "::1", "localhost"))
    assert not any(is_loopback(h) for h in ("10.0.0.1", "0.0.0.0", "example.org", "::"))


def test_the_documented_configuration_files_load(tmp_path):
    blocks = re.findall(r"```json5\n(.*?)```", DOCS.read_text(), re.S)
    assert len(blocks) == 2
    for i, text in enumerate(blocks):
        path = tmp_path / f"config{i}.json5"
        path.write_text(text)
        config = session_config("peer" if i == 0 else "client", config_file=str(path))
        auth = json.loads(config.get_json("transport/auth/usrpwd"))
        assert auth["user"] in ("rig", "agent")
        tls = json.loads(config.get_json("transport/link/tls"))
        assert tls["root_ca_certificate"] == "/etc/hexplan/ca.pem"
    # the file's own endpoints stay unless the command line gives some
    agent = session_config("client", config_file=str(tmp_path / "config1.json5"))
    assert json.loads(agent.get_json("connect/endpoints")) == ["tls/rig.lab.example:7447"]


def test_a_missing_configuration_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        session_config("client", config_file=str(tmp_path / "nope.json5"))


def test_the_configuration_file_wins_over_the_defaults(tmp_path, monkeypatch):
    from hexplan.arena import load_arena
    from hexplan.assemble import make_problem
    from hexplan_plugins.transports._rig import RigEmulator

    monkeypatch.setenv("HEXPLAN_RIG_KEYS", str(tmp_path / "keys"))
    cfg = tmp_path / "rig.json5"
    cfg.write_text('{ mode: "peer", listen: { endpoints: ["tls/127.0.0.1:7447"] } }')  # and no scouting section
    arena = tmp_path / "a.yaml"
    arena.write_text("name: small\nlayout: {radius: 4}\n")
    problem = make_problem(load_arena(arena))
    rig = RigEmulator(problem, None, config_file=str(cfg), say=lambda line: None)
    assert json.loads(rig.config.get_json("listen/endpoints")) == ["tls/127.0.0.1:7447"]  # not the tcp default
    assert rig.listen == "tls/127.0.0.1:7447"
    assert json.loads(rig.config.get_json("scouting/multicast/enabled")) is False  # no section: no multicast
    assert json.loads(rig.config.get_json("scouting/gossip/enabled")) is False
    assert rig.key_file is None  # authentication is the file's
    # a file that does turn multicast on keeps it
    cfg.write_text('{ mode: "peer", scouting: { multicast: { enabled: true } } }')
    assert json.loads(session_config("peer", config_file=str(cfg)).get_json("scouting/multicast/enabled")) is True
    # without a file: loopback, no multicast, and user/password against the rig's key file
    default = RigEmulator(problem, say=lambda line: None)
    assert json.loads(default.config.get_json("listen/endpoints")) == ["tcp/127.0.0.1:7447"]
    assert json.loads(default.config.get_json("scouting/multicast/enabled")) is False
    usrpwd = json.loads(default.config.get_json("transport/auth/usrpwd"))
    assert usrpwd["dictionary_file"] == str(tmp_path / "keys" / "rig.key") and usrpwd["user"] == "agent"
    assert (tmp_path / "keys" / "rig.key").stat().st_mode & 0o077 == 0


def test_rig_command_needs_no_listen_with_a_configuration_file(tmp_path, capsys):
    from hexplan.cli import main

    arena = tmp_path / "a.yaml"
    arena.write_text("name: small\nlayout: {radius: 4}\n")
    assert main(["rig", str(arena), "--zenoh-config", str(tmp_path / "missing.json5")]) == 2
    assert "not found" in capsys.readouterr().err
