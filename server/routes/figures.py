"""A train job's figures (SVG/PNG) from its report directory, for the results page (admins).

Only plain names like ``rf_oob.svg`` are served, from the job's own ``figures`` directory;
the resolved path must stay inside it (no traversal, no symlinks out).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from fastapi import APIRouter, Depends, HTTPException
from fastapi.responses import FileResponse

from server.auth import require_jobs_permission
from server.deps import RowId, SessionDep
from server.http_errors import answer_errors, error_detail
from study.jobs import get_job
from study.models import Job

router = APIRouter(
    prefix="/api/jobs", tags=["jobs"], dependencies=[Depends(require_jobs_permission)]
)

FIGURE_NAME = re.compile(r"[a-z0-9_]{1,64}\.(svg|png)")
MEDIA = {"svg": "image/svg+xml", "png": "image/png"}
# An SVG opened on its own must not run anything.
SVG_HEADERS = {"Content-Security-Policy": "default-src 'none'; style-src 'unsafe-inline'"}


def figures_dir(job: Job) -> Path | None:
    """Where the job's report put its figures (None for other jobs or none yet)."""
    result = job.result or {}
    if job.kind != "train" or not result.get("figures_dir"):
        return None
    return Path(str(result["figures_dir"])).resolve()


def _inside(path: Path, directory: Path) -> bool:
    """A figure file whose real path is inside ``directory`` (no symlink out of it)."""
    return (
        FIGURE_NAME.fullmatch(path.name) is not None
        and path.resolve().is_relative_to(directory)
        and path.resolve().is_file()
    )


def _job(session: Any, job_id: int) -> Job:
    with answer_errors():
        return get_job(session, job_id=job_id)


@router.get("/{job_id}/figures")
def figure_names(job_id: RowId, session: SessionDep) -> dict[str, Any]:
    """The figure files the job wrote (``name.svg`` / ``name.png``)."""
    directory = figures_dir(_job(session, job_id))
    if directory is None or not directory.is_dir():
        return {"figures": []}
    return {"figures": sorted(p.name for p in directory.iterdir() if _inside(p, directory))}


@router.get(
    "/{job_id}/figures/{name}",
    response_class=FileResponse,
    responses={200: {"content": {"image/svg+xml": {}, "image/png": {}}}},
)
def figure(job_id: RowId, name: str, session: SessionDep) -> FileResponse:
    missing = HTTPException(404, error_detail("not_found", f"job {job_id} has no figure {name}"))
    match = FIGURE_NAME.fullmatch(name)
    directory = figures_dir(_job(session, job_id))
    if match is None or directory is None:
        raise missing
    path = directory / name
    if not _inside(path, directory):
        raise missing
    kind = match.group(1)
    headers = SVG_HEADERS if kind == "svg" else {}
    return FileResponse(path, media_type=MEDIA[kind], headers=headers)
