"""Background jobs: what each kind takes, and the life cycle of a job's row.

A job row is the truth about a job; the task queue only carries its id.  The life cycle::

    queued ──start──▶ running ──finish──▶ done
       │                 ├──fail────────▶ failed     (an error, a dead worker, no heartbeat)
       └──cancel──▶ cancelled ◀──cancel──┘            (running: the task stops at its next check)

Every transition is one conditional ``UPDATE … WHERE status = …``, so two actors racing
(a cancel and a worker starting the job, a sweep and a worker finishing it) can never both
win.  ``progress`` never decreases.  Service functions take a ``Session`` first and commit.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from datetime import datetime, timedelta
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError
from sqlalchemy import case, select, update
from sqlalchemy.orm import Session

from sim.config import scenario_config
from study.errors import NotFound, StudyError
from study.models import JOB_DONE_STATUSES, JOB_KINDS, JOB_STATUSES, Job, Study, utcnow

__all__ = [
    "AgreementParams",
    "DatasetFilter",
    "InvalidJob",
    "JobFinished",
    "ScoreParams",
    "SimulateParams",
    "TrainParams",
    "create_job",
    "fail_job",
    "fail_stale_jobs",
    "fail_worker_jobs",
    "finish_job",
    "get_job",
    "heartbeat",
    "job_params",
    "json_ready",
    "keep_going",
    "list_jobs",
    "mark_cancelled",
    "report_progress",
    "request_cancel",
    "start_job",
]

MAX_MESSAGE = 500  # characters of a progress message kept
MAX_ERROR = 4000  # characters of an error kept (the end of a traceback matters most)


class InvalidJob(StudyError, ValueError):
    """An unknown job kind or parameters it cannot run with (HTTP 422)."""


class JobFinished(StudyError):
    """The job is done or failed: it cannot be cancelled any more (HTTP 409)."""


# --- what each kind takes --------------------------------------------------------------


class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid")


class DatasetFilter(_Params):
    """Which stored decisions a job reads (the export's filters)."""

    study_id: int | None = None
    scenario: str | None = None
    participant_id: int | None = None
    decided_by: Literal["human", "model", "bot"] | None = None
    include_practice: bool = False


class TrainParams(_Params):
    """``learners.training.train`` on the stored decisions (defaults: the paper's)."""

    learner: Literal["rf", "svm", "neat", "all"] = "all"
    regime: Literal["complexification", "simplification", "blended", "all"] = "all"
    population: int = Field(500, ge=2, le=10_000)
    generations: int = Field(150, ge=1, le=1_000_000)
    seed: int = Field(0, ge=0, lt=2**31)
    cv_folds: int = Field(10, ge=2, le=100)
    test_fraction: float = Field(0.3, ge=0.0, le=0.95)
    train_scenarios: list[str] = Field(default_factory=lambda: ["a", "b", "d"], min_length=1)
    ig_threshold: float | None = Field(None, ge=0.0)
    variance: float | None = Field(None, gt=0.0, le=1.0)
    nested: bool = False
    figures: bool = True
    n_jobs: int | None = Field(None, ge=1, le=64, description="default GIVEWAY_TRAIN_JOBS")
    svm_search: Literal["auto", "exhaustive", "halving"] = "auto"
    name: str | None = Field(None, max_length=100, description="label of the trained models")
    dataset: DatasetFilter = Field(default_factory=DatasetFilter)


class ScoreParams(_Params):
    """A registered model's accuracy per scenario on stored decisions (Table 4 layout)."""

    model_id: int
    dataset: DatasetFilter = Field(default_factory=DatasetFilter)


class SimulateParams(_Params):
    """A model drives the robot: scenarios × seeded runs, beside the stored runs' figures.

    ``scenarios`` default to the study's order (or a–d without a study); the worlds use
    the study's crowd overrides, then ``overrides`` on top.
    """

    model_id: int
    study_id: int | None = None
    scenarios: list[str] | None = Field(None, min_length=1)
    runs_per_scenario: int = Field(10, ge=1, le=1000)
    seed: int = Field(0, ge=0, lt=2**31)
    overrides: dict[str, Any] = Field(default_factory=dict)
    compare_stored: bool = True


class AgreementParams(_Params):
    """A model replayed on the exact situations of stored runs: does it choose as they did?"""

    model_id: int
    dataset: DatasetFilter = Field(default_factory=DatasetFilter)
    max_runs: int | None = Field(None, ge=1)


PARAMS: dict[str, type[_Params]] = {
    "train": TrainParams,
    "score": ScoreParams,
    "simulate": SimulateParams,
    "agreement": AgreementParams,
}
assert tuple(PARAMS) == JOB_KINDS


def job_params(kind: str, params: dict[str, Any] | None) -> Any:
    """The validated parameters of a ``kind`` job (defaults filled); :class:`InvalidJob` if bad."""
    if kind not in PARAMS:
        raise InvalidJob(f"job kind must be one of {', '.join(JOB_KINDS)}; got {kind!r}")
    try:
        return PARAMS[kind].model_validate(params or {})
    except ValidationError as error:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in e['loc']) or 'params'}: {e['msg']}" for e in error.errors()
        )
        raise InvalidJob(f"bad {kind} parameters: {problems}") from None


