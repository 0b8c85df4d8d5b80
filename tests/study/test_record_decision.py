"""Recording decisions: stored as asked, idempotent per game, clear errors otherwise."""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable

import pytest
from sqlalchemy import func, select
from sqlalchemy.orm import Session, sessionmaker

from sim.features import FEATURE_NAMES, DecisionRequest
from study import (
    Decision,
    DecisionConflict,
    InvalidDecision,
    MicroConflict,
    NotFound,
    Run,
    RunFinished,
    WrongGame,
    create_participants,
    create_study,
    current_run,
    finish_run,
    list_decisions,
    record_decision,
    run_moves,
)

RequestFactory = Callable[..., DecisionRequest]


def _run(session: Session) -> Run:
    study = create_study(session, name="d", scenarios=["a"], practice=False)
    [(participant, _)] = create_participants(session, study_id=study.id, n=1)
    run = current_run(session, participant=participant)
    assert run is not None
    return run


def _count(session: Session) -> int:
    return int(session.scalar(select(func.count()).select_from(Decision)) or 0)


def test_a_decision_is_stored_with_its_features_and_context(
    session: Session, make_request: RequestFactory
) -> None:
    run = _run(session)
    request = make_request(run, 0, conflict_index=0, game_index=0)
    decision, created = record_decision(
        session,
        run_id=run.id,
        request=request,
        move="C",
        decided_by="human",
        operator="participant",
        reaction_time_ms=812.5,
    )
    assert created
    session.expunge_all()
    stored = session.get(Decision, decision.id)
    assert stored is not None
    assert stored.features() == request.features
    assert [getattr(stored, n) for n in FEATURE_NAMES] == list(request.feature_vector())
    assert (stored.label, stored.decided_by, stored.operator) == ("C", "human", "participant")
    assert stored.reaction_time_ms == 812.5
    assert (stored.decision_index, stored.conflict_index, stored.game_index) == (0, 0, 0)
    assert stored.sim_time == request.sim_time
    assert stored.opponents == [4, 9] and stored.n_opponents == 2
    assert session.get(Run, run.id).status == "running"  # type: ignore[union-attr]


def test_micro_conflicts_are_upserted_from_the_games(
    session: Session, make_request: RequestFactory
) -> None:
    run = _run(session)
    games = [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1)]
    for index, (conflict, game) in enumerate(games):
        request = make_request(run, index, conflict_index=conflict, game_index=game)
        record_decision(session, run_id=run.id, request=request, move="D", decided_by="bot")
    conflicts = session.scalars(
        select(MicroConflict).where(MicroConflict.run_id == run.id).order_by("conflict_index")
    ).all()
    assert [(c.conflict_index, c.n_games) for c in conflicts] == [(0, 3), (1, 2)]
    assert conflicts[1].started_at_sim == make_request(run, 3).sim_time
    decisions = list_decisions(session, run_id=run.id)
    assert [d.conflict_id for d in decisions] == [conflicts[0].id] * 3 + [conflicts[1].id] * 2


def test_resubmitting_the_same_game_is_idempotent(
    session: Session, make_request: RequestFactory
) -> None:
    run = _run(session)
    request = make_request(run, 0)
    first, created = record_decision(
        session,
        run_id=run.id,
        request=request,
        move="D",
        decided_by="human",
        reaction_time_ms=300.0,
    )
    again, created_again = record_decision(
        session,
        run_id=run.id,
        request=request,
        move="D",
        decided_by="human",
        reaction_time_ms=999.0,
    )
    assert created and not created_again
    assert again.id == first.id and again.reaction_time_ms == 300.0
    assert _count(session) == 1


def test_the_other_move_for_a_decided_game_is_a_conflict(
    session: Session, make_request: RequestFactory
) -> None:
    run = _run(session)
    request = make_request(run, 0)
    record_decision(session, run_id=run.id, request=request, move="C", decided_by="human")
    with pytest.raises(DecisionConflict, match="already decided 'C'"):
        record_decision(session, run_id=run.id, request=request, move="D", decided_by="human")
    assert run_moves(session, run_id=run.id) == ["C"]


