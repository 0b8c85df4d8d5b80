"""A study's data for experimenters: the live monitor, dataset statistics, export, dictionary.

``GET /api/studies/{id}/export?format=…`` streams the export (``study.export_formats``)
in constant memory, with the export's filters; the other routes answer JSON.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, HTTPException, Query, Request
from fastapi.responses import StreamingResponse
from pydantic import BaseModel, Field

from server.auth import StudyDep, require_reader
from server.deps import MAX_ROW_ID, SessionDep, session_factory
from server.http_errors import answer_errors, error_detail
from server.live_view import monitor_rows
from study.dataset_stats import dataset_stats
from study.dictionary import dictionary_json
from study.export_formats import FILE_SUFFIXES, FORMATS, MEDIA_TYPES, stream_decisions
from study.models import DECIDED_BY
from study.monitor import study_progress

router = APIRouter(tags=["data"], dependencies=[Depends(require_reader)])


class Filters(BaseModel):
    """The export's filters (besides the study): all optional."""

    scenario: str | None = Field(default=None, max_length=64)
    participant: int | None = Field(default=None, ge=0, le=MAX_ROW_ID, description="participant id")
    decided_by: str | None = Field(default=None, description=" / ".join(DECIDED_BY))
    include_practice: bool = False

    def service_kwargs(self, study_id: int) -> dict[str, Any]:
        if self.decided_by is not None and self.decided_by not in DECIDED_BY:
            raise HTTPException(
                422, error_detail("invalid_filter", f"decided_by is one of {DECIDED_BY}")
            )
        return {
            "study_id": study_id,
            "scenario": self.scenario,
            "participant_id": self.participant,
            "decided_by": self.decided_by,
            "include_practice": self.include_practice,
        }


FiltersDep = Annotated[Filters, Query()]


@router.get("/api/studies/{study_id}/monitor")
def monitor(record: StudyDep, request: Request, session: SessionDep) -> Any:
    """Every participant: progress, current run and game, decisions, session state."""
    with answer_errors():
        people = study_progress(session, study_id=record.id)
    registry = getattr(request.app.state, "registry", None)
    return {"study_id": record.id, "participants": monitor_rows(people, registry)}


@router.get("/api/studies/{study_id}/stats")
def stats(record: StudyDep, filters: FiltersDep, session: SessionDep) -> dict[str, Any]:
    """Rows per scenario and participant, C/D balance, the humans' reaction times."""
    return dataset_stats(session, **filters.service_kwargs(record.id))


@router.get(
    "/api/studies/{study_id}/export",
    response_class=StreamingResponse,
    responses={200: {"content": {t.split(";")[0]: {} for t in MEDIA_TYPES.values()}}},
)
def export(
    record: StudyDep,
    filters: FiltersDep,
    request: Request,
    session: SessionDep,
    format: str = Query("csv", description=" / ".join(FORMATS)),
) -> StreamingResponse:
    """The study's decisions as CSV, JSON Lines, Parquet or ARFF, streamed."""
    if format not in FORMATS:
        raise HTTPException(422, error_detail("invalid_format", f"format is one of {FORMATS}"))
    kwargs = filters.service_kwargs(record.id)
    study_id = record.id
    factory = session_factory(request)

    def chunks() -> Any:
        with factory() as own:  # the request's session is closed before the body streams
            yield from stream_decisions(own, format, **kwargs)

    name = f"study-{study_id}-decisions{FILE_SUFFIXES[format]}"
    return StreamingResponse(
        chunks(),
        media_type=MEDIA_TYPES[format],
        headers={"Content-Disposition": f'attachment; filename="{name}"'},
    )


@router.get("/api/dictionary")
def dictionary() -> dict[str, Any]:
    """Each exported column's kind, type, unit and meaning."""
    return dictionary_json()
