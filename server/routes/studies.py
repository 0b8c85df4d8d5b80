"""The experimenters' study API: list, create, edit, close; participant links; condition.

Thin: the services are ``study.studies``, ``study.study_edits``, ``study.participants``,
``study.open_links`` and ``study.conditions``.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request
from pydantic import BaseModel, Field
from sqlalchemy import func, select

import study
from server.auth import ActorDep, JobAdminUserDep, ReaderDep, StudyManagerDep, forbidden
from server.deps import MAX_ROW_ID, RowId, SessionDep, SettingsDep
from server.http_errors import answer_errors
from server.settings import Settings
from study.accounts import can_read_study
from study.conditions import set_condition
from study.models import Participant, Study
from study.open_links import close_open_link, create_open_link
from study.study_edits import update_study

router = APIRouter(prefix="/api/studies", tags=["studies"])

Overrides = dict[str, dict[str, Any]]


class StudyBody(BaseModel):
    name: str = Field(min_length=1, max_length=200)
    scenarios: list[str] = Field(min_length=1, max_length=50)
    runs_per_scenario: int = Field(default=1, ge=1, le=100)
    practice: bool = True
    practice_scenario: str | None = Field(default=None, max_length=64)
    instructions: str = Field(default="", max_length=50_000)
    consent_text: str = Field(default="", max_length=50_000)
    crowd_overrides: Overrides = Field(default_factory=dict)
    panel_param: str = Field(default="label", max_length=64, description="open link's id param")
    completion_url: str | None = Field(default=None, max_length=2000, description="with {code}")
    return_url: str | None = Field(default=None, max_length=2000)
    idle_reminder_s: int = Field(default=30, ge=0, le=3600, description="0: no reminder")


class StudyEdit(BaseModel):
    """Only the fields given change."""

    name: str | None = Field(default=None, min_length=1, max_length=200)
    scenarios: list[str] | None = Field(default=None, min_length=1, max_length=50)
    runs_per_scenario: int | None = Field(default=None, ge=1, le=100)
    practice: bool | None = None
    practice_scenario: str | None = Field(default=None, max_length=64, description='"": first')
    instructions: str | None = Field(default=None, max_length=50_000)
    consent_text: str | None = Field(default=None, max_length=50_000)
    crowd_overrides: Overrides | None = None
    panel_param: str | None = Field(default=None, max_length=64)
    completion_url: str | None = Field(default=None, max_length=2000, description='"": none')
    return_url: str | None = Field(default=None, max_length=2000, description='"": none')
    idle_reminder_s: int | None = Field(default=None, ge=0, le=3600)


class LinksBody(BaseModel):
    n: int = Field(default=1, ge=1, le=1000, description="how many single-use links")
    labels: list[str | None] | None = Field(default=None, description="one per link, or none")


class ConditionBody(BaseModel):
    decider: str = Field(description="human, or model (the robot decides by itself)")
    model_id: int | None = Field(
        default=None, ge=0, le=MAX_ROW_ID, description="None: the active model"
    )
    allow_override: bool = Field(default=False, description="the participant may override")


def base_url(request: Request, settings: Settings) -> str:
    """Where participants reach the app: the configured public URL, else this request's."""
    return settings.public_url.rstrip("/") if settings.public_url else str(request.base_url)[:-1]


def study_json(record: Study, participants: int | None = None) -> dict[str, Any]:
    return {
        "id": record.id,
        "name": record.name,
        "scenario_order": record.scenario_order,
        "runs_per_scenario": record.runs_per_scenario,
        "practice": record.practice,
        "practice_scenario": record.practice_scenario,
        "instructions": record.instructions,
        "consent_text": record.consent_text,
        "crowd_overrides": record.crowd_overrides,
        "status": record.status,
        "created_at": record.created_at,
        "has_open_link": record.open_token_hash is not None,
        "decider": record.decider,
        "decider_model_id": record.decider_model_id,
        "allow_override": record.allow_override,
        "panel_param": record.panel_param,
        "completion_url": record.completion_url,
        "return_url": record.return_url,
        "idle_reminder_s": record.idle_reminder_s,
        "participants": participants,
    }


