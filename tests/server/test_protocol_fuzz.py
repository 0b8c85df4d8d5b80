"""Arbitrary client messages never break the run socket: an error, an ack, or a clean close."""

from __future__ import annotations

import json
from typing import Any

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
)
messages = st.dictionaries(st.sampled_from(KEYS) | st.text(max_size=6), values, max_size=6)


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(batch=st.lists(messages, min_size=1, max_size=8))
def test_random_messages_get_documented_answers(
    client: TestClient, make_study: Any, stored: Any, batch: list[dict[str, Any]]
) -> None:
    links = make_study(overrides={"*": {"crowd_size": 2, "time_limit_s": 600.0}})
    token = links.tokens[0]
    client.post(f"/api/participant/{token}/consent")
    with client.websocket_connect(f"/ws/run/{token}") as ws:
        for message in batch:
            ws.send_text(json.dumps(message))  # NaN and Infinity included, as browsers can't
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
