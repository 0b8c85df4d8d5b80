"""Arbitrary client messages never break the run socket: an error, an ack, or a clean close."""

from __future__ import annotations

import json
from typing import Any

import pytest
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from starlette.websockets import WebSocketDisconnect

ERROR_CODES = {
    "invalid_move", "invalid_message", "invalid_reaction_time", "not_pending",
    "already_decided", "wrong_run", "forbidden", "invalid_speed", "unknown_type",
}  # fmt: skip
KEYS = ["type", "decision_index", "move", "reaction_time_ms", "run_index", "operator", "speed"]
values = (
    st.none()
    | st.booleans()
    | st.integers(-3, 3)
    | st.integers()
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.sampled_from(["C", "D", "decision", "speed", "ping", "c", ""])
    | st.text(max_size=12)
    | st.lists(st.integers(), max_size=3)
    # What an outside probe crashed sessions with: huge integers, invalid Unicode.
    | st.integers(min_value=10**399, max_value=10**400).map(lambda n: n * (-1) ** (n % 2))
    | st.sampled_from(["\ud800", "\udfff", "ok\udc00", "\ud83d"])
)
keys = st.sampled_from(KEYS) | st.text(max_size=6) | st.just("\ud800")
messages = st.dictionaries(keys, values, max_size=6)
NESTING = 2000  # deep enough for a RecursionError in a recursive parser


def nested(depth: int) -> str:
    return "[" * depth + "]" * depth


def encoded(message: dict[str, Any], deep: int | None) -> str:
    """The message as JSON text; ``deep`` puts an array that deep under "operator"."""
    text = json.dumps(message)  # lone surrogates become "\\ud800" escapes, as a client sends
    if deep is None:
        return text
    return text[:-1] + ("," if message else "") + f'"operator":{nested(deep)}' + "}"


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    batch=st.lists(
        st.tuples(messages, st.none() | st.integers(1, 3) | st.integers(NESTING, NESTING + 40)),
        min_size=1,
        max_size=8,
    )
)
def test_random_messages_get_documented_answers(
    client: TestClient, make_study: Any, stored: Any, batch: list[tuple[dict[str, Any], int | None]]
) -> None:
    links = make_study(overrides={"*": {"crowd_size": 2, "time_limit_s": 600.0}})
    token = links.tokens[0]
    client.post(f"/api/participant/{token}/consent")
    with client.websocket_connect(f"/ws/run/{token}") as ws:
        for message, deep in batch:
            ws.send_text(encoded(message, deep))  # NaN and Infinity included, as browsers can't
            reply = answer(ws)
            if reply is None:
                return  # closed with a documented code (checked in answer)
            assert reply["type"] in ("error", "pong", "ack"), reply
            if reply["type"] == "error":
                assert reply["code"] in ERROR_CODES and reply["message"]
    assert all(row[3] == "human" for row in stored())


def answer(ws: Any) -> dict[str, Any] | None:
    """The next non-frame message, or None if the socket closed (4400/4413 only)."""
    try:
        while True:
            reply: dict[str, Any] = ws.receive_json()
            if reply["type"] not in ("map", "frame", "decision_request"):
                return reply
    except WebSocketDisconnect as closed:
        assert closed.code in (4400, 4413), closed.code
        return None


HOSTILE = {
    "2000-deep array": '{"type":"decision","decision_index":0,"move":"C","operator":'
    + nested(NESTING)
    + "}",
    "400-digit reaction time": '{"type":"decision","decision_index":0,"move":"C",'
    '"reaction_time_ms":' + "9" * 400 + "}",
    "400-digit speed": '{"type":"speed","speed":' + "7" * 400 + "}",
    "lone surrogate operator": '{"type":"decision","decision_index":0,"move":"C",'
    '"operator":"\\ud800"}',
    "lone surrogate key": '{"type":"ping","\\udfff":1}',
    "5000-digit integer": '{"type":"ping","n":' + "1" * 5000 + "}",
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_a_hostile_message_closes_with_4400_not_a_crash(
    client: TestClient, make_study: Any, stored: Any, name: str
) -> None:
    links = make_study(bots=True, overrides={"*": {"crowd_size": 2, "time_limit_s": 600.0}})
    token = links.tokens[0]
    client.post(f"/api/participant/{token}/consent")
    with client.websocket_connect(f"/ws/run/{token}") as ws:
        ws.send_text(HOSTILE[name])
        with pytest.raises(WebSocketDisconnect) as closed:
            while True:
                ws.receive_json()
    assert closed.value.code in (4400, 4413), closed.value.code
    assert stored() == []
