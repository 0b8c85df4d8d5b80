"""Helpers for the tests that play a run against real server processes over WebSockets."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

from sqlalchemy import select
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection

import study
from server.frames import FrameDecoder
from study.models import Decision


def bot_token(factory: Any, overrides: dict[str, Any], name: str = "deploy") -> str:
    """One bot participant (it may speed up) of a new one-run study; consent is given."""
    with factory() as session:
        created = study.create_study(
            session, name=name, scenarios=["a"], practice=False, crowd_overrides=overrides
        )
        [(participant, token)] = study.create_participants(
            session, study_id=created.id, n=1, external_labels=[f"bot-{name}"], is_bot=True
        )
        study.record_consent(session, participant_id=participant.id)
    return str(token)


def stored_moves(factory: Any) -> list[tuple[int, str]]:
    with factory() as session:
        rows = session.execute(
            select(Decision.decision_index, Decision.label).order_by(Decision.decision_index)
        )
        return [(int(index), str(label)) for index, label in rows]


class Player:
    """One WebSocket connection to a run: reads messages, decodes frames."""

    def __init__(self, ws: ClientConnection) -> None:
        self.ws = ws
        self.decoder: FrameDecoder | None = None
        self.snapshot: dict[str, Any] = {}

    def messages(self, timeout: float = 60.0) -> Iterator[dict[str, Any]]:
        while True:
            message = json.loads(self.ws.recv(timeout=timeout))
            if message["type"] == "map":
                self.decoder = FrameDecoder(message["draw"])
            elif message["type"] == "frame":
                assert self.decoder is not None
                self.snapshot = self.decoder.decode(message)
            yield message

    def until(self, kind: str, timeout: float = 60.0) -> dict[str, Any]:
        for message in self.messages(timeout):
            if message["type"] == kind:
                return message
            assert message["type"] in ("map", "frame", "ack", "speed"), message
        raise AssertionError("unreachable")

    def send(self, message: dict[str, Any]) -> None:
        self.ws.send(json.dumps(message))

    def decide(self, index: int, move: str) -> None:
        self.send({"type": "decision", "decision_index": index, "move": move})

    def play(self, n: int, moves: list[str], speed: float = 20) -> dict[str, Any]:
        """Answers ``n`` games (appending to ``moves``); returns the next request."""
        self.send({"type": "speed", "speed": speed})
        request = self.until("decision_request")
        for _ in range(n):
            move = "CD"[len(moves) % 2]
            self.decide(request["decision_index"], move)
            moves.append(move)
            request = self.until("decision_request")
        return request

    def close_code(self, timeout: float = 15.0) -> int | None:
        """Reads until the server closes the connection; its close code."""
        try:
            while True:
                self.ws.recv(timeout=timeout)
        except ConnectionClosed as closed:
            return closed.rcvd.code if closed.rcvd is not None else None
