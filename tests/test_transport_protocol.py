"""The rig wire protocol: valid messages round-trip, anything else is a ProtocolError (never a crash)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hexplan_plugins.transports import _protocol as proto
from hexplan_plugins.transports._rig import corrupt


def tracking(**changes):
    msg = {"v": 2, "type": "tracking", "rig": "rig", "episode": 3, "session": "5e55", "seq": 17, "step": 5, "time": 0.72,
           "next_step_in": 0.1, "prey": {"cell": 12, "x": 0.1, "y": -0.2}, "predator": {"cell": 40, "x": 0.5, "y": 0.3},
           "outcome": None}
    msg.update(changes)
    return msg


def test_valid_messages_round_trip():
    for msg in (tracking(), tracking(predator=None, outcome="goal"),
                {"v": 2, "type": "command", "rig": "rig", "episode": 0, "step": 4, "cell": 9, "kind": "next", "agent": "a-1",
                 "session": "ab12"},
                {"v": 2, "type": "heartbeat", "rig": "r", "from": "rig", "seq": 0, "time_scale": 1.0, "episode": None, "session": None},
                {"v": 2, "type": "start", "rig": "rig", "episode": 0, "seed": 5, "agent": "a", "world": "w", "nonce": "n1",
                 "session": None},
                {"v": 2, "type": "refused", "rig": "rig", "episode": 0, "seq": 3, "agent": "b", "nonce": "n2", "reason": "busy",
                 "serving": "a"},
                {"v": 2, "type": "ended", "rig": "rig", "episode": 0, "seq": 4, "agent": "a", "session": "ab12", "outcome": "goal",
                 "steps": 22, "time": 3.1, "prey": {"cell": 30, "x": 0, "y": 0}, "predator": None, "faults": {"late": 0}}):
        assert proto.decode(proto.encode(msg), cells=331) == msg


@pytest.mark.parametrize("bad, reason", [
    (b"{not json", "not-json"),
    (b"\xff\xfe{}", "not-utf8"),
    (b"[1, 2]", "not-object"),
    (json.dumps(tracking(v=3)).encode(), "version"),
    (json.dumps(tracking(v=1)).encode(), "version"),  # a peer of the version before: refused, never misread
    (json.dumps({k: v for k, v in tracking().items() if k != "session"}).encode(), "schema"),
    (json.dumps(tracking(session="../x")).encode(), "schema"),
    (json.dumps(tracking(type="shutdown")).encode(), "unknown-type"),
    (json.dumps(tracking(extra=1)).encode(), "schema"),
    (json.dumps(tracking(step="5")).encode(), "schema"),
    (json.dumps(tracking(step=True)).encode(), "schema"),
    (json.dumps(tracking(step=-1)).encode(), "schema"),
    (json.dumps(tracking(outcome="won")).encode(), "schema"),
    (json.dumps(tracking(rig="../../etc")).encode(), "schema"),
    (json.dumps({k: v for k, v in tracking().items() if k != "seq"}).encode(), "schema"),
    (b'{"v":2,"v":2}', "duplicate-field"),
    (json.dumps(tracking()).replace('"time": 0.72', '"time": NaN').encode(), "not-json"),
    (b" " * (proto.MAX_PAYLOAD + 1), "too-large"),
    (json.dumps(tracking(prey={"cell": 331, "x": 0, "y": 0})).encode(), "cell-range"),
])
def test_malformed_messages_are_rejected_with_a_reason(bad, reason):
    with pytest.raises(proto.ProtocolError) as err:
        proto.decode(bad, cells=331)
    assert err.value.reason == reason


def test_a_type_is_accepted_only_on_its_key():
    payload = proto.encode(tracking())
    with pytest.raises(proto.ProtocolError) as err:
        proto.decode(payload, proto.TYPES_ON["command"])
    assert err.value.reason == "unexpected-type"
    keys = proto.Keys("rig")
    assert proto.key_kind(keys.tracking, keys) == "tracking"
    assert proto.key_kind("hexplan/other/tracking", keys) is None
    with pytest.raises(ValueError):
        proto.Keys("a/*")


def test_every_kind_of_corruption_the_emulator_injects_is_rejected():
    rng = np.random.default_rng(0)
    payload = proto.encode(tracking())
    rejected = 0
    for _ in range(200):
        with pytest.raises(proto.ProtocolError):
            proto.decode(corrupt(payload, rng), proto.TYPES_ON["tracking"], cells=331)
        rejected += 1
    assert rejected == 200


REASONS = {"not-json", "not-utf8", "not-object", "duplicate-field", "version", "unknown-type", "unexpected-type",
           "schema", "too-large", "cell-range"}

# random bytes, and valid payloads with random bytes spliced in (so that some are still JSON, some valid)
payloads = st.binary(max_size=600) | st.builds(
    lambda at, junk, cut: (lambda p: p[: at % (len(p) + 1)] + junk + p[at % (len(p) + 1) + cut:])(proto.encode(tracking())),
    st.integers(0, 400), st.binary(max_size=8), st.integers(0, 4))


@settings(max_examples=300, deadline=None)
@given(payloads)
def test_random_bytes_never_raise_anything_but_protocol_errors(data):
    """Anything is either rejected with one of the documented reasons or a valid message that round-trips."""
    try:
        msg = proto.decode(data, cells=331)
    except proto.ProtocolError as err:
        assert err.reason in REASONS, err
        return
    assert msg["type"] in proto.SCHEMAS and msg["v"] == proto.VERSION
    assert proto.check(msg) == msg
    assert proto.decode(proto.encode(msg), cells=331) == msg


json_values = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8),
                           lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
                           max_leaves=8)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(sorted(proto.SCHEMAS["tracking"])), json_values)
def test_a_field_replaced_by_any_json_value_is_either_valid_or_rejected(field, value):
    msg = tracking(**{field: value})
    try:
        out = proto.decode(json.dumps(msg).encode(), cells=331)
    except proto.ProtocolError:
        return
    assert out[field] == value  # accepted only if it really fits the schema
    proto.check(out)
