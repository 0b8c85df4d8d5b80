"""Several hosts, for real: two ``giveway serve`` processes behind Debian's nginx.

PostgreSQL holds the data and the leases, Redis the job queue; nginx balances plain HTTP
and proxies WebSockets to both processes (no stickiness). A participant starts through
nginx; the process driving their run (the lease's holder) is SIGKILLed while a game waits;
their reconnect through nginx lands on the other process, which resumes the run by replay
with the same game and state hash, and every decision is stored exactly once.
"""

from __future__ import annotations

import os
import secrets
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from sqlalchemy import select
from websockets.exceptions import InvalidHandshake
from websockets.sync.client import connect

import study
from study.models import RunLease
from tests.conftest import require
from tests.databases import throwaway_postgres
from tests.deploy.nginx import NGINX, Nginx, nginx_available
from tests.deploy.processes import ServeProcess, free_port
from tests.deploy.runs import Player, bot_token, stored_moves

pytestmark = [pytest.mark.slow, pytest.mark.postgres, pytest.mark.redis]


@pytest.fixture
def database_url(postgres_url: str) -> Iterator[str]:
    with throwaway_postgres(postgres_url, "giveway_nginx") as url:
        yield url


@pytest.fixture
def factory(database_url: str) -> Iterator[Any]:
    study.upgrade(database_url)
    engine = study.make_engine(database_url)
    yield study.make_session_factory(engine)
    engine.dispose()


@pytest.fixture
def deployment(
    database_url: str, redis_url: str, tmp_path: Path
) -> Iterator[tuple[Nginx, list[ServeProcess]]]:
    require(nginx_available(), f"Debian's nginx is not installed at {NGINX}")
    env = {
        **os.environ,
        "GIVEWAY_DATABASE_URL": database_url,
        "GIVEWAY_QUEUE_URL": redis_url,
        "GIVEWAY_QUEUE_NAME": f"giveway-nginx-{secrets.token_hex(4)}",
        "GIVEWAY_HOST": "127.0.0.1",
        "GIVEWAY_WORKERS": "1",  # one process per "host": the one SIGKILLed is the driver
    }
    servers = [
        ServeProcess(
            {**env, "GIVEWAY_DATA_DIR": str(tmp_path / f"host-{n}")}, tmp_path / f"serve-{n}.log"
        )  # fmt: skip
        for n in (1, 2)
    ]
    proxy = Nginx(tmp_path / "nginx", free_port(), [s.port for s in servers])
    try:
        for server in servers:
            server.start()
        proxy.start()
        yield proxy, servers
    finally:
        proxy.stop()
        for server in servers:
            server.kill()


def driver_pid(factory: Any) -> int:
    with factory() as session:
        holder = session.scalar(select(RunLease.holder))
    assert holder is not None
    return int(holder.split(":")[-2])


def test_a_sigkilled_host_s_participant_resumes_through_nginx_on_the_other(
    deployment: tuple[Nginx, list[ServeProcess]], factory: Any
) -> None:
    proxy, servers = deployment
    token = bot_token(factory, {"*": {"crowd_size": 40, "time_limit_s": 120.0}}, name="nginx")
    with httpx.Client(base_url=proxy.url, timeout=10) as client:
        for page in (f"/p/{token}", f"/api/participant/{token}", "/", "/static/js/canvas.js"):
            assert client.get(page).status_code == 200, page
    url = f"ws://127.0.0.1:{proxy.port}/ws/run/{token}"
    moves: list[str] = []
    with connect(url, ping_interval=None) as ws:
        first = Player(ws)
        pending = first.play(3, moves)
        shown = first.snapshot
        victim = driver_pid(factory)
        assert victim in {s.pid for s in servers}
        os.kill(victim, signal.SIGKILL)  # the host driving the run dies, game 3 waiting
        dead = next(s for s in servers if s.pid == victim)
        dead.process.wait(timeout=10)  # type: ignore[union-attr]

    deadline = time.monotonic() + 60
    while True:  # nginx may still answer 502 while it finds the dead upstream
        try:
            with connect(url, open_timeout=10, ping_interval=None) as ws:
                resume_on_the_survivor(Player(ws), pending, shown, victim, moves, factory)
            break
        except (OSError, TimeoutError, InvalidHandshake) as error:
            assert time.monotonic() < deadline, error
            time.sleep(0.5)
    assert stored_moves(factory) == list(enumerate(moves))  # nothing lost, nothing twice
    access = (proxy.root / "access.log").read_text()
    assert access.count("/ws/run/") >= 2  # both connections went through nginx


def resume_on_the_survivor(
    second: Player,
    pending: dict[str, Any],
    shown: dict[str, Any],
    victim: int,
    moves: list[str],
    factory: Any,
) -> None:
    again = second.until("decision_request")
    assert (again["decision_index"], again["state_hash"]) == (
        pending["decision_index"],
        pending["state_hash"],
    )
    assert second.snapshot == shown  # the same world, replayed on the other host
    assert driver_pid(factory) != victim
    move = "CD"[len(moves) % 2]
    second.decide(again["decision_index"], move)
    moves.append(move)
    assert second.until("ack")["decision_index"] == again["decision_index"]