def test_games_must_come_in_order_and_from_the_runs_seed(
    session: Session, make_request: RequestFactory
) -> None:
    run = _run(session)
    with pytest.raises(WrongGame, match="next game of run .* is decision 0"):
        record_decision(
            session, run_id=run.id, request=make_request(run, 1), move="C", decided_by="human"
        )
    with pytest.raises(WrongGame, match="seed"):
        record_decision(
            session,
            run_id=run.id,
            request=make_request(run, 0, seed=run.seed + 1),
            move="C",
            decided_by="human",
        )
    with pytest.raises(NotFound):
        record_decision(
            session, run_id=10_000, request=make_request(run, 0), move="C", decided_by="human"
        )
    assert _count(session) == 0


@pytest.mark.parametrize(
    "change",
    [
        {"move": "X"},
        {"move": "c"},
        {"decided_by": "robot"},
        {"reaction_time_ms": -1.0},
        {"reaction_time_ms": float("inf")},
        {"operator": "o" * 101},
        {"features": "nan"},
        {"features": "missing"},
    ],
)
def test_invalid_decisions_are_refused_and_nothing_is_stored(
    session: Session, make_request: RequestFactory, change: dict
) -> None:
    run = _run(session)
    request = make_request(run, 0)
    if change.get("features") == "nan":
        request = dataclasses.replace(request, features={**request.features, "td": float("nan")})
    elif change.get("features") == "missing":
        features = dict(request.features)
        del features["Nd"]
        request = dataclasses.replace(request, features=features)
    kwargs = {
        "move": "C",
        "decided_by": "human",
        **{k: v for k, v in change.items() if k != "features"},
    }
    with pytest.raises(InvalidDecision):
        record_decision(session, run_id=run.id, request=request, **kwargs)
    assert _count(session) == 0


def test_a_finished_run_takes_no_new_decision_but_answers_old_ones(
    session: Session, make_request: RequestFactory
) -> None:
    run = _run(session)
    request = make_request(run, 0)
    record_decision(session, run_id=run.id, request=request, move="C", decided_by="bot")
    finish_run(session, run_id=run.id, metrics={"outcome": "reached_goal"})
    with pytest.raises(RunFinished):
        record_decision(
            session, run_id=run.id, request=make_request(run, 1), move="C", decided_by="bot"
        )
    # A lost acknowledgement of the last move can still be resent.
    _, created = record_decision(
        session, run_id=run.id, request=request, move="C", decided_by="bot"
    )
    assert not created and _count(session) == 1


def test_run_moves_are_in_decision_order(session: Session, make_request: RequestFactory) -> None:
    run = _run(session)
    moves = ["C", "D", "D", "C", "D"]
    for index, move in enumerate(moves):
        record_decision(
            session,
            run_id=run.id,
            request=make_request(run, index),
            move=move,
            decided_by="bot",
            operator="noisy-threshold",
        )
    assert run_moves(session, run_id=run.id) == moves


def test_concurrent_submissions_of_one_game_store_it_once(
    sessions: sessionmaker[Session], make_request: RequestFactory
) -> None:
    with sessions() as session:
        run = _run(session)
    request = make_request(run, 0)
    results: list[bool] = []
    errors: list[BaseException] = []
    barrier = threading.Barrier(4)

    def submit() -> None:
        try:
            barrier.wait()
            with sessions() as own:
                _, created = record_decision(
                    own, run_id=run.id, request=request, move="D", decided_by="human"
                )
            results.append(created)
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=submit) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    assert sorted(results) == [False, False, False, True]
    with sessions() as session:
        assert _count(session) == 1
        assert session.scalar(select(func.count()).select_from(MicroConflict)) == 1
