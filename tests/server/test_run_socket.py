"""The run WebSocket: play, commit before ack, idempotent repeats, bad input, resume."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

import study

Stored = Callable[[], list[tuple[object, ...]]]


def next_message(ws: Any, *types: str) -> dict[str, Any]:
    """The next message of one of ``types``, skipping frames (and anything else)."""
    while True:
        message = ws.receive_json()
        if message["type"] in types:
            return message
        assert message["type"] in ("map", "frame", "speed", "ack"), message


def close_code(ws: Any) -> int:
    with pytest.raises(WebSocketDisconnect) as closed:
        while True:
            ws.receive_json()
    return closed.value.code


def consented(client: TestClient, token: str) -> str:
    assert client.post(f"/api/participant/{token}/consent").status_code == 200
    return f"/ws/run/{token}"


def test_bad_tokens_and_missing_consent_close_with_codes(
    client: TestClient, make_study: Any, sessions: Any
) -> None:
    links = make_study(n=2)
    cases = [("short!", 4401), ("Z" * 40, 4404), (links.tokens[0], 4403)]
    for token, code in cases:
        with client.websocket_connect(f"/ws/run/{token}") as ws:
            assert close_code(ws) == code
    url = consented(client, links.tokens[1])
    with sessions() as session:  # every run done: nothing to play
        participant = study.get_participant(session, participant_id=links.participant_ids[1])
        run = study.current_run(session, participant=participant)
        assert run is not None
        study.abort_run(session, run_id=run.id)
    with client.websocket_connect(url) as ws:
        assert close_code(ws) == 4409


def test_a_bot_plays_a_whole_run_and_every_decision_is_committed(
    client: TestClient, make_study: Any, stored: Stored
) -> None:
    links = make_study(bots=True)
    url = consented(client, links.tokens[0])
    moves: list[str] = []
    with client.websocket_connect(url) as ws:
        first = ws.receive_json()
        assert first["type"] == "map" and first["run"]["index"] == 0 and first["walls"]
        assert ws.receive_json()["type"] == "frame"
        ws.send_json({"type": "speed", "speed": 50})
        while True:
            message = next_message(ws, "decision_request", "run_end")
            if message["type"] == "run_end":
                break
            assert message["request"]["decision_index"] == message["decision_index"]
            move = "CD"[message["decision_index"] % 2]
            ws.send_json(
                {
                    "type": "decision",
                    "decision_index": message["decision_index"],
                    "move": move,
                    "operator": "alternate",
                }
            )
            ack = next_message(ws, "ack")
            assert ack == {"type": "ack", "decision_index": message["decision_index"]}
            moves.append(move)
        assert message["outcome"] in ("goal", "timeout")
        assert message["metrics"]["decisions"] == len(moves)
        assert close_code(ws) == 1000
    assert moves, "the short run met nobody"
    rows = stored()
    assert [(r[1], r[2], r[3], r[4]) for r in rows] == [
        (i, m, "bot", None) for i, m in enumerate(moves)
    ]
    state = client.get(f"/api/participant/{links.tokens[0]}").json()
    assert state["completed"] and state["completion_code"]
    with client.websocket_connect(url) as ws:  # nothing left: a clear close, not a replay
        assert close_code(ws) == 4409


def test_bad_decisions_get_clear_errors_and_store_nothing(
    client: TestClient, make_study: Any, stored: Stored
) -> None:
    url = consented(client, make_study(bots=True).tokens[0])
    with client.websocket_connect(url) as ws:
        ws.send_json({"type": "speed", "speed": 50})
        request = next_message(ws, "decision_request")
        k = request["decision_index"]
        ws.send_json({"type": "speed", "speed": 1})
        bad: list[tuple[dict[str, Any], str]] = [
            ({"decision_index": k, "move": "X"}, "invalid_move"),
            ({"decision_index": k, "move": None}, "invalid_move"),
            ({"decision_index": "0", "move": "C"}, "invalid_message"),
            ({"decision_index": -1, "move": "C"}, "invalid_message"),
            ({"decision_index": True, "move": "C"}, "invalid_message"),
            ({"decision_index": k + 3, "move": "C"}, "not_pending"),
            ({"decision_index": k, "move": "C", "reaction_time_ms": -5}, "invalid_reaction_time"),
            (
                {"decision_index": k, "move": "C", "reaction_time_ms": "fast"},
                "invalid_reaction_time",
            ),
            ({"decision_index": k, "move": "C", "run_index": 7}, "wrong_run"),
        ]
        for fields, code in bad:
            ws.send_json({"type": "decision", **fields})
            error = next_message(ws, "error")
            assert error["code"] == code, (fields, error)
            assert error["message"]
        ws.send_json({"type": "launch"})
        assert next_message(ws, "error")["code"] == "unknown_type"
        ws.send_json({"type": "speed", "speed": 500})
        assert next_message(ws, "error")["code"] == "invalid_speed"
        assert stored() == []

        ws.send_json({"type": "decision", "decision_index": k, "move": "D"})
        assert next_message(ws, "ack") == {"type": "ack", "decision_index": k}
        # the world runs again: the next game cannot be pending yet (a game lasts 1 s)
        ws.send_json({"type": "decision", "decision_index": k + 1, "move": "D"})
        assert next_message(ws, "error")["code"] == "not_pending"
        ws.send_json({"type": "decision", "decision_index": k, "move": "D"})  # a repeat
        assert next_message(ws, "ack") == {"type": "ack", "decision_index": k, "duplicate": True}
        ws.send_json({"type": "decision", "decision_index": k, "move": "C"})  # changed mind
        assert next_message(ws, "error")["code"] == "already_decided"
        ws.send_json({"type": "ping"})
        assert next_message(ws, "pong") == {"type": "pong"}
    assert [(r[1], r[2]) for r in stored()] == [(k, "D")]


@pytest.mark.parametrize(
    ("payload", "code"),
    [
        ("x" * 5000, 4413),
        (json.dumps({"type": "decision", "pad": "y" * 5000}), 4413),
        ("{not json", 4400),
        ("[1, 2, 3]", 4400),
        (b"\xff\xfe\x00", 4400),
    ],
)
def test_oversized_or_malformed_messages_close_the_socket(
    client: TestClient, make_study: Any, stored: Stored, payload: str | bytes, code: int
) -> None:
    url = consented(client, make_study(bots=True).tokens[0])
    with client.websocket_connect(url) as ws:
        assert ws.receive_json()["type"] == "map"
        if isinstance(payload, bytes):
            ws.send_bytes(payload)
        else:
            ws.send_text(payload)
        assert close_code(ws) == code
    assert stored() == []


def test_a_person_sees_no_payoffs_cannot_speed_up_and_has_reaction_times_stored(
    client: TestClient, make_study: Any, stored: Stored
) -> None:
    crowded = {"*": {"crowd_size": 25, "time_limit_s": 20.0}}  # meets someone within seconds
    url = consented(client, make_study(overrides=crowded).tokens[0])
    with client.websocket_connect(url) as ws:
        ws.send_json({"type": "speed", "speed": 50})
        assert next_message(ws, "error")["code"] == "forbidden"
        request = next_message(ws, "decision_request")
        assert set(request) == {
            "type", "run_index", "decision_index", "conflict_index", "game_index",
            "opponents", "sim_time", "state_hash",
        }  # fmt: skip
        k = request["decision_index"]
        ws.send_json({"type": "decision", "decision_index": k, "move": "C",
                      "reaction_time_ms": 812, "operator": "pretend-bot"})  # fmt: skip
        assert next_message(ws, "ack") == {"type": "ack", "decision_index": k}
    assert stored() == [(1, k, "C", "human", 812.0)]


def test_a_reconnection_rejoins_the_run_where_it_was(
    client: TestClient, make_study: Any, stored: Stored
) -> None:
    url = consented(client, make_study(bots=True).tokens[0])
    with client.websocket_connect(url) as ws:
        ws.send_json({"type": "speed", "speed": 50})
        first = next_message(ws, "decision_request")
        ws.send_json({"type": "decision", "decision_index": first["decision_index"], "move": "C"})
        next_message(ws, "ack")
        pending = next_message(ws, "decision_request")
    # dropped while a game waits: the same game, the same state, is asked again
    with client.websocket_connect(url) as ws:
        assert ws.receive_json()["type"] == "map"
        frame = ws.receive_json()
        assert frame["type"] == "frame" and frame["pending"] is True
        again = ws.receive_json()
        assert again == pending
        # a second window takes the run over; the first is told why
        with client.websocket_connect(url) as newer:
            assert newer.receive_json()["type"] == "map"
            assert close_code(ws) == 4409
            newer.receive_json()
            assert newer.receive_json() == pending
    assert [(r[1], r[2]) for r in stored()] == [(first["decision_index"], "C")]
