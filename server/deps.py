"""FastAPI dependencies as ``Annotated`` aliases: settings, sessions, participants, jobs."""

from __future__ import annotations

import re
import threading
from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, HTTPException, Path, Request
from sqlalchemy.orm import Session, sessionmaker

import study
from server.http_errors import error_detail
from server.settings import Settings, get_settings
from study.models import Participant
from study.queue import JobQueue

# study.participants.new_token() makes 32 URL-safe characters; accept a little latitude.
TOKEN_RE = re.compile(r"[A-Za-z0-9_-]{16,128}")

SettingsDep = Annotated[Settings, Depends(get_settings)]


def token_is_well_formed(token: str) -> bool:
    return TOKEN_RE.fullmatch(token) is not None


def is_bot(participant: Participant) -> bool:
    """A bot participant (``participants.is_bot``, set only by the CLI or an admin): its
    decisions are stored as ``decided_by="bot"``; it may speed up."""
    return participant.is_bot


def session_factory(request: Request) -> sessionmaker[Session]:
    factory: sessionmaker[Session] = request.app.state.session_factory
    return factory


def get_db(request: Request) -> Iterator[Session]:
    with session_factory(request)() as session:
        yield session


SessionDep = Annotated[Session, Depends(get_db)]


def end_read(session: Session) -> None:
    """Ends a dependency's read transaction, so that its connection goes back to the pool.

    FastAPI runs each sync dependency and then the route in separate worker threads
    (anyio's pool, 40 of them). A session that kept its connection between those hops
    held it while waiting for a thread: with a burst of requests (100 participants giving
    consent at once) every connection of the pool (15) was held by a request waiting for
    a thread, and all 40 threads waited for a connection, until the pool's 30 s timeout.
    The loaded objects stay usable (``expire_on_commit=False``).
    """
    if session.in_transaction():
        session.commit()


def get_participant(token: str, session: SessionDep) -> Participant:
    """The participant of the link token in the path; 400 if malformed, 404 if unknown."""
    if not token_is_well_formed(token):
        raise HTTPException(400, error_detail("malformed_token", "this is not a participant link"))
    participant = study.participant_for_token(session, token=token)
    end_read(session)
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


# A row id in a path or query: the columns are 32-bit integers on PostgreSQL, and larger
# numbers would reach the database driver as an overflow (a 500) rather than a 404.
MAX_ROW_ID = 2**31 - 1
RowId = Annotated[int, Path(ge=0, le=MAX_ROW_ID, description="a row id")]
