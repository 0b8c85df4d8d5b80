"""The plan of a participant's runs, their seeds, and a run's life cycle.

Runs are created from the study's plan the first time a participant needs one: the
practice run first (if the study has one), then ``runs_per_scenario`` runs of each
scenario in the study's order.  Each seed is a hash of (study, participant, position),
so the plan is reproducible and independent of the order in which rows were written.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from study.errors import NotFound
from study.models import RUN_DONE_STATUSES, Decision, Participant, Run, Study, utcnow
from study.participants import new_completion_code
from study.studies import scenario_overrides

SEED_LIMIT = 2**31  # seeds fit a signed 32-bit integer column


@dataclass(frozen=True)
class PlannedRun:
    """One entry of a participant's plan."""

    position: int
    scenario: str
    is_practice: bool
    seed: int


def run_seed(study_id: int, participant_id: int, position: int) -> int:
    """The seed of a run: sha256 of its coordinates, as an int in [0, 2**31)."""
    digest = hashlib.sha256(f"giveway/run/{study_id}/{participant_id}/{position}".encode()).digest()
    return int.from_bytes(digest[:8], "big") % SEED_LIMIT


def run_plan(study: Study, participant_id: int) -> list[PlannedRun]:
    """The runs a participant of ``study`` plays, in order."""
    scenarios: list[tuple[str, bool]] = []
    if study.practice:
        scenarios.append((study.practice_scenario or study.scenario_order[0], True))
    for scenario in study.scenario_order:
        scenarios.extend((scenario, False) for _ in range(study.runs_per_scenario))
    return [
        PlannedRun(position, scenario, practice, run_seed(study.id, participant_id, position))
        for position, (scenario, practice) in enumerate(scenarios)
    ]


def participant_runs(session: Session, *, participant: Participant) -> list[Run]:
    """The participant's runs in plan order, created from the plan if there are none yet."""
    runs = _runs_of(session, participant.id)
    if runs:
        return runs
    study = session.get(Study, participant.study_id)
    if study is None:
        raise NotFound(f"no study {participant.study_id}")
    for planned in run_plan(study, participant.id):
        session.add(
            Run(
                participant_id=participant.id,
                study_id=study.id,
                position=planned.position,
                scenario=planned.scenario,
                config_overrides=scenario_overrides(
                    study, planned.scenario, practice=planned.is_practice
                ),
                seed=planned.seed,
                is_practice=planned.is_practice,
                status="pending",
            )
        )
    try:
        session.commit()
    except IntegrityError:  # another request created them first
        session.rollback()
    return _runs_of(session, participant.id)


def current_run(session: Session, *, participant: Participant) -> Run | None:
    """The first run not yet finished or aborted (creating the plan if needed); None when done."""
    for run in participant_runs(session, participant=participant):
        if run.status not in RUN_DONE_STATUSES:
            return run
    return None


def progress(session: Session, *, participant: Participant) -> tuple[int, int]:
    """(runs done, runs in the plan) for the progress bar."""
    runs = participant_runs(session, participant=participant)
    return sum(run.status in RUN_DONE_STATUSES for run in runs), len(runs)


def get_run(session: Session, *, run_id: int) -> Run:
    """The run with ``run_id``; :class:`NotFound` if there is none."""
    run = session.get(Run, run_id)
    if run is None:
        raise NotFound(f"no run {run_id}")
    return run


def start_run(session: Session, *, run_id: int) -> Run:
    """Mark a pending run as running (no-op otherwise)."""
    run = get_run(session, run_id=run_id)
    if run.status == "pending":
        run.status = "running"
        run.started_at = utcnow()
        session.commit()
    return run


def finish_run(session: Session, *, run_id: int, metrics: dict[str, Any]) -> Run:
    """Store the run's outcome metrics and mark it finished (idempotent).

    When it was the participant's last open run, the participant gets a completion code.
    """
    run = get_run(session, run_id=run_id)
    if run.status in RUN_DONE_STATUSES:
        return run
    clean = _json_safe(metrics)
    run.status = "finished"
    run.metrics = clean
    outcome = clean.get("outcome")
    run.outcome = None if outcome is None else str(outcome)[:64]
    run.started_at = run.started_at or utcnow()
    run.finished_at = utcnow()
    _complete_if_done(session, run)
    session.commit()
    return run


def abort_run(session: Session, *, run_id: int, reason: str = "") -> Run:
    """Mark a run aborted (it is skipped; no more decisions); idempotent for finished runs."""
    run = get_run(session, run_id=run_id)
    if run.status in RUN_DONE_STATUSES:
        return run
    run.status = "aborted"
    run.outcome = "aborted"
    run.metrics = {"reason": reason}
    run.finished_at = utcnow()
    _complete_if_done(session, run)
    session.commit()
    return run


def run_moves(session: Session, *, run_id: int) -> list[str]:
    """The run's stored moves ("C"/"D") in decision order: what replay needs."""
    return list(
        session.scalars(
            select(Decision.label)
            .where(Decision.run_id == run_id)
            .order_by(Decision.decision_index)
        )
    )


def decision_count(session: Session, *, run_id: int) -> int:
    """How many decisions the run has stored (= the next decision_index)."""
    count = session.scalar(
        select(func.count()).select_from(Decision).where(Decision.run_id == run_id)
    )
    return int(count or 0)


def _runs_of(session: Session, participant_id: int) -> list[Run]:
    return list(
        session.scalars(
            select(Run).where(Run.participant_id == participant_id).order_by(Run.position)
        )
    )


def _complete_if_done(session: Session, run: Run) -> None:
    session.flush()
    open_runs = session.scalar(
        select(func.count())
        .select_from(Run)
        .where(Run.participant_id == run.participant_id, Run.status.not_in(RUN_DONE_STATUSES))
    )
    participant = session.get(Participant, run.participant_id)
    if not open_runs and participant is not None and participant.completion_code is None:
        participant.completion_code = new_completion_code()


def _json_safe(value: dict[str, Any]) -> dict[str, Any]:
    """``value`` as plain JSON: numpy scalars/arrays become numbers/lists, NaN and inf None."""

    def convert(obj: Any) -> Any:
        if hasattr(obj, "tolist"):  # numpy scalar or array
            obj = obj.tolist()
        if isinstance(obj, dict):
            return {str(k): convert(v) for k, v in obj.items()}
        if isinstance(obj, list | tuple | set | frozenset):
            return [convert(v) for v in obj]
        if isinstance(obj, float) and not math.isfinite(obj):
            return None
        if obj is None or isinstance(obj, str | int | float | bool):
            return obj
        raise TypeError(f"metrics value not JSON-serialisable: {type(obj).__name__}")

    result: dict[str, Any] = convert(value)
    return result
