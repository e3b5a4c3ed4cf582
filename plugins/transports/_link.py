"""Zenoh sessions for the agent and the rig: authenticated, loopback only and no discovery by default.

Defaults are the safe ones: multicast scouting and gossip off (nothing is discovered or announced),
endpoints given explicitly, a non-loopback endpoint refused unless ``allow_remote`` is set or a
Zenoh configuration file is given, and the session authenticated with Zenoh's user/password scheme
against a per-rig key file only its user can read (:func:`rig_password`). A configuration file
replaces those defaults where it speaks: its endpoints, its scouting, its ``transport/auth`` (that
is where TLS and certificates live; see docs/rig.md). Whatever the file leaves unset of scouting
stays off.
"""

from __future__ import annotations

import ipaddress
import json
import os
import stat
from pathlib import Path

from hexplan.errors import ConfigError, HexplanError, InputError, Issue

PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream")
MODES = ("peer", "client")
KEY_USER = "agent"  # the user name agents log in with; the key file's one line is ``agent:<password>``
MAX_KEY_BYTES = 4096
MAX_CONFIG_BYTES = 1 << 20


def default_key_file(rig: str) -> Path:
    """Where rig ``rig``'s key lives: ``$HEXPLAN_RIG_KEYS/<rig>.key``, else ``~/.config/hexplan/rig-keys/<rig>.key``."""
    env = os.environ.get("HEXPLAN_RIG_KEYS")
    return (Path(env) if env else Path.home() / ".config" / "hexplan" / "rig-keys") / f"{rig}.key"


def rig_password(path: Path, create: bool = False) -> str:
    """The password in key file ``path`` (one line ``agent:<password>``), made first if ``create`` and absent.

    A new file is written with mode 0600 in a folder made 0700. An existing one must be a regular file
    of this user that group and others cannot read: anyone who can read it can drive the rig.
    """
    from hexplan.io import read_regular_file

    path = Path(path)
    if create and not path.exists():
        from hexplan_plugins.transports._protocol import new_token

        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        try:
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except FileExistsError:
            pass  # another rig made it first: use that one
        except OSError as exc:
            raise InputError(f"{path}: cannot create the rig's key file: {exc.strerror or exc}") from None
        else:
            with os.fdopen(fd, "w") as f:
                f.write(f"{KEY_USER}:{new_token()}\n")
    if not path.exists():
        raise InputError(f"{path}: no key file for this rig: start `hexplan rig` on this machine as this user first (it "
                         "makes the key), or copy the rig's key file here with mode 0600 (docs/rig.md)")
    data = read_regular_file(path, MAX_KEY_BYTES, "rig key file")
    if os.name == "posix":
        info = os.stat(path)
        if info.st_uid != os.geteuid():
            raise InputError(f"{path}: the rig key file belongs to user id {info.st_uid}, not to you: refusing to use it")
        if info.st_mode & 0o077:
            raise InputError(f"{path}: the rig key file is readable or writable by others (mode {stat.S_IMODE(info.st_mode):04o}): "
                             f"chmod 600 {path}")
    user, sep, password = data.decode("utf-8", errors="replace").strip().partition(":")
    if user != KEY_USER or not sep or not password or any(c.isspace() or c == ":" for c in password):
        raise InputError(f"{path}: not a rig key file (expected one line {KEY_USER}:<password>)")
    return password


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
                   allow_remote: bool = False, auth: dict[str, str] | None = None):
    """A ``zenoh.Config``: from ``config_file`` if given, else defaults; ``listen``/``connect`` given here win.

    Multicast scouting and gossip are off unless the configuration file turns them on. ``auth`` (Zenoh's
    ``transport/auth/usrpwd`` settings: ``user``, ``password``, ``dictionary_file``) is used only without
    a configuration file: with one, authentication is the file's.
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
        from hexplan.io import read_regular_file

        path = Path(config_file)
        if not path.exists():
            raise ConfigError([Issue(str(path), 0, 0, "", "Zenoh configuration file not found")])
        try:
            text = read_regular_file(path, MAX_CONFIG_BYTES, "Zenoh configuration file").decode("utf-8")
        except UnicodeDecodeError:
            raise ConfigError([Issue(str(path), 0, 0, "", "not UTF-8 text")]) from None
        try:
            config = zenoh.Config.from_json5(text)
        except Exception as exc:  # zenoh reports its own parse errors
            raise ConfigError([Issue(str(path), 0, 0, "", f"not a valid Zenoh configuration: {exc}")]) from None
        for key in ("scouting/multicast/enabled", "scouting/gossip/enabled"):
            if json.loads(config.get_json(key)) is None:  # the file does not say: off, as without a file
                config.insert_json5(key, "false")
    else:
        config = zenoh.Config()
        config.insert_json5("scouting/multicast/enabled", "false")
        config.insert_json5("scouting/gossip/enabled", "false")
        if auth:
            config.insert_json5("transport/auth/usrpwd", json.dumps(auth))
    config.insert_json5("mode", json.dumps(mode))
    if listen or config_file is None:
        config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect or config_file is None:
        config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return config


def config_endpoints(config, which: str) -> list[str]:
    """The ``listen`` or ``connect`` endpoints a configuration ends up with (for messages)."""
    try:
        found = json.loads(config.get_json(f"{which}/endpoints"))
    except Exception:
        return []
    if isinstance(found, dict):  # per-mode endpoints
        found = [e for v in found.values() for e in (v or [])]
    return [str(e) for e in found or []]


def open_session(config, endpoint: str):
    """``zenoh.open(config)``; a failure (port taken, bad certificate...) becomes a :class:`HexplanError`."""
    import zenoh

    try:
        return zenoh.open(config)
    except Exception as exc:
        raise HexplanError(f"cannot open a Zenoh session on {endpoint}: {exc}") from None
