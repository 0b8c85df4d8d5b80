"""Studies, participants, runs and decisions, stored with SQLAlchemy (no web here).

Service functions take a ``Session`` first and keyword-only arguments after it; those that
change something commit before they return.  Errors are in :mod:`study.errors`.
"""

from __future__ import annotations

from study.db import (
    database_url,
    downgrade,
    make_engine,
    make_session_factory,
    upgrade,
)
from study.decisions import get_decision, list_decisions, record_decision
from study.errors import (
    DecisionConflict,
    InvalidDecision,
    InvalidStudy,
    NotFound,
    NotPending,
    RunFinished,
    StudyClosed,
    StudyError,
    WrongGame,
)
from study.export import EXPORT_COLUMNS, decision_rows, write_csv
from study.models import Decision, MicroConflict, Participant, Run, Study
from study.participants import (
    create_participants,
    get_participant,
    hash_token,
    participant_for_token,
    record_consent,
    touch_participant,
)
from study.plan import (
    PlannedRun,
    abort_run,
    current_run,
    finish_run,
    get_run,
    participant_runs,
    progress,
    run_moves,
    run_plan,
    run_seed,
    start_run,
)
from study.runs import LiveRun
from study.studies import create_study, get_study, list_studies, set_study_status

__all__ = [
    "EXPORT_COLUMNS",
    "Decision",
    "DecisionConflict",
    "InvalidDecision",
    "InvalidStudy",
    "LiveRun",
    "MicroConflict",
    "NotFound",
    "NotPending",
    "Participant",
    "PlannedRun",
    "Run",
    "RunFinished",
    "Study",
    "StudyClosed",
    "StudyError",
    "WrongGame",
    "abort_run",
    "create_participants",
    "create_study",
    "current_run",
    "database_url",
    "decision_rows",
    "downgrade",
    "finish_run",
    "get_decision",
    "get_participant",
    "get_run",
    "get_study",
    "hash_token",
    "list_decisions",
    "list_studies",
    "make_engine",
    "make_session_factory",
    "participant_for_token",
    "participant_runs",
    "progress",
    "record_consent",
    "record_decision",
    "run_moves",
    "run_plan",
    "run_seed",
    "set_study_status",
    "start_run",
    "touch_participant",
    "upgrade",
    "write_csv",
]
