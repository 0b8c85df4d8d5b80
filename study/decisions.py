"""Recording the robot's moves: committed before they are acknowledged, idempotent per game."""

from __future__ import annotations

import math
from collections.abc import Callable

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from sim.features import FEATURE_NAMES, MOVES, DecisionRequest
from study.errors import DecisionConflict, InvalidDecision, RunFinished, StudyError, WrongGame
from study.models import DECIDED_BY, RUN_DONE_STATUSES, Decision, MicroConflict, Run, utcnow
from study.plan import decision_count, get_run

MAX_OPERATOR_LENGTH = 100
_ATTEMPTS = 3  # a concurrent insert of the same game or conflict makes us re-read, not fail


def record_decision(
    session: Session,
    *,
    run_id: int,
    request: DecisionRequest,
    move: str,
    decided_by: str,
    operator: str | None = None,
    reaction_time_ms: float | None = None,
    fence: Callable[[Session], None] | None = None,
) -> tuple[Decision, bool]:
    """Store the move for ``request``'s game of run ``run_id`` and commit; (decision, created).

    Idempotent: if that game (``request.decision_index``) is already stored with the same
    move, the stored decision is returned with ``created=False``; with the other move,
    :class:`DecisionConflict`.  A new decision must be the run's next one (else
    :class:`WrongGame`) and its run must not be finished (:class:`RunFinished`).  Invalid
    input raises :class:`InvalidDecision`.  Nothing is stored when an error is raised.
    The game's micro-conflict row is created or its game count updated in the same commit.
    ``fence`` runs in that transaction just before the insert and may raise to refuse it
    (a live run's lease, study/leases.py: :class:`LeaseLost`); then nothing is stored.
    """
    _validate(request, move, decided_by, operator, reaction_time_ms)
    for _ in range(_ATTEMPTS):
        run = get_run(session, run_id=run_id)
        stored = get_decision(session, run_id=run_id, decision_index=request.decision_index)
        if stored is not None:
            return _same_move(stored, move), False
        try:
            _check_next(session, run, request)
        except WrongGame:
            # The same game may have been committed by a concurrent submission between the
            # two reads above: then this is a repeat, answered idempotently.
            seed_matches = request.seed == run.seed
            session.rollback()
            stored = get_decision(session, run_id=run_id, decision_index=request.decision_index)
            if stored is not None and seed_matches:
                return _same_move(stored, move), False
            raise
        if fence is not None:
            fence(session)
        try:
            decision = _new_decision(
                session, run, request, move, decided_by, operator, reaction_time_ms
            )
            session.commit()
        except IntegrityError:  # the same game or conflict was inserted concurrently
            session.rollback()
            continue
        return decision, True
    raise StudyError(f"could not store decision {request.decision_index} of run {run_id}")


def get_decision(session: Session, *, run_id: int, decision_index: int) -> Decision | None:
    """The stored decision of a run's game, or None."""
    return session.scalars(
        select(Decision).where(Decision.run_id == run_id, Decision.decision_index == decision_index)
    ).one_or_none()


def list_decisions(session: Session, *, run_id: int) -> list[Decision]:
    """A run's decisions in decision order."""
    return list(
        session.scalars(
            select(Decision).where(Decision.run_id == run_id).order_by(Decision.decision_index)
        )
    )


def _validate(
    request: DecisionRequest,
    move: str,
    decided_by: str,
    operator: str | None,
    reaction_time_ms: float | None,
) -> None:
    if move not in MOVES:
        raise InvalidDecision(f"move must be 'C' or 'D', got {move!r}")
    if decided_by not in DECIDED_BY:
        raise InvalidDecision(
            f"decided_by must be one of {', '.join(DECIDED_BY)}, got {decided_by!r}"
        )
    if operator is not None and len(operator) > MAX_OPERATOR_LENGTH:
        raise InvalidDecision(f"operator name longer than {MAX_OPERATOR_LENGTH} characters")
    if reaction_time_ms is not None and not (
        math.isfinite(reaction_time_ms) and reaction_time_ms >= 0
    ):
        raise InvalidDecision(
            f"reaction_time_ms must be a finite number >= 0, got {reaction_time_ms}"
        )
    if request.decision_index < 0 or request.conflict_index < 0 or request.game_index < 0:
        raise InvalidDecision("decision, conflict and game indices must be >= 0")
    missing = [name for name in FEATURE_NAMES if name not in request.features]
    if missing:
        raise InvalidDecision(f"request lacks features {', '.join(missing)}")
    bad = [name for name in FEATURE_NAMES if not math.isfinite(request.features[name])]
    if bad or not math.isfinite(request.sim_time):
        raise InvalidDecision(f"non-finite numbers in the request: {', '.join(bad) or 'sim_time'}")


def _same_move(stored: Decision, move: str) -> Decision:
    if stored.label != move:
        raise DecisionConflict(
            f"game {stored.decision_index} of run {stored.run_id} was already decided "
            f"{stored.label!r}; {move!r} is refused"
        )
    return stored


def _check_next(session: Session, run: Run, request: DecisionRequest) -> None:
    if run.status in RUN_DONE_STATUSES:
        raise RunFinished(f"run {run.id} is {run.status}")
    if request.seed != run.seed:
        raise WrongGame(f"the request is from seed {request.seed}, run {run.id} has {run.seed}")
    expected = decision_count(session, run_id=run.id)
    if request.decision_index != expected:
        raise WrongGame(
            f"decision {request.decision_index} submitted, but the next game of run "
            f"{run.id} is decision {expected}"
        )


def _new_decision(
    session: Session,
    run: Run,
    request: DecisionRequest,
    move: str,
    decided_by: str,
    operator: str | None,
    reaction_time_ms: float | None,
) -> Decision:
    conflict = _upsert_conflict(session, run.id, request)
    decision = Decision(
        run_id=run.id,
        conflict_id=conflict.id,
        decision_index=request.decision_index,
        conflict_index=request.conflict_index,
        game_index=request.game_index,
        sim_time=float(request.sim_time),
        n_opponents=request.n_opponents,
        opponents=[int(i) for i in request.opponents],
        label=move,
        decided_by=decided_by,
        operator=operator,
        reaction_time_ms=None if reaction_time_ms is None else float(reaction_time_ms),
        **{name: float(request.features[name]) for name in FEATURE_NAMES},
    )
    session.add(decision)
    if run.status == "pending":
        run.status = "running"
        run.started_at = utcnow()
    return decision


def _upsert_conflict(session: Session, run_id: int, request: DecisionRequest) -> MicroConflict:
    conflict = session.scalars(
        select(MicroConflict).where(
            MicroConflict.run_id == run_id, MicroConflict.conflict_index == request.conflict_index
        )
    ).one_or_none()
    if conflict is None:
        conflict = MicroConflict(
            run_id=run_id,
            conflict_index=request.conflict_index,
            started_at_sim=float(request.sim_time),
            n_games=request.game_index + 1,
        )
        session.add(conflict)
        session.flush()
    else:
        conflict.n_games = max(conflict.n_games, request.game_index + 1)
    return conflict
