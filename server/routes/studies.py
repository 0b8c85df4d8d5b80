"""The experimenters' study API: list, create, edit, close; participant links; condition.

Thin: the services are ``study.studies``, ``study.study_edits``, ``study.participants``,
``study.open_links`` and ``study.conditions``.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Request
from pydantic import BaseModel, Field

import study
from server.auth import (
    AccountAdminDep,
    JobAdminDep,
    ReaderDep,
    StudyDep,
    StudyManagerDep,
    StudyReaderDep,
)
from server.deps import MAX_ROW_ID, RowId, SessionDep, SettingsDep
from server.http_errors import answer_errors
from server.settings import Settings
from study.conditions import set_condition
from study.models import Study, User
from study.open_links import close_open_link, create_open_link, release_label
from study.ownership import (
    add_collaborator,
    collaborators,
    remove_collaborator,
    studies_for,
    study_owner,
)
from study.participants import MAX_LABEL_LENGTH, participant_counts, set_participant_cap
from study.study_edits import update_study

router = APIRouter(prefix="/api/studies", tags=["studies"])

Overrides = dict[str, dict[str, Any]]
Label = Annotated[str | None, Field(max_length=MAX_LABEL_LENGTH)]


class StudyBody(BaseModel):
    name: str = Field(min_length=1, max_length=200)
    scenarios: list[str] = Field(min_length=1, max_length=50)
    runs_per_scenario: int = Field(default=1, ge=1, le=100)
    practice: bool = True
    practice_scenario: str | None = Field(default=None, max_length=64)
    instructions: str = Field(default="", max_length=50_000)
    consent_text: str = Field(default="", max_length=50_000)
    crowd_overrides: Overrides = Field(default_factory=dict)
    max_participants: int | None = Field(default=None, ge=1, le=1_000_000, description="a cap")
    panel_param: str = Field(default="label", max_length=64, description="open link's id param")
    completion_url: str | None = Field(default=None, max_length=2000, description="{code}, {label}")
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
    max_participants: int | None = Field(default=None, ge=0, le=1_000_000, description="0: none")
    panel_param: str | None = Field(default=None, max_length=64)
    completion_url: str | None = Field(default=None, max_length=2000, description='"": none')
    return_url: str | None = Field(default=None, max_length=2000, description='"": none')
    idle_reminder_s: int | None = Field(default=None, ge=0, le=3600)


class LinksBody(BaseModel):
    n: int = Field(default=1, ge=1, le=1000, description="how many single-use links")
    labels: list[Label] | None = Field(
        default=None, max_length=1000, description="one per link, or none (plain text)"
    )


class BotLinksBody(BaseModel):
    n: int = Field(default=1, ge=1, le=1000, description="how many bot participants")
    operator: str = Field(
        default="bot", min_length=1, max_length=40, pattern=r"^[A-Za-z0-9_.:-]+$",
        description="put in the bots' labels (bot-<operator>-<n>)",
    )  # fmt: skip


class CollaboratorBody(BaseModel):
    email: str = Field(min_length=3, max_length=320)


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
        "owner_id": record.owner_id,
        "max_participants": record.max_participants,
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
    """The studies the user owns or that are shared with them (admins: all)."""
    counts = participant_counts(session)
    mine = studies_for(session, user=user)
    return {"studies": [study_json(s, counts.get(s.id, 0)) for s in mine]}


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
            owner_id=user.id,
            max_participants=body.max_participants,
        )
    return study_json(made, 0)


@router.get("/{study_id}")
def one(study_id: RowId, session: SessionDep, actor: StudyReaderDep) -> dict[str, Any]:
    """A study; a participant may read their own study's description only."""
    with answer_errors():
        return study_json(study.get_study(session, study_id=study_id))


@router.put("/{study_id}")
def edit(record: StudyDep, body: StudyEdit, session: SessionDep) -> dict[str, Any]:
    changes = body.model_dump(exclude={"max_participants"})
    with answer_errors():
        if body.max_participants is not None:
            set_participant_cap(session, study_id=record.id, max_participants=body.max_participants)
        return study_json(update_study(session, study_id=record.id, **changes))


@router.post("/{study_id}/close")
def close(record: StudyDep, session: SessionDep) -> dict[str, Any]:
    """No new participants (links and the open link stop admitting newcomers)."""
    with answer_errors():
        return study_json(study.set_study_status(session, study_id=record.id, status="closed"))


