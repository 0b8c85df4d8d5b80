"""FastAPI dependencies as ``Annotated`` aliases: settings, database sessions, participants."""

from __future__ import annotations

import re
from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from sqlalchemy.orm import Session, sessionmaker

import study
from server.settings import Settings, get_settings
from study.models import Participant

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
