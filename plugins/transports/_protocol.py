"""The hexplan rig wire protocol, version 2: key expressions, message schemas and strict decoding.

Every message is one JSON object (UTF-8, at most :data:`MAX_PAYLOAD` bytes) with a version field ``v``
and a ``type``. :func:`decode` accepts a message only if it matches its schema exactly: known type for
the key it arrived on, every required field present, no unknown field, exact JSON types (a bool is not
an int), finite numbers, integers and strings within bounds, no duplicate keys. Anything else raises
:class:`ProtocolError`, which receivers count and drop. Nothing in a message is ever executed, imported
or used as a path. See docs/protocol.md.

Version 2 binds messages to a *session*: the rig serves one agent at a time and issues a random token
in ``started``; ``command``, ``stop``, ``tracking`` and ``ended`` carry it, and a message with another
token is counted and dropped. A ``start`` from another agent while the rig serves one is answered
``refused``.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from typing import Any, Callable

VERSION = 2
MAX_PAYLOAD = 4096
MAX_INT = 2**31 - 1
OUTCOMES = ("goal", "capture", "timeout", "interrupted")
RIG_NAME = re.compile(r"[A-Za-z0-9_-]{1,64}")
# identifiers that appear in messages: plain words, so that logs and key expressions stay safe
WORD = re.compile(r"[A-Za-z0-9_.:-]{1,64}")
REFUSALS = ("busy", "world")


def new_token() -> str:
    """A session token or request nonce: 128 random bits as 32 hex digits (a plain word)."""
    import secrets

    return secrets.token_hex(16)


class ProtocolError(ValueError):
    """A message that does not match the protocol; ``reason`` is a short machine-friendly word."""

    def __init__(self, reason: str, detail: str = ""):
        self.reason = reason
        super().__init__(f"{reason}: {detail}" if detail else reason)


@dataclass(frozen=True)
class Keys:
    """The key expressions of one rig (``hexplan/<rig>/...``)."""

    rig: str

    def __post_init__(self) -> None:
        if not RIG_NAME.fullmatch(self.rig):
            raise ValueError(f"rig name {self.rig!r}: use 1-64 letters, digits, '_' or '-'")

    @property
    def tracking(self) -> str:
        return f"hexplan/{self.rig}/tracking"

    @property
    def episode(self) -> str:
        return f"hexplan/{self.rig}/episode"

    @property
    def control(self) -> str:
        return f"hexplan/{self.rig}/control"

    @property
    def command(self) -> str:
        return f"hexplan/{self.rig}/command"

    @property
    def rig_heartbeat(self) -> str:
        return f"hexplan/{self.rig}/heartbeat/rig"

    @property
    def agent_heartbeat(self) -> str:
        return f"hexplan/{self.rig}/heartbeat/agent"


# --- field checkers: each returns None when the value is acceptable, else a reason ------------------

def _int(lo: int, hi: int = MAX_INT) -> Callable[[Any], str | None]:
    def check(v: Any) -> str | None:
        if type(v) is not int:
            return "not an integer"
        return None if lo <= v <= hi else f"out of range [{lo}, {hi}]"
    return check


def _float(lo: float, hi: float) -> Callable[[Any], str | None]:
    def check(v: Any) -> str | None:
        if type(v) not in (int, float):
            return "not a number"
        if not math.isfinite(v):
            return "not finite"
        return None if lo <= v <= hi else f"out of range [{lo}, {hi}]"
    return check


def _choice(*values: str) -> Callable[[Any], str | None]:
    def check(v: Any) -> str | None:
        return None if type(v) is str and v in values else f"not one of {', '.join(values)}"
    return check


def _nullable(inner: Callable[[Any], str | None]) -> Callable[[Any], str | None]:
    def check(v: Any) -> str | None:
        return None if v is None else inner(v)
    return check


def _word(v: Any) -> str | None:
    return None if type(v) is str and WORD.fullmatch(v) else "not a plain word (1-64 of A-Z a-z 0-9 _ . : -)"


def _bool(v: Any) -> str | None:
    return None if type(v) is bool else "not a boolean"


def _object(fields: dict[str, Callable[[Any], str | None]], optional: frozenset[str] = frozenset()) -> Callable[[Any], str | None]:
    def check(v: Any) -> str | None:
        if type(v) is not dict:
            return "not an object"
        err = _check_fields(v, fields, optional)
        return None if err is None else f"{err[0]}: {err[1]}"
    return check


def _counts(v: Any) -> str | None:
    if type(v) is not dict or len(v) > 32:
        return "not an object of at most 32 counters"
    for k, n in v.items():
        if _word(k) is not None or type(n) is not int or not 0 <= n <= MAX_INT:
            return "counters must be word: non-negative integer"
    return None


def _check_fields(doc: dict[str, Any], fields: dict[str, Callable[[Any], str | None]], optional: frozenset[str]) -> tuple[str, str] | None:
    for name in doc:
        if name not in fields:
            return name, "unknown field"
    for name, check in fields.items():
        if name not in doc:
            if name in optional:
                continue
            return name, "missing"
        reason = check(doc[name])
        if reason is not None:
            return name, reason
    return None


POSITION = _object({"cell": _int(0), "x": _float(-1e4, 1e4), "y": _float(-1e4, 1e4)})
_COMMON = {"v": _int(VERSION, VERSION), "type": _word, "rig": _word}

SCHEMAS: dict[str, dict[str, Callable[[Any], str | None]]] = {
    # rig -> agent, ~30 Hz of world time and at every prey step
    "tracking": {
        **_COMMON, "episode": _int(0), "session": _word, "seq": _int(0), "step": _int(0), "time": _float(0, 1e7),
        "next_step_in": _float(0, 1e4), "prey": POSITION, "predator": _nullable(POSITION),
        "outcome": _nullable(_choice(*OUTCOMES)),
    },
    # rig -> agent: an episode began (after a start request), ended, or a start was refused
    "started": {
        **_COMMON, "episode": _int(0), "seq": _int(0), "agent": _word, "nonce": _word, "session": _word,
        "seed": _int(0, 2**63 - 1), "world": _word, "period": _float(1e-4, 1e4), "time_scale": _float(1e-3, 1e4),
    },
    "ended": {
        **_COMMON, "episode": _int(0), "seq": _int(0), "agent": _word, "session": _word, "outcome": _choice(*OUTCOMES),
        "steps": _int(0), "time": _float(0, 1e7), "prey": POSITION, "predator": _nullable(POSITION), "faults": _counts,
    },
    "refused": {
        **_COMMON, "episode": _int(0), "seq": _int(0), "agent": _word, "nonce": _word, "reason": _choice(*REFUSALS),
        "serving": _nullable(_word),
    },
    # agent -> rig; ``session`` in a start: the agent's last session on this rig (null at first)
    "start": {
        **_COMMON, "episode": _int(0), "seed": _int(0, 2**63 - 1), "agent": _word, "world": _word, "nonce": _word,
        "session": _nullable(_word),
    },
    "stop": {**_COMMON, "episode": _int(0), "agent": _word, "session": _word},
    "command": {
        **_COMMON, "episode": _int(0), "step": _int(0), "cell": _int(0), "kind": _choice("next", "waypoint"),
        "agent": _word, "session": _word,
    },
    # both ways, wall-clock liveness; an agent's names its session (null before its first)
    "heartbeat": {
        **_COMMON, "from": _choice("rig", "agent"), "seq": _int(0), "time_scale": _float(1e-3, 1e4),
        "episode": _nullable(_int(0)), "session": _nullable(_word),
    },
}

# which message types may arrive on which key (the last one or two segments of the key expression)
TYPES_ON = {
    "tracking": ("tracking",),
    "episode": ("started", "ended", "refused"),
    "control": ("start", "stop"),
    "command": ("command",),
    "heartbeat/rig": ("heartbeat",),
    "heartbeat/agent": ("heartbeat",),
}


def _reject_constant(name: str) -> Any:
    raise ProtocolError("not-json", f"{name} is not allowed")


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    doc: dict[str, Any] = {}
    for k, v in pairs:
        if k in doc:
            raise ProtocolError("duplicate-field", k)
        doc[k] = v
    return doc


def encode(message: dict[str, Any]) -> bytes:
    """``message`` (which must match its schema) as compact JSON bytes."""
    check(message)
    return json.dumps(message, separators=(",", ":"), allow_nan=False).encode()


def check(message: Any, allowed: tuple[str, ...] | None = None) -> dict[str, Any]:
    """Validate an already-parsed message against its schema; returns it or raises :class:`ProtocolError`."""
    if type(message) is not dict:
        raise ProtocolError("not-object")
    if message.get("v") != VERSION or type(message.get("v")) is not int:
        older = " (a peer of an older hexplan: upgrade both sides)" if type(message.get("v")) is int and 0 < message["v"] < VERSION else ""
        raise ProtocolError("version", f"expected v={VERSION}, got {message.get('v')!r:.20}{older}")
    kind = message.get("type")
    if type(kind) is not str or kind not in SCHEMAS:
        raise ProtocolError("unknown-type", f"{kind!r:.40}")
    if allowed is not None and kind not in allowed:
        raise ProtocolError("unexpected-type", f"{kind} not expected here")
    err = _check_fields(message, SCHEMAS[kind], frozenset())
    if err is not None:
        raise ProtocolError("schema", f"{kind}.{err[0]}: {err[1]}")
    return message


def decode(payload: bytes, allowed: tuple[str, ...] | None = None, cells: int | None = None) -> dict[str, Any]:
    """Parse and validate one message; ``allowed``: the types acceptable on its key; ``cells``: arena size.

    Raises :class:`ProtocolError` for anything that is not exactly a protocol message (including cell ids
    outside ``range(cells)``).
    """
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError("too-large", f"{len(payload)} bytes")
    try:
        text = payload.decode("utf-8")
    except UnicodeDecodeError:
        raise ProtocolError("not-utf8") from None
    try:
        doc = json.loads(text, parse_constant=_reject_constant, object_pairs_hook=_no_duplicates)
    except ProtocolError:
        raise
    except (ValueError, RecursionError):
        raise ProtocolError("not-json") from None
    msg = check(doc, allowed)
    if cells is not None:
        for cell in _cells(msg):
            if cell >= cells:
                raise ProtocolError("cell-range", f"cell {cell} outside the arena's {cells} cells")
    return msg


def _cells(msg: dict[str, Any]) -> list[int]:
    kind = msg["type"]
    if kind == "command":
        return [msg["cell"]]
    if kind in ("tracking", "ended"):
        return [msg["prey"]["cell"]] + ([msg["predator"]["cell"]] if msg["predator"] is not None else [])
    return []


def key_kind(key: str, keys: Keys) -> str | None:
    """Which of ``keys``' expressions ``key`` is (``tracking``, ``heartbeat/rig``...), or None."""
    prefix = f"hexplan/{keys.rig}/"
    if not key.startswith(prefix):
        return None
    rest = key[len(prefix):]
    return rest if rest in TYPES_ON else None
