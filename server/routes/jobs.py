"""The admins' JSON API: start, watch and cancel jobs; list and activate trained models.

Thin: the logic is in ``study.jobs``, ``study.queue`` and ``study.model_registry``.  The
admin pages poll ``GET /api/jobs/{id}`` for live progress (docs/jobs.md).
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Depends, HTTPException, Query
from pydantic import BaseModel, Field

from server.auth import require_jobs_permission
from server.deps import MAX_ROW_ID, JobQueueDep, RowId, SessionDep
from server.http_errors import error_detail
from study.errors import NotFound
from study.jobs import InvalidJob, JobFinished, get_job, list_jobs, request_cancel
from study.model_registry import activate_model, get_model, list_models
from study.models import JOB_KINDS, JOB_STATUSES, Job, TrainedModel
from study.queue import QueueUnavailable

router = APIRouter(prefix="/api", tags=["jobs"], dependencies=[Depends(require_jobs_permission)])


class JobRequest(BaseModel):
    kind: str = Field(description=f"one of {', '.join(JOB_KINDS)}")
    params: dict[str, Any] = Field(default_factory=dict, description="see docs/jobs.md")


def job_json(job: Job, *, full: bool = True) -> dict[str, Any]:
    """A job as the API shows it; the list leaves the (large) result out."""
    out: dict[str, Any] = {
        "id": job.id,
        "kind": job.kind,
        "status": job.status,
        "progress": job.progress,
        "message": job.message,
        "error": job.error,
        "cancel_requested": job.cancel_requested,
        "params": job.params,
        "worker": job.worker_id,
        "heartbeat_at": job.heartbeat_at,
        "created_at": job.created_at,
        "started_at": job.started_at,
        "finished_at": job.finished_at,
    }
    if full:
        out["result"] = job.result
    return out


def model_json(model: TrainedModel) -> dict[str, Any]:
    return {
        "id": model.id,
        "name": model.name,
        "learner": model.learner,
        "active": model.active,
        "metrics": model.metrics,
        "dataset_fingerprint": model.dataset_fingerprint,
        "details": model.details,
        "artifact_path": model.artifact_path,
        "job_id": model.job_id,
        "created_at": model.created_at,
    }


def _not_found(error: NotFound) -> HTTPException:
    return HTTPException(404, error_detail("not_found", str(error)))


@router.post("/jobs", status_code=201)
def submit_job(body: JobRequest, session: SessionDep, queue: JobQueueDep) -> dict[str, Any]:
    """Queue a job; 422 for bad parameters, 503 when the queue's broker is down."""
    try:
        job = queue.submit(session, kind=body.kind, params=body.params)
    except InvalidJob as error:
        raise HTTPException(422, error_detail("invalid_job", str(error))) from None
    except QueueUnavailable as error:
        raise HTTPException(503, error_detail("queue_unavailable", str(error))) from None
    return job_json(job)


@router.get("/jobs")
def jobs(
    session: SessionDep,
    status: str | None = Query(None, description=" / ".join(JOB_STATUSES)),
    kind: str | None = Query(None, description=" / ".join(JOB_KINDS)),
    limit: int = Query(100, ge=1, le=1000),
    before: int | None = Query(
        None, ge=0, le=MAX_ROW_ID, description="only jobs with a smaller id (paging)"
    ),
) -> dict[str, Any]:
    """Jobs, newest first, without their results."""
    try:
        found = list_jobs(session, status=status, kind=kind, limit=limit, before_id=before)
    except InvalidJob as error:
        raise HTTPException(422, error_detail("invalid_filter", str(error))) from None
    return {"jobs": [job_json(job, full=False) for job in found]}


@router.get("/jobs/{job_id}")
def job(job_id: RowId, session: SessionDep) -> dict[str, Any]:
    try:
        return job_json(get_job(session, job_id=job_id))
    except NotFound as error:
        raise _not_found(error) from None


@router.post("/jobs/{job_id}/cancel")
def cancel_job(job_id: RowId, session: SessionDep) -> dict[str, Any]:
    """A queued job is cancelled at once, a running one at its next check; 409 once ended."""
    try:
        return job_json(request_cancel(session, job_id=job_id))
    except NotFound as error:
        raise _not_found(error) from None
    except JobFinished as error:
        raise HTTPException(409, error_detail("job_finished", str(error))) from None


@router.get("/models")
def models(session: SessionDep, learner: str | None = None) -> dict[str, Any]:
    """Trained models, newest first."""
    return {"models": [model_json(m) for m in list_models(session, learner=learner)]}


@router.get("/models/{model_id}")
def model(model_id: RowId, session: SessionDep) -> dict[str, Any]:
    try:
        return model_json(get_model(session, model_id=model_id))
    except NotFound as error:
        raise _not_found(error) from None


@router.post("/models/{model_id}/activate")
def activate(model_id: RowId, session: SessionDep) -> dict[str, Any]:
    """Make this the one active model (any other one is deactivated)."""
    try:
        return model_json(activate_model(session, model_id=model_id))
    except NotFound as error:
        raise _not_found(error) from None