@router.get("")
def studies(session: SessionDep, user: ReaderDep) -> dict[str, Any]:
    counts = dict(
        session.execute(
            select(Participant.study_id, func.count()).group_by(Participant.study_id)
        ).all()
    )
    return {"studies": [study_json(s, counts.get(s.id, 0)) for s in study.list_studies(session)]}


@router.post("", status_code=201)
def create(body: StudyBody, session: SessionDep, user: StudyManagerDep) -> dict[str, Any]:
    with answer_errors():
        made = study.create_study(
            session,
            name=body.name,
            scenarios=body.scenarios,
            runs_per_scenario=body.runs_per_scenario,
            practice=body.practice,
            practice_scenario=body.practice_scenario or None,
            instructions=body.instructions,
            consent_text=body.consent_text,
            crowd_overrides=body.crowd_overrides,
            panel_param=body.panel_param,
            completion_url=body.completion_url,
            return_url=body.return_url,
            idle_reminder_s=body.idle_reminder_s,
        )
    return study_json(made, 0)


@router.get("/{study_id}")
def one(study_id: RowId, session: SessionDep, actor: ActorDep) -> dict[str, Any]:
    """A study; a participant may read their own study's description only."""
    if not can_read_study(actor, study_id):
        raise forbidden("not your study")
    with answer_errors():
        return study_json(study.get_study(session, study_id=study_id))


@router.put("/{study_id}")
def edit(
    study_id: RowId, body: StudyEdit, session: SessionDep, user: StudyManagerDep
) -> dict[str, Any]:
    with answer_errors():
        return study_json(update_study(session, study_id=study_id, **body.model_dump()))


@router.post("/{study_id}/close")
def close(study_id: RowId, session: SessionDep, user: StudyManagerDep) -> dict[str, Any]:
    """No new participants (links and the open link stop admitting newcomers)."""
    with answer_errors():
        return study_json(study.set_study_status(session, study_id=study_id, status="closed"))


@router.post("/{study_id}/reopen")
def reopen(study_id: RowId, session: SessionDep, user: StudyManagerDep) -> dict[str, Any]:
    with answer_errors():
        return study_json(study.set_study_status(session, study_id=study_id, status="open"))


@router.post("/{study_id}/links", status_code=201)
def links(
    study_id: RowId,
    body: LinksBody,
    request: Request,
    session: SessionDep,
    settings: SettingsDep,
    user: StudyManagerDep,
) -> dict[str, Any]:
    """N new single-use participant links, shown this once (only their hashes are kept)."""
    base = base_url(request, settings)
    with answer_errors():
        made = study.create_participants(
            session, study_id=study_id, n=body.n, external_labels=body.labels
        )
    return {
        "links": [
            {"participant_id": p.id, "label": p.external_label, "url": f"{base}/p/{token}"}
            for p, token in made
        ]
    }


@router.post("/{study_id}/open-link", status_code=201)
def open_link(
    study_id: RowId, request: Request, session: SessionDep, settings: SettingsDep,
    user: StudyManagerDep,
) -> dict[str, str]:  # fmt: skip
    """A new open link (the previous one stops working); add ``?label=…`` per visitor."""
    with answer_errors():
        token = create_open_link(session, study_id=study_id)
    url = f"{base_url(request, settings)}/o/{token}"
    return {"url": url, "example": f"{url}?label=PANEL-ID"}


@router.delete("/{study_id}/open-link")
def remove_open_link(study_id: RowId, session: SessionDep, user: StudyManagerDep) -> dict[str, Any]:
    with answer_errors():
        return study_json(close_open_link(session, study_id=study_id))


@router.put("/{study_id}/condition")
def condition(
    study_id: RowId, body: ConditionBody, session: SessionDep, user: JobAdminUserDep
) -> dict[str, Any]:
    """Who decides: the participant, or a model while the participant watches (admins)."""
    with answer_errors():
        made = set_condition(
            session,
            study_id=study_id,
            decider=body.decider,
            model_id=body.model_id,
            allow_override=body.allow_override,
        )
    return study_json(made)
