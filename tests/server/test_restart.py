"""SIGKILL the real server mid-run, restart it: the same run continues, nothing is lost.

``giveway serve`` runs as a subprocess on a free port with a temporary data directory
(or a throw-away PostgreSQL database). A client plays part of a run over the WebSocket,
the server is killed with SIGKILL while a game is pending, restarted, and the run must
come back by replay: the same game, the same state (equal snapshot and state hash), and
every committed decision stored exactly once. A second kill lands right after a
decision is sent, before its ack; then a bot finishes the study through the same path.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from sqlalchemy import select
from websockets.sync.client import ClientConnection, connect

import study
from server.bot_client import BotParticipant
from server.frames import FrameDecoder
from sim.operators import bot_operator
from study.models import Decision
from tests.live_server import free_port

pytestmark = pytest.mark.slow

SERVE = [sys.executable, "-c", "from server.cli import main; main()", "serve"]
START_TIMEOUT_S = 60.0


class Server:
    """``giveway serve`` in a subprocess; ``start``/``kill`` as often as needed."""

    def __init__(self, env: dict[str, str], log: Path) -> None:
        self.env = env
        self.log = log
        self.port = int(env["GIVEWAY_PORT"])
        self.url = f"http://127.0.0.1:{self.port}"
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> None:
        with self.log.open("ab") as out:
            self.process = subprocess.Popen(SERVE, env=self.env, stdout=out, stderr=out)
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            assert self.process.poll() is None, self.log.read_text()
            try:
                if httpx.get(f"{self.url}/api/health", timeout=1).status_code == 200:
                    return
            except httpx.TransportError:
                time.sleep(0.2)
        raise AssertionError(f"server did not start:\n{self.log.read_text()}")

    def kill(self) -> None:
        assert self.process is not None
        self.process.send_signal(signal.SIGKILL)
        self.process.wait(timeout=10)
        self.process = None


@pytest.fixture
def server(database_url: str, tmp_path: Path) -> Iterator[Server]:
    env = {
        **os.environ,
        "GIVEWAY_DATA_DIR": str(tmp_path / "data"),
        "GIVEWAY_DATABASE_URL": database_url,
        "GIVEWAY_PORT": str(free_port()),
        "GIVEWAY_HOST": "127.0.0.1",
        # one app process: each worker builds the market's grids at start (~4.5 CPU s);
        # several workers and hosts are tested in tests/deploy/
        "GIVEWAY_WORKERS": "1",
    }
    running = Server(env, tmp_path / "serve.log")
    try:
        yield running
    finally:
        if running.process is not None:
            running.kill()


@pytest.fixture
def factory(database_url: str) -> Iterator[Any]:
    study.upgrade(database_url)
    engine = study.make_engine(database_url)
    yield study.make_session_factory(engine)
    engine.dispose()


def bot_token(factory: Any, overrides: dict[str, Any]) -> str:
    with factory() as session:
        created = study.create_study(
            session, name="restart", scenarios=["a"], practice=False, crowd_overrides=overrides
        )
        [(_, token)] = study.create_participants(
            session, study_id=created.id, n=1, external_labels=["bot-restart"], is_bot=True
        )
    return str(token)


def stored_moves(factory: Any) -> list[tuple[int, str]]:
    with factory() as session:
        rows = session.execute(
            select(Decision.decision_index, Decision.label).order_by(Decision.decision_index)
        )
        return [(int(index), str(label)) for index, label in rows]


DECODERS: dict[int, FrameDecoder] = {}  # per connection: frames are deltas (server/frames.py)


def until_request(ws: ClientConnection) -> tuple[dict[str, Any], dict[str, Any]]:
    """Reads to the next decision_request; returns it with the snapshot just before it."""
    frame: dict[str, Any] = {}
    while True:
        message = json.loads(ws.recv(timeout=60))
        if message["type"] == "frame":
            frame = DECODERS[id(ws)].decode(message)
        elif message["type"] == "decision_request":
            return message, frame
        else:
            assert message["type"] in ("map", "ack", "speed"), message
            if message["type"] == "map":
                DECODERS[id(ws)] = FrameDecoder(message["draw"])


def play(ws: ClientConnection, n: int, moves: list[str]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Answers ``n`` games (appending to ``moves``); returns the next request, unanswered."""
    ws.send(json.dumps({"type": "speed", "speed": 20}))
    request, frame = until_request(ws)
    for _ in range(n):
        move = "CD"[len(moves) % 2]
        ws.send(json.dumps({"type": "decision", "decision_index": request["decision_index"],
                            "move": move}))  # fmt: skip
        moves.append(move)
        request, frame = until_request(ws)
    return request, frame


def test_a_killed_server_resumes_the_same_run_by_replay(server: Server, factory: Any) -> None:
    token = bot_token(factory, {"*": {"crowd_size": 15, "time_limit_s": 60.0}})
    server.start()
    assert httpx.post(f"{server.url}/api/participant/{token}/consent").status_code == 200
    ws_url = f"ws://127.0.0.1:{server.port}/ws/run/{token}"
    moves: list[str] = []
    with connect(ws_url) as ws:
        pending, frame = play(ws, 3, moves)
        server.kill()  # SIGKILL while game `pending` waits
    assert pending["decision_index"] == 3
    assert stored_moves(factory) == list(enumerate(moves))

    server.start()
    with connect(ws_url) as ws:
        again, frame_again = play(ws, 0, moves)
        assert again["decision_index"] == pending["decision_index"]
        assert again["state_hash"] == pending["state_hash"]
        assert frame_again == frame  # the replayed world is the world that was killed (as drawn)
        # a kill between sending a decision and its ack: committed or not, never twice
        ws.send(json.dumps({"type": "decision", "decision_index": 3, "move": "D"}))
        moves.append("D")
        server.kill()
    assert stored_moves(factory) in (list(enumerate(moves[:-1])), list(enumerate(moves)))

    server.start()
    with connect(ws_url) as ws:
        request, _ = until_request(ws)
        if request["decision_index"] == 3:  # the kill won the race: decide it again
            ws.send(json.dumps({"type": "decision", "decision_index": 3, "move": "D"}))
            request, _ = until_request(ws)
        else:  # it was committed: a repeat is acknowledged, not stored again
            ws.send(json.dumps({"type": "decision", "decision_index": 3, "move": "D"}))
            ack = json.loads(ws.recv(timeout=10))
            assert ack == {"type": "ack", "decision_index": 3, "duplicate": True}
        assert request["decision_index"] == 4
    assert stored_moves(factory) == list(enumerate(moves))

    bot = BotParticipant(server.url, token, bot_operator("best-response"), speed=50)
    stats = asyncio.run(bot.play())
    assert stats.completion_code and stats.runs == 1
    stored = stored_moves(factory)
    assert [index for index, _ in stored] == list(range(len(stored)))  # none lost, none twice
    assert stored[: len(moves)] == list(enumerate(moves))
    assert len(stored) == len(moves) + stats.decisions