@router.post("/{study_id}/reopen")
def reopen(record: StudyDep, session: SessionDep) -> dict[str, Any]:
    with answer_errors():
        return study_json(study.set_study_status(session, study_id=record.id, status="open"))


def links_json(made: list[tuple[Any, str]], base: str) -> dict[str, Any]:
    return {
        "links": [
            {"participant_id": p.id, "label": p.external_label, "url": f"{base}/p/{token}"}
            for p, token in made
        ]
    }


@router.post("/{study_id}/links", status_code=201)
def links(
    record: StudyDep, body: LinksBody, request: Request, session: SessionDep,
    settings: SettingsDep,
) -> dict[str, Any]:  # fmt: skip
    """N new single-use participant links, shown this once (only their hashes are kept).

    Labels are plain text (a panel ID): a label never makes a bot (see ``/bots``).
    """
    with answer_errors():
        made = study.create_participants(
            session, study_id=record.id, n=body.n, external_labels=body.labels
        )
    return links_json(made, base_url(request, settings))


@router.post("/{study_id}/bots", status_code=201)
def bot_links(
    record: StudyDep, body: BotLinksBody, request: Request, session: SessionDep,
    settings: SettingsDep, admin: AccountAdminDep,
) -> dict[str, Any]:  # fmt: skip
    """N bot participants (admins only; ``giveway bots`` does this from the CLI): their
    decisions are stored as ``decided_by="bot"`` and their operator sees the payoffs."""
    labels = [f"bot-{body.operator}-{i}" for i in range(body.n)]
    with answer_errors():
        made = study.create_participants(
            session, study_id=record.id, n=body.n, external_labels=labels, is_bot=True
        )
    return links_json(made, base_url(request, settings))


@router.post("/{study_id}/open-link", status_code=201)
def open_link(
    record: StudyDep, request: Request, session: SessionDep, settings: SettingsDep
) -> dict[str, str]:
    """A new open link (the previous one stops working); add ``?label=…`` per visitor."""
    with answer_errors():
        token = create_open_link(session, study_id=record.id)
    url = f"{base_url(request, settings)}/o/{token}"
    return {"url": url, "example": f"{url}?{record.panel_param}=PANEL-ID"}


@router.delete("/{study_id}/open-link")
def remove_open_link(record: StudyDep, session: SessionDep) -> dict[str, Any]:
    with answer_errors():
        return study_json(close_open_link(session, study_id=record.id))


@router.post("/{study_id}/participants/{participant_id}/release")
def release(record: StudyDep, participant_id: RowId, session: SessionDep) -> dict[str, Any]:
    """Let the next open-link visit with this participant's label take them over (for
    someone who lost their browser; their current link works until then)."""
    with answer_errors():
        released = release_label(session, study_id=record.id, participant_id=participant_id)
    return {"participant_id": released.id, "label": released.external_label, "released": True}


def user_summary(user: User) -> dict[str, Any]:
    return {"id": user.id, "email": user.email, "role": user.role}


@router.get("/{study_id}/collaborators")
def list_collaborators(record: StudyDep, session: SessionDep) -> dict[str, Any]:
    """The owner and the users the study is shared with."""
    owner = study_owner(session, study=record)
    shared = collaborators(session, study_id=record.id)
    return {
        "owner": None if owner is None else user_summary(owner),
        "collaborators": [user_summary(u) for u in shared],
    }


@router.post("/{study_id}/collaborators", status_code=201)
def share(
    record: StudyDep, body: CollaboratorBody, session: SessionDep, user: ReaderDep
) -> dict[str, Any]:
    """Share the study with another user, by email (the owner or an admin)."""
    with answer_errors():
        added = add_collaborator(session, study_id=record.id, email=body.email, by=user)
    return user_summary(added)


@router.delete("/{study_id}/collaborators/{user_id}")
def unshare(
    record: StudyDep, user_id: RowId, session: SessionDep, user: ReaderDep
) -> dict[str, bool]:
    """Stop sharing the study with that user (the owner or an admin)."""
    with answer_errors():
        remove_collaborator(session, study_id=record.id, user_id=user_id, by=user)
    return {"removed": True}


@router.put("/{study_id}/condition")
def condition(
    record: StudyDep, body: ConditionBody, session: SessionDep, user: JobAdminDep
) -> dict[str, Any]:
    """Who decides: the participant, or a model while the participant watches (admins)."""
    with answer_errors():
        made = set_condition(
            session,
            study_id=record.id,
            decider=body.decider,
            model_id=body.model_id,
            allow_override=body.allow_override,
        )
    return study_json(made)