def _check_references(session: Session, params: Any) -> None:
    from study.model_registry import get_model

    model_id = getattr(params, "model_id", None)
    if model_id is not None:
        try:
            get_model(session, model_id=model_id)
        except NotFound as error:
            raise InvalidJob(str(error)) from None
    dataset = getattr(params, "dataset", None)
    study_id = getattr(params, "study_id", None) or getattr(dataset, "study_id", None)
    if study_id is not None and session.get(Study, study_id) is None:
        raise InvalidJob(f"no study {study_id}")
    if isinstance(params, SimulateParams):
        for scenario in params.scenarios or ():
            try:
                scenario_config(scenario, **params.overrides)
            except (KeyError, TypeError, ValueError) as error:
                raise InvalidJob(f"scenario {scenario!r}: {error}") from None


# --- the row's life cycle ---------------------------------------------------------------


def create_job(session: Session, *, kind: str, params: dict[str, Any] | None = None) -> Job:
    """A new queued job; its parameters are validated and stored with defaults filled in."""
    validated = job_params(kind, params)
    _check_references(session, validated)
    job = Job(kind=kind, params=validated.model_dump(mode="json"), status="queued")
    session.add(job)
    session.commit()
    return job


def get_job(session: Session, *, job_id: int) -> Job:
    """The job with ``job_id`` as stored now; :class:`NotFound` if there is none."""
    job = session.get(Job, job_id, populate_existing=True)
    if job is None:
        raise NotFound(f"no job {job_id}")
    return job


def list_jobs(
    session: Session,
    *,
    status: str | None = None,
    kind: str | None = None,
    limit: int = 100,
    before_id: int | None = None,
) -> list[Job]:
    """Jobs newest first; ``before_id`` pages backwards."""
    if status is not None and status not in JOB_STATUSES:
        raise InvalidJob(f"status must be one of {', '.join(JOB_STATUSES)}; got {status!r}")
    query = select(Job).order_by(Job.id.desc()).limit(max(1, min(limit, 1000)))
    if status is not None:
        query = query.where(Job.status == status)
    if kind is not None:
        query = query.where(Job.kind == kind)
    if before_id is not None:
        query = query.where(Job.id < before_id)
    return list(session.scalars(query.execution_options(populate_existing=True)))


def _transition(session: Session, job_id: int, from_statuses: Sequence[str], **values: Any) -> bool:
    changed = session.execute(
        update(Job)
        .where(Job.id == job_id, Job.status.in_(from_statuses))
        .values(**values)
        .execution_options(synchronize_session=False)
    )
    session.commit()
    return bool(changed.rowcount)  # type: ignore[attr-defined]


def start_job(session: Session, *, job_id: int, worker_id: str, worker_pid: int) -> Job | None:
    """Mark a queued job running on this worker; None if it is not queued any more.

    A job is delivered at most once to the work: a second delivery of the same job, or the
    delivery of a job cancelled while it waited, gets None and does nothing.
    """
    now = utcnow()
    started = _transition(
        session,
        job_id,
        ("queued",),
        status="running",
        started_at=now,
        heartbeat_at=now,
        worker_id=worker_id[:200],
        worker_pid=worker_pid,
        message="started",
    )
    return get_job(session, job_id=job_id) if started else None


def report_progress(session: Session, *, job_id: int, fraction: float, message: str) -> bool:
    """Store progress (never lower than before) and a heartbeat; True while the job should go on."""
    fraction = min(max(float(fraction), 0.0), 1.0) if math.isfinite(fraction) else 0.0
    session.execute(
        update(Job)
        .where(Job.id == job_id, Job.status == "running")
        .values(
            progress=case((Job.progress < fraction, fraction), else_=Job.progress),
            message=message[:MAX_MESSAGE],
            heartbeat_at=utcnow(),
        )
        .execution_options(synchronize_session=False)
    )
    session.commit()
    return keep_going(session, job_id=job_id)


def keep_going(session: Session, *, job_id: int) -> bool:
    """False once the job was asked to stop, or is no longer running (failed by a sweep)."""
    row = session.execute(
        select(Job.status, Job.cancel_requested).where(Job.id == job_id)
    ).one_or_none()
    session.commit()  # end the read transaction: the next read sees new commits
    return row is not None and row.status == "running" and not row.cancel_requested


