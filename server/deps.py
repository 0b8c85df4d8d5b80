"""FastAPI dependencies as ``Annotated`` aliases: settings, sessions, participants, jobs."""

from __future__ import annotations

import re
import threading
from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, HTTPException, Path, Request
from sqlalchemy.orm import Session, sessionmaker

import study
from server.settings import Settings, get_settings
from study.models import Participant, User
from study.queue import JobQueue

# study.participants.new_token() makes 32 URL-safe characters; accept a little latitude.
TOKEN_RE = re.compile(r"[A-Za-z0-9_-]{16,128}")
BOT_LABEL_PREFIX = "bot-"  # participants created by `giveway bots` (see docs/protocol.md)

SettingsDep = Annotated[Settings, Depends(get_settings)]


def token_is_well_formed(token: str) -> bool:
    return TOKEN_RE.fullmatch(token) is not None


def is_bot(participant: Participant) -> bool:
    """A bot participant: its decisions are stored as ``decided_by="bot"``; it may speed up."""
    return (participant.external_label or "").startswith(BOT_LABEL_PREFIX)


def session_factory(request: Request) -> sessionmaker[Session]:
    factory: sessionmaker[Session] = request.app.state.session_factory
    return factory


def get_db(request: Request) -> Iterator[Session]:
    with session_factory(request)() as session:
        yield session


SessionDep = Annotated[Session, Depends(get_db)]


def error_detail(code: str, message: str) -> dict[str, str]:
    return {"code": code, "message": message}


def get_participant(token: str, session: SessionDep) -> Participant:
    """The participant of the link token in the path; 400 if malformed, 404 if unknown."""
    if not token_is_well_formed(token):
        raise HTTPException(400, error_detail("malformed_token", "this is not a participant link"))
    participant = study.participant_for_token(session, token=token)
    if participant is None:
        raise HTTPException(404, error_detail("unknown_token", "no participant has this link"))
    return participant


ParticipantDep = Annotated[Participant, Depends(get_participant)]


# --- jobs and models (admins) -------------------------------------------------------------


def get_job_queue(request: Request) -> JobQueue:
    """The app's job queue, made from its settings on first use."""
    state = request.app.state
    queue: JobQueue | None = getattr(state, "job_queue", None)
    if queue is None:
        with _queue_lock:
            queue = getattr(state, "job_queue", None)
            if queue is None:
                from server.consumer import job_queue

                queue = state.job_queue = job_queue(state.settings)
    return queue


_queue_lock = threading.Lock()
JobQueueDep = Annotated[JobQueue, Depends(get_job_queue)]


def require_job_admin(request: Request, session: SessionDep) -> User:
    """The user behind the request, if allowed to run jobs and activate models.

    The one place the jobs API is guarded: an API token (``Authorization: Bearer``) or a
    logged-in browser session (with its CSRF token on state-changing requests) of a user
    holding ``manage_jobs`` (admins); 401 without one, 403 for anyone else
    (``server.auth``).
    """
    from server.auth import require_jobs_permission

    return require_jobs_permission(request, session)


JobAdminDep = Annotated[User, Depends(require_job_admin)]


# A row id in a path or query: the columns are 32-bit integers on PostgreSQL, and larger
# numbers would reach the database driver as an overflow (a 500) rather than a 404.
MAX_ROW_ID = 2**31 - 1
RowId = Annotated[int, Path(ge=0, le=MAX_ROW_ID, description="a row id")]
