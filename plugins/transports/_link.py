"""Zenoh sessions for the agent and the rig: explicit endpoints, loopback only unless told otherwise.

Defaults are the safe ones: multicast scouting and gossip off (nothing is discovered or announced),
endpoints given explicitly, and a non-loopback endpoint refused unless ``allow_remote`` is set or a
Zenoh configuration file is given (that is where TLS and user/password authentication live; see
docs/rig.md).
"""

from __future__ import annotations

import ipaddress
import json
from pathlib import Path

from hexplan.errors import ConfigError, HexplanError, Issue

PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream")
MODES = ("peer", "client")


def parse_endpoint(endpoint: str, what: str = "--connect") -> tuple[str, str, int | None]:
    """``proto/host:port`` (Zenoh's locator syntax) -> (proto, host, port); ConfigError if malformed."""
    proto, sep, address = endpoint.partition("/")
    bad = lambda msg: ConfigError([Issue(what, 0, 0, endpoint, msg)])  # noqa: E731
    if not sep or proto not in PROTOCOLS:
        raise bad(f"expected an endpoint like tcp/127.0.0.1:7447 (protocols: {', '.join(PROTOCOLS)})")
    if proto == "unixsock-stream":
        return proto, address, None
    address = address.split("#", 1)[0].split("?", 1)[0]
    host, colon, port_text = address.rpartition(":")
    if not colon or not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise bad("expected host:port with a port number 0-65535")
    host = host.strip("[]")
    if not host:
        raise bad("missing host")
    return proto, host, int(port_text)


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_endpoint(endpoint: str, allow_remote: bool, what: str) -> None:
    proto, host, _ = parse_endpoint(endpoint, what)
    if proto != "unixsock-stream" and not allow_remote and not is_loopback(host):
        raise ConfigError([Issue(what, 0, 0, endpoint, "not a loopback address: pass --allow-remote (and see docs/rig.md on TLS and authentication) to use a network")])


def session_config(mode: str, *, listen: list[str] = (), connect: list[str] = (), config_file: str | None = None,
                   allow_remote: bool = False):
    """A ``zenoh.Config``: from ``config_file`` if given (its endpoints win when it sets them), else defaults.

    Multicast scouting and gossip are turned off unless the configuration file turns them on.
    """
    import zenoh

    if mode not in MODES:
        raise ConfigError([Issue("--mode", 0, 0, mode, f"expected one of {', '.join(MODES)}")])
    remote_ok = allow_remote or config_file is not None
    for e in listen:
        check_endpoint(e, remote_ok, "--listen")
    for e in connect:
        check_endpoint(e, remote_ok, "--connect")
    if config_file is not None:
        path = Path(config_file)
        if not path.is_file():
            raise ConfigError([Issue(str(path), 0, 0, "", "Zenoh configuration file not found")])
        try:
            config = zenoh.Config.from_file(str(path))
        except Exception as exc:  # zenoh reports its own parse errors
            raise ConfigError([Issue(str(path), 0, 0, "", f"not a valid Zenoh configuration: {exc}")]) from None
    else:
        config = zenoh.Config()
        config.insert_json5("scouting/multicast/enabled", "false")
        config.insert_json5("scouting/gossip/enabled", "false")
    config.insert_json5("mode", json.dumps(mode))
    if listen or config_file is None:
        config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect or config_file is None:
        config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return config


def open_session(config, endpoint: str):
    """``zenoh.open(config)``; a failure (port taken, bad certificate...) becomes a :class:`HexplanError`."""
    import zenoh

    try:
        return zenoh.open(config)
    except Exception as exc:
        raise HexplanError(f"cannot open a Zenoh session on {endpoint}: {exc}") from None
