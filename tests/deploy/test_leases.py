"""Run leases: one process drives a run at a time; a take-over resumes it by replay.

First the fence itself, on the study layer: once another process has taken a run's lease,
the old holder can store nothing for it. Then two real ``giveway serve`` processes share
one database (SQLite file or PostgreSQL): a participant playing on one reconnects to the
other (a second tab, or a load balancer's choice) and the other takes over with the same
game and state hash while the first is closed with 4409 and stores nothing more; then the
process driving a run is SIGKILLed and the run resumes on the survivor, nothing lost.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

import study
from study.errors import LeaseLost
from study.leases import acquire_lease, heartbeat, lease_states, release_lease
from study.runs import LiveRun
from tests.deploy.processes import ServeProcess
from tests.deploy.runs import Player, bot_token, stored_moves
from tests.server.databases import BACKENDS, fresh_database

CROWD = {"*": {"crowd_size": 40, "time_limit_s": 120.0}}  # plenty of games per run


@pytest.fixture(params=BACKENDS)
def database_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    with fresh_database(request, tmp_path) as url:
        yield url


@pytest.fixture
def factory(database_url: str) -> Iterator[Any]:
    study.upgrade(database_url)
    engine = study.make_engine(database_url)
    yield study.make_session_factory(engine)
    engine.dispose()


def first_run_id(factory: Any, token: str) -> int:
    with factory() as session:
        participant = study.participant_for_token(session, token=token)
        assert participant is not None
        run = study.current_run(session, participant=participant)
        assert run is not None
        return int(run.id)


def until_pending(live: LiveRun) -> None:
    while live.advance(max_steps=50) is None or live.pending is None:
        assert not live.done


def test_the_old_holder_stores_nothing_once_the_run_is_taken_over(factory: Any) -> None:
    run_id = first_run_id(factory, bot_token(factory, CROWD))
    first = LiveRun.open(factory, run_id)
    with factory() as session:
        first.lease = acquire_lease(session, run_id=run_id, holder="host-a:1")
    until_pending(first)
    index = first.pending.decision_index  # type: ignore[union-attr]
    first.submit(index, "C", decided_by="bot")
    until_pending(first)

    with factory() as session:  # another process takes the run over
        taken = acquire_lease(session, run_id=run_id, holder="host-b:2")
    assert taken.generation == first.lease.generation + 1
    pending = first.pending
    assert pending is not None
    with pytest.raises(LeaseLost):
        first.submit(pending.decision_index, "D", decided_by="bot")
    assert stored_moves(factory) == [(index, "C")]
    with factory() as session:  # the old holder's heartbeat says it lost the lease
        assert heartbeat(session, leases={first.lease: (1.0, None), taken: (2.0, 3)}) == {
            first.lease
        }
        state = lease_states(session, run_ids=[run_id])[run_id]
        assert (state.holder, state.sim_time, state.pending_index) == ("host-b:2", 2.0, 3)
        release_lease(session, lease=first.lease)  # a lost lease's release changes nothing
        assert lease_states(session, run_ids=[run_id])[run_id].holder == "host-b:2"

    second = LiveRun.open(factory, run_id)  # the new holder replays the stored moves
    second.lease = taken
    until_pending(second)
    assert second.pending == pending  # the same game, the same features
    second.submit(pending.decision_index, "D", decided_by="bot")
    assert stored_moves(factory) == [(index, "C"), (pending.decision_index, "D")]
    with factory() as session:
        release_lease(session, lease=taken)
        assert lease_states(session, run_ids=[run_id])[run_id].holder is None
        again = acquire_lease(session, run_id=run_id, holder="host-a:1")
    assert again.generation == taken.generation + 1  # generations never restart


@pytest.fixture
def two_servers(database_url: str, tmp_path: Path) -> Iterator[tuple[ServeProcess, ServeProcess]]:
    env = {
        **os.environ,
        "GIVEWAY_DATA_DIR": str(tmp_path / "data"),
        "GIVEWAY_DATABASE_URL": database_url,
        "GIVEWAY_HOST": "127.0.0.1",
        "GIVEWAY_EMBEDDED_WORKER": "0",
        "GIVEWAY_WORKERS": "1",
    }
    servers = (
        ServeProcess(env, tmp_path / "serve-a.log"),
        ServeProcess(env, tmp_path / "serve-b.log"),
    )
    try:
        for server in servers:
            server.start()
        yield servers
    finally:
        for server in servers:
            server.kill()


def ws_url(server: ServeProcess, token: str) -> str:
    return f"ws://127.0.0.1:{server.port}/ws/run/{token}"


@pytest.mark.slow
def test_a_second_connection_elsewhere_takes_the_run_over(
    two_servers: tuple[ServeProcess, ServeProcess], factory: Any
) -> None:
    a, b = two_servers
    token = bot_token(factory, CROWD)
    moves: list[str] = []
    with connect(ws_url(a, token), ping_interval=None) as ws_a:
        first = Player(ws_a)
        pending = first.play(2, moves)
        # a second tab, served by the other process
        with connect(ws_url(b, token), ping_interval=None) as ws_b:
            second = Player(ws_b)
            again = second.until("decision_request")
            assert (again["decision_index"], again["state_hash"]) == (
                pending["decision_index"],
                pending["state_hash"],
            )
            # the old tab answers first: its process no longer holds the run, stores nothing
            with contextlib.suppress(ConnectionClosed):  # unless its heartbeat closed it already
                first.decide(pending["decision_index"], "C")
            assert first.close_code() == 4409
            second.decide(again["decision_index"], "D")
            assert second.until("ack")["decision_index"] == again["decision_index"]
            moves.append("D")
    assert stored_moves(factory) == list(enumerate(moves))


@pytest.mark.slow
def test_a_killed_holders_run_resumes_on_the_other_process(
    two_servers: tuple[ServeProcess, ServeProcess], factory: Any
) -> None:
    a, b = two_servers
    token = bot_token(factory, CROWD)
    moves: list[str] = []
    with connect(ws_url(a, token), ping_interval=None) as ws_a:
        first = Player(ws_a)
        pending = first.play(3, moves)
        shown = first.snapshot
        a.kill()  # SIGKILL while the game waits
    with connect(ws_url(b, token), ping_interval=None) as ws_b:
        second = Player(ws_b)
        again = second.until("decision_request")
        assert (again["decision_index"], again["state_hash"]) == (
            pending["decision_index"],
            pending["state_hash"],
        )
        assert second.snapshot == shown  # drawn the same, replayed on another process
        second.decide(again["decision_index"], "CD"[len(moves) % 2])
        moves.append("CD"[len(moves) % 2])
        assert second.until("ack")["decision_index"] == again["decision_index"]
    assert stored_moves(factory) == list(enumerate(moves))
