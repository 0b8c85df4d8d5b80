"""A class of participants starting at once is answered: no pool deadlock.

FastAPI runs a sync dependency and then the route in separate worker threads (anyio's
40). When a session kept its database connection between those hops, a burst of
consents deadlocked: the pool's 15 connections were held by requests waiting for a
thread and all 40 threads waited for a connection, until the pool's 30 s timeout (500s,
and the benchmark's bots timed out). ``server.deps.end_read`` gives the connection back
after each dependency; the participant's routes do their work in a single thread.
"""

from __future__ import annotations

import asyncio
import ssl
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

import study
from server.app import create_app
from server.deps import get_participant
from server.settings import Settings
from tests.live_server import free_port, serving

BURST = 100


@pytest.fixture
def live_app(tmp_path: Path) -> Iterator[tuple[str, Any]]:
    port = free_port()
    settings = Settings(
        data_dir=tmp_path / "data", database_url=f"sqlite:///{tmp_path / 'db.sqlite3'}", port=port
    )
    app = create_app(settings)
    with serving(app, port):
        yield f"http://127.0.0.1:{port}", app


def make_tokens(app: Any, n: int) -> list[str]:
    with app.state.session_factory() as session:
        made = study.create_study(session, name="burst", scenarios=["a"], practice=False)
        return [token for _, token in study.create_participants(session, study_id=made.id, n=n)]


def test_a_burst_of_consents_is_answered(live_app: tuple[str, Any]) -> None:
    base, app = live_app
    tokens = make_tokens(app, BURST)

    async def burst() -> list[int]:
        limits = httpx.Limits(max_connections=None)
        tls = ssl.create_default_context()
        async with httpx.AsyncClient(timeout=25, limits=limits, verify=tls) as client:

            async def consent(token: str) -> int:
                reply = await client.post(f"{base}/api/participant/{token}/consent")
                return reply.status_code

            return await asyncio.gather(*(consent(token) for token in tokens))

    started = time.monotonic()
    statuses = asyncio.run(burst())  # before the fix: ReadTimeout (25 s), then 500s
    assert statuses == [200] * BURST
    print(f"{BURST} concurrent consents answered in {time.monotonic() - started:.1f} s")
    with app.state.session_factory() as session:
        states = [study.participant_for_token(session, token=t) for t in tokens]
        assert all(p is not None and p.consented_at is not None for p in states)


def test_the_participant_dependency_gives_its_connection_back(live_app: tuple[str, Any]) -> None:
    _, app = live_app
    [token] = make_tokens(app, 1)
    with app.state.session_factory() as session:
        participant = get_participant(token, session)
        assert not session.in_transaction()  # no connection held into the next hop
        assert participant.study.name == "burst"  # still usable (a fresh read)