def heartbeat(session: Session, *, job_id: int) -> bool:
    """The worker is alive and still on the job; True while the job is running."""
    return _transition(session, job_id, ("running",), heartbeat_at=utcnow())


def finish_job(session: Session, *, job_id: int, result: dict[str, Any]) -> Job:
    """Store the result of a running job and mark it done (no-op if it is not running)."""
    _transition(
        session,
        job_id,
        ("running",),
        status="done",
        progress=1.0,
        message="done",
        result=json_ready(result),
        finished_at=utcnow(),
    )
    return get_job(session, job_id=job_id)


def fail_job(
    session: Session, *, job_id: int, error: str, result: dict[str, Any] | None = None
) -> Job:
    """Mark a queued or running job failed with the reason (no-op once it has ended)."""
    values: dict[str, Any] = {"status": "failed", "error": _clip(error), "finished_at": utcnow()}
    if result is not None:
        values["result"] = json_ready(result)
    _transition(session, job_id, ("queued", "running"), **values)
    return get_job(session, job_id=job_id)


def request_cancel(session: Session, *, job_id: int) -> Job:
    """Cancel a job: a queued one at once, a running one at its next check.

    Idempotent for a job already cancelled or asked to stop; :class:`JobFinished` for a job
    that is done or failed.  The returned job shows its state at the moment of the request.
    """
    now = utcnow()
    if not _transition(
        session, job_id, ("queued",), status="cancelled", message="cancelled", finished_at=now
    ):
        _transition(session, job_id, ("running",), cancel_requested=True)
    job = get_job(session, job_id=job_id)
    if job.status in ("done", "failed"):
        raise JobFinished(f"job {job_id} is {job.status}; there is nothing to cancel")
    return job


def mark_cancelled(session: Session, *, job_id: int, result: dict[str, Any] | None = None) -> Job:
    """The task stopped on a cancel request: the running job becomes cancelled."""
    job = get_job(session, job_id=job_id)
    values: dict[str, Any] = {
        "status": "cancelled",
        "message": f"cancelled · {job.message}"[:MAX_MESSAGE],
        "finished_at": utcnow(),
    }
    if result is not None:
        values["result"] = json_ready(result)
    _transition(session, job_id, ("running",), **values)
    return get_job(session, job_id=job_id)


def fail_stale_jobs(
    session: Session, *, stale_after_s: float, now: datetime | None = None
) -> list[int]:
    """Fail running jobs whose worker sent no heartbeat for ``stale_after_s``; their ids."""
    now = now or utcnow()
    cutoff = now - timedelta(seconds=stale_after_s)
    stale = session.execute(
        select(Job.id, Job.worker_id, Job.heartbeat_at).where(
            Job.status == "running", Job.heartbeat_at < cutoff
        )
    ).all()
    failed = []
    for job_id, worker_id, beat in stale:
        silent = (now - beat).total_seconds() if beat is not None else stale_after_s
        reason = (
            f"worker {worker_id} stopped responding: no heartbeat for {silent:.0f} s "
            f"(limit {stale_after_s:g} s); it was probably killed or lost"
        )
        values = {"status": "failed", "error": reason, "finished_at": now}
        if _transition(session, job_id, ("running",), **values):
            failed.append(job_id)
    session.commit()
    return failed


def fail_worker_jobs(session: Session, *, worker_id: str, reason: str) -> list[int]:
    """Fail the running jobs of a worker known to be gone (its process exited); their ids."""
    ids = list(
        session.scalars(select(Job.id).where(Job.status == "running", Job.worker_id == worker_id))
    )
    failed = [
        job_id
        for job_id in ids
        if _transition(
            session,
            job_id,
            ("running",),
            status="failed",
            error=_clip(reason),
            finished_at=utcnow(),
        )
    ]
    session.commit()
    return failed


def is_finished(job: Job) -> bool:
    return job.status in JOB_DONE_STATUSES


def _clip(text: str) -> str:
    return text if len(text) <= MAX_ERROR else "…" + text[-(MAX_ERROR - 1) :]


def json_ready(value: Any) -> Any:
    """``value`` as plain JSON: numpy numbers and arrays become numbers and lists, NaN None."""

    def default(obj: Any) -> Any:
        if hasattr(obj, "tolist"):
            return obj.tolist()
        if isinstance(obj, set | frozenset):
            return sorted(obj)
        return str(obj)

    def clean(obj: Any) -> Any:
        if isinstance(obj, float) and not math.isfinite(obj):
            return None
        if isinstance(obj, dict):
            return {str(k): clean(v) for k, v in obj.items()}
        if isinstance(obj, list):
            return [clean(v) for v in obj]
        return obj

    return clean(json.loads(json.dumps(value, default=default)))
