"""What the live monitor shows of a study, from the database: each participant's progress.

The server adds what only it knows (which runs have a connection, which game waits) and
classifies idle and dropped sessions (``server.live_view``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from datetime import datetime
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from study.models import RUN_DONE_STATUSES, Decision, Participant, Run
from study.studies import get_study

__all__ = ["ParticipantProgress", "RunProgress", "study_progress"]


@dataclass
class RunProgress:
    id: int
    position: int
    scenario: str
    practice: bool
    status: str
    decisions: int
    started_at: datetime | None
    finished_at: datetime | None
    outcome: str | None


@dataclass
class ParticipantProgress:
    id: int
    label: str | None
    created_at: datetime
    consented_at: datetime | None
    last_seen_at: datetime | None
    completion_code: str | None
    planned_runs: int = 0  # the study's plan, for participants whose runs are not made yet
    decisions: int = 0
    last_decision_at: datetime | None = None
    runs: list[RunProgress] = field(default_factory=list)

    @property
    def current_run(self) -> RunProgress | None:
        """The first run neither finished nor aborted (None before the plan or when done)."""
        return next((r for r in self.runs if r.status not in RUN_DONE_STATUSES), None)

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        current = self.current_run
        out["current_run"] = None if current is None else asdict(current)
        out["runs_done"] = sum(r.status in RUN_DONE_STATUSES for r in self.runs)
        out["runs_total"] = len(self.runs) or self.planned_runs
        return out


def study_progress(session: Session, *, study_id: int) -> list[ParticipantProgress]:
    """Every participant of the study with their runs and decision counts, oldest first."""
    study = get_study(session, study_id=study_id)
    planned = int(study.practice) + len(study.scenario_order) * study.runs_per_scenario
    people = {
        p.id: ParticipantProgress(
            id=p.id,
            label=p.external_label,
            created_at=p.created_at,
            consented_at=p.consented_at,
            last_seen_at=p.last_seen_at,
            completion_code=p.completion_code,
            planned_runs=planned,
        )
        for p in session.scalars(
            select(Participant).where(Participant.study_id == study_id).order_by(Participant.id)
        )
    }
    counts = {
        run_id: (int(n), last)
        for run_id, n, last in session.execute(
            select(Decision.run_id, func.count(), func.max(Decision.created_at))
            .join(Run, Run.id == Decision.run_id)
            .where(Run.study_id == study_id)
            .group_by(Decision.run_id)
        )
    }
    runs = session.scalars(
        select(Run).where(Run.study_id == study_id).order_by(Run.participant_id, Run.position)
    )
    for run in runs:
        person = people.get(run.participant_id)
        if person is None:
            continue
        n, last = counts.get(run.id, (0, None))
        person.runs.append(
            RunProgress(
                id=run.id,
                position=run.position,
                scenario=run.scenario,
                practice=run.is_practice,
                status=run.status,
                decisions=n,
                started_at=run.started_at,
                finished_at=run.finished_at,
                outcome=run.outcome,
            )
        )
        person.decisions += n
        if last is not None and (person.last_decision_at is None or last > person.last_decision_at):
            person.last_decision_at = last
    return list(people.values())
