"""``giveway serve --workers N``: N app processes, one job consumer, runs survive a worker.

A real ``giveway serve --workers 2`` (SQLite): its children are two uvicorn workers and one
job consumer. A bot plays on it; the run's lease names the worker driving it; that worker
is SIGKILLed mid-game; the participant's reconnect (served by the other worker, or the
one uvicorn starts in its place) resumes the same game with the same state hash.
"""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import select
from websockets.sync.client import connect

import study
from study.models import RunLease
from tests.deploy.processes import ServeProcess
from tests.deploy.runs import Player, bot_token, stored_moves

pytestmark = pytest.mark.slow


def children(pid: int) -> dict[int, str]:
    """Child pid -> command line, from /proc."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid:
            found[int(entry.name)] = command
    return found


def workers_of(pid: int) -> set[int]:
    return {child for child, command in children(pid).items() if "multiprocessing.spawn" in command}


def lease_pid(factory: Any) -> int:
    with factory() as session:
        holder = session.scalar(select(RunLease.holder))
    assert holder is not None
    return int(holder.split(":")[-2])


@pytest.fixture
def factory(tmp_path: Path) -> Iterator[Any]:
    url = f"sqlite:///{tmp_path / 'giveway.sqlite3'}"
    study.upgrade(url)
    engine = study.make_engine(url)
    yield study.make_session_factory(engine)
    engine.dispose()


def test_two_workers_one_consumer_and_a_killed_worker_loses_nothing(
    factory: Any, tmp_path: Path
) -> None:
    env = {
        **os.environ,
        "GIVEWAY_DATA_DIR": str(tmp_path),
        "GIVEWAY_DATABASE_URL": str(factory.kw["bind"].url),
        "GIVEWAY_WORKERS": "2",
    }
    server = ServeProcess(env, tmp_path / "serve.log").start()
    try:
        deadline = time.monotonic() + 30
        while len(workers_of(server.pid)) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
        family = children(server.pid)
        assert len(workers_of(server.pid)) == 2, family
        assert sum("server.consumer" in command for command in family.values()) == 1, family

        token = bot_token(factory, {"*": {"crowd_size": 40, "time_limit_s": 120.0}})
        url = f"ws://127.0.0.1:{server.port}/ws/run/{token}"
        moves: list[str] = []
        with connect(url, ping_interval=None) as ws:
            first = Player(ws)
            pending = first.play(2, moves)
            driver = lease_pid(factory)
            assert driver in workers_of(server.pid)
            os.kill(driver, signal.SIGKILL)
        deadline = time.monotonic() + 30
        while True:  # the kernel may hand the reconnect to the dying worker's socket
            try:
                with connect(url, open_timeout=5, ping_interval=None) as ws:
                    second = Player(ws)
                    again = second.until("decision_request", timeout=30)
                    assert again["decision_index"] == pending["decision_index"]
                    assert again["state_hash"] == pending["state_hash"]
                    second.decide(again["decision_index"], "CD"[len(moves) % 2])
                    moves.append("CD"[len(moves) % 2])
                    second.until("ack")
                    # Read while connected: closing the socket releases the lease.
                    assert lease_pid(factory) != driver
                    break
            except (OSError, TimeoutError):
                assert time.monotonic() < deadline
                time.sleep(0.5)
        assert stored_moves(factory) == list(enumerate(moves))
        deadline = time.monotonic() + 30
        while len(workers_of(server.pid)) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert len(workers_of(server.pid)) == 2  # uvicorn replaced the killed worker
    finally:
        server.kill()
