"""Participants and their link tokens: only the sha256 of a token is ever stored."""

from __future__ import annotations

import hashlib
import secrets
from collections.abc import Sequence
from datetime import datetime

from sqlalchemy import select
from sqlalchemy.orm import Session

from study.errors import InvalidStudy, NotFound, StudyClosed
from study.models import Participant, utcnow
from study.studies import get_study

TOKEN_BYTES = 24  # 192 random bits: a fast hash is enough, no guessing is feasible
MAX_TOKEN_LENGTH = 128  # longer strings are not ours; don't even hash them


def new_token() -> str:
    """A fresh unguessable URL-safe link token."""
    return secrets.token_urlsafe(TOKEN_BYTES)


def hash_token(token: str) -> str:
    """The stored form of a token: its sha256, hex."""
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def new_completion_code() -> str:
    """A code shown to the participant at the end, to claim payment on a panel."""
    raw = secrets.token_hex(4).upper()
    return f"GW-{raw[:4]}-{raw[4:]}"


def create_participants(
    session: Session,
    *,
    study_id: int,
    n: int,
    external_labels: Sequence[str | None] | None = None,
) -> list[tuple[Participant, str]]:
    """Create ``n`` participants of an open study; returns each with its clear token.

    The clear token exists only in the return value (put it in the link); the database
    keeps its hash.  ``external_labels`` (e.g. panel IDs) has one entry per participant.
    """
    if n < 0:
        raise InvalidStudy(f"n must be >= 0, got {n}")
    labels = list(external_labels) if external_labels is not None else [None] * n
    if len(labels) != n:
        raise InvalidStudy(f"{len(labels)} external labels for {n} participants")
    study = get_study(session, study_id=study_id)
    if study.status != "open":
        raise StudyClosed(f"study {study_id} is {study.status}")
    created: list[tuple[Participant, str]] = []
    for label in labels:
        token = new_token()
        participant = Participant(
            study_id=study.id, token_hash=hash_token(token), external_label=label
        )
        session.add(participant)
        created.append((participant, token))
    session.commit()
    return created


def participant_for_token(session: Session, *, token: str) -> Participant | None:
    """The participant whose link carries ``token``, or None (also for malformed tokens)."""
    if not token or len(token) > MAX_TOKEN_LENGTH:
        return None
    token_hash = hash_token(token)
    participant = session.scalars(
        select(Participant).where(Participant.token_hash == token_hash)
    ).one_or_none()
    # The index lookup already matched; compare in constant time anyway.
    if participant is None or not secrets.compare_digest(participant.token_hash, token_hash):
        return None
    return participant


def get_participant(session: Session, *, participant_id: int) -> Participant:
    """The participant with ``participant_id``; :class:`NotFound` if there is none."""
    participant = session.get(Participant, participant_id)
    if participant is None:
        raise NotFound(f"no participant {participant_id}")
    return participant


def touch_participant(
    session: Session, *, participant_id: int, now: datetime | None = None
) -> Participant:
    """Record that the participant was seen (``last_seen_at``)."""
    participant = get_participant(session, participant_id=participant_id)
    participant.last_seen_at = now or utcnow()
    session.commit()
    return participant


def record_consent(session: Session, *, participant_id: int) -> Participant:
    """Record the participant's consent (the first time only)."""
    participant = get_participant(session, participant_id=participant_id)
    if participant.consented_at is None:
        participant.consented_at = utcnow()
        session.commit()
    return participant
