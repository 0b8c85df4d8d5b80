"""LiveRun: a run's World with commit-before-ack and exact resume by replay."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import Session, sessionmaker

from sim import EpisodeEnd
from sim.features import DecisionRequest
from sim.operators import bot_operator
from study import (
    DecisionConflict,
    InvalidDecision,
    LiveRun,
    NotPending,
    Run,
    RunFinished,
    WrongGame,
    create_participants,
    create_study,
    current_run,
    decision_rows,
    get_run,
    list_decisions,
    make_engine,
    make_session_factory,
    upgrade,
)

SCENARIO = "d"  # sparse crowd: a crossing takes about a second to simulate


def _run_id(sessions: sessionmaker[Session], **overrides: object) -> int:
    with sessions() as session:
        study = create_study(
            session,
            name="live",
            scenarios=[SCENARIO],
            practice=False,
            crowd_overrides={"*": dict(overrides)} if overrides else None,
        )
        [(participant, _)] = create_participants(session, study_id=study.id, n=1)
        run = current_run(session, participant=participant)
        assert run is not None
        return run.id


def _next_request(live: LiveRun) -> DecisionRequest:
    event = live.advance()
    assert isinstance(event, DecisionRequest), f"expected a game, got {event!r}"
    return event


def test_a_bot_plays_a_whole_run_and_every_game_is_stored(
    sessions: sessionmaker[Session],
) -> None:
    run_id = _run_id(sessions)
    live = LiveRun.open(sessions, run_id)
    operator = bot_operator("noisy-best-response", seed=3)
    asked: list[tuple[DecisionRequest, str]] = []
    while not isinstance(event := live.advance(max_steps=30), EpisodeEnd):
        if isinstance(event, DecisionRequest):
            move = operator.decide(event)
            decision = live.submit(
                event.decision_index, move, decided_by="bot", operator=operator.name
            )
            assert decision.label == move and decision.decision_index == event.decision_index
            asked.append((event, move))
    assert asked, "the crossing should have micro-conflicts"
    assert live.done and live.advance() is event
    with sessions() as session:
        run = get_run(session, run_id=run_id)
        assert run.status == "finished" and run.outcome == event.outcome
        assert run.metrics is not None and run.metrics["decisions"] == len(asked)
        assert run.metrics["games_per_conflict"] == list(event.metrics["games_per_conflict"])
        rows = list(decision_rows(session, study_id=run.study_id))
    assert len(rows) == len(asked)
    for row, (request, label) in zip(rows, asked, strict=True):
        assert {k: row[k] for k in request.features} == request.features
        assert row["label"] == label and row["seed"] == run.seed
        assert (row["conflict_index"], row["game_index"]) == (
            request.conflict_index,
            request.game_index,
        )
        assert row["sim_time"] == request.sim_time and row["operator"] == operator.name
    with pytest.raises(RunFinished):
        LiveRun.open(sessions, run_id)
    with pytest.raises(RunFinished):
        live.submit(len(asked), "C", decided_by="bot")


def test_a_restart_resumes_exactly_where_the_run_was(sessions: sessionmaker[Session]) -> None:
    run_id = _run_id(sessions)
    before = LiveRun.open(sessions, run_id)
    moves = "DCD"
    for index, move in enumerate(moves):
        request = _next_request(before)
        assert request.decision_index == index
        before.submit(index, move, reaction_time_ms=500.0 + index)
    snapshot = before.snapshot()
    next_request = _next_request(before)
    del before  # the server dies; only the database remains

    after = LiveRun.open(sessions, run_id)
    assert after.decisions_applied == len(moves)
    assert after.snapshot() == snapshot
    assert _next_request(after) == next_request
    # The replayed run goes on and stays consistent with the store.
    after.submit(next_request.decision_index, "C")
    with sessions() as session:
        assert [d.label for d in list_decisions(session, run_id=run_id)] == list(moves + "C")


def test_a_pending_game_survives_a_restart(sessions: sessionmaker[Session]) -> None:
    run_id = _run_id(sessions)
    before = LiveRun.open(sessions, run_id)
    request = _next_request(before)
    after = LiveRun.open(sessions, run_id)  # e.g. a reload while the game was shown
    assert _next_request(after) == request
    assert after.advance() == request  # a pending game is not stepped past


def test_resubmitting_an_applied_game_returns_it_without_touching_the_world(
    sessions: sessionmaker[Session],
) -> None:
    live = LiveRun.open(sessions, _run_id(sessions))
    request = _next_request(live)
    first = live.submit(request.decision_index, "C", reaction_time_ms=321.0)
    snapshot = live.snapshot()
    again = live.submit(request.decision_index, "C", reaction_time_ms=999.0)
    assert again.id == first.id and again.reaction_time_ms == 321.0
    assert live.decisions_applied == 1 and live.snapshot() == snapshot
    with pytest.raises(DecisionConflict):
        live.submit(request.decision_index, "D")
    assert live.snapshot() == snapshot


def test_games_that_are_not_pending_get_clear_errors(sessions: sessionmaker[Session]) -> None:
    live = LiveRun.open(sessions, _run_id(sessions))
    with pytest.raises(NotPending):
        live.submit(0, "C")  # nothing asked yet
    request = _next_request(live)
    with pytest.raises(WrongGame, match="pending game .* is decision 0"):
        live.submit(request.decision_index + 1, "C")
    with pytest.raises(InvalidDecision):
        live.submit(request.decision_index, "X")
    with pytest.raises(InvalidDecision):
        live.submit(request.decision_index, "C", decided_by="robot")
    assert live.pending == request and live.decisions_applied == 0
    with sessions() as session:
        assert list_decisions(session, run_id=live.run_id) == []


def test_the_world_waits_when_the_commit_fails(
    sessions: sessionmaker[Session], monkeypatch: pytest.MonkeyPatch
) -> None:
    live = LiveRun.open(sessions, _run_id(sessions))
    request = _next_request(live)
    snapshot = live.snapshot()

    def fail(*args: object, **kwargs: object) -> None:
        raise OperationalError("INSERT", {}, Exception("disk full"))

    monkeypatch.setattr("study.runs.record_decision", fail)
    with pytest.raises(OperationalError):
        live.submit(request.decision_index, "D")
    assert live.pending == request and live.snapshot() == snapshot
    monkeypatch.undo()
    live.submit(request.decision_index, "D")
    assert live.pending is None and live.decisions_applied == 1


def test_overrides_reach_the_world_and_abort_ends_the_run(
    sessions: sessionmaker[Session],
) -> None:
    run_id = _run_id(sessions, crowd_size=4, time_limit_s=100)
    live = LiveRun.open(sessions, run_id)
    assert live.config.crowd.size == 4 and live.config.time_limit_s == 100
    assert len(live.snapshot()["pedestrians"]) <= 4
    assert live.map_geometry()["name"]
    live.abort("participant left")
    with sessions() as session:
        run: Run = get_run(session, run_id=run_id)
        assert run.status == "aborted" and run.metrics == {"reason": "participant left"}


@pytest.mark.slow
def test_a_fresh_process_replays_the_same_state(tmp_path: Path) -> None:
    # Replay does not depend on the database, so one backend is enough here.
    url = f"sqlite:///{tmp_path / 'fresh.sqlite3'}"
    upgrade(url)
    engine = make_engine(url)
    sessions = make_session_factory(engine)
    run_id = _run_id(sessions)
    live = LiveRun.open(sessions, run_id)
    for move in "CD":
        live.submit(_next_request(live).decision_index, move)
    code = (
        "import json, sys\n"
        "from study import LiveRun, make_engine, make_session_factory\n"
        "sessions = make_session_factory(make_engine(sys.argv[1]))\n"
        "print(json.dumps(LiveRun.open(sessions, int(sys.argv[2])).snapshot()))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, url, str(run_id)],
        capture_output=True,
        text=True,
        check=True,
        timeout=120,
    )
    assert json.loads(out.stdout) == json.loads(json.dumps(live.snapshot()))
    engine.dispose()
