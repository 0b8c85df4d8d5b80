"""Participants and their link tokens: only the sha256 of a token is ever stored."""

from __future__ import annotations

import hashlib
import secrets
from collections.abc import Sequence
from datetime import datetime

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from study.errors import InvalidStudy, NotFound, StudyClosed
from study.models import Participant, Study, utcnow

TOKEN_BYTES = 24  # 192 random bits: a fast hash is enough, no guessing is feasible
MAX_TOKEN_LENGTH = 128  # longer strings are not ours; don't even hash them
MAX_LABEL_LENGTH = 200  # participants.external_label's size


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


def checked_label(label: str | None) -> str | None:
    """An external label (a panel ID) as stored: stripped, at most 200 printable characters.

    None or blank: no label. Raises :class:`InvalidStudy` for longer labels, control
    characters or invalid Unicode (a lone surrogate).
    """
    if label is None:
        return None
    label = label.strip()
    if not label:
        return None
    if len(label) > MAX_LABEL_LENGTH:
        raise InvalidStudy(f"a label has at most {MAX_LABEL_LENGTH} characters")
    if not label.isprintable():
        raise InvalidStudy("a label may not contain control characters")
    try:
        label.encode("utf-8")
    except UnicodeEncodeError:
        raise InvalidStudy("a label must be valid Unicode") from None
    return label


class StudyFull(StudyClosed):
    """The study has as many participants as its ``max_participants`` cap (HTTP 409)."""


def create_participants(
    session: Session,
    *,
    study_id: int,
    n: int,
    external_labels: Sequence[str | None] | None = None,
    is_bot: bool = False,
) -> list[tuple[Participant, str]]:
    """Create ``n`` participants of an open study; returns each with its clear token.

    The clear token exists only in the return value (put it in the link); the database
    keeps its hash.  ``external_labels`` (e.g. panel IDs) has one entry per participant,
    each checked by :func:`checked_label`.  ``is_bot`` makes bot participants (their
    decisions are stored as ``decided_by="bot"``): only the CLI and admins do that.
    Raises :class:`StudyClosed`, :class:`StudyFull` past the study's ``max_participants``
    (the count is taken under a lock of the study's row, so concurrent creations cannot
    overshoot it) and :class:`InvalidStudy`.
    """
    if n < 0:
        raise InvalidStudy(f"n must be >= 0, got {n}")
    labels = (
        [checked_label(x) for x in external_labels] if external_labels is not None else [None] * n
    )
    if len(labels) != n:
        raise InvalidStudy(f"{len(labels)} external labels for {n} participants")
    study = session.scalars(
        select(Study).where(Study.id == study_id).with_for_update()
    ).one_or_none()
    if study is None:
        raise NotFound(f"no study {study_id}")
    if study.status != "open":
        raise StudyClosed(f"study {study_id} is {study.status}")
    if study.max_participants is not None:
        have = participant_count(session, study_id=study_id)
        if have + n > study.max_participants:
            session.rollback()
            raise StudyFull(
                f"study {study_id} takes at most {study.max_participants} participants"
                f" ({have} so far)"
            )
    created: list[tuple[Participant, str]] = []
    for label in labels:
        token = new_token()
        participant = Participant(
            study_id=study.id, token_hash=hash_token(token), external_label=label, is_bot=is_bot
        )
        session.add(participant)
        created.append((participant, token))
    session.commit()
    return created


def set_participant_cap(session: Session, *, study_id: int, max_participants: int | None) -> Study:
    """Cap the study's participants (None or 0: no cap); existing ones always stay."""
    study = session.get(Study, study_id)
    if study is None:
        raise NotFound(f"no study {study_id}")
    if max_participants is not None and max_participants < 0:
        raise InvalidStudy(f"max_participants must be >= 0, got {max_participants}")
    study.max_participants = max_participants or None
    session.commit()
    return study


def participant_count(session: Session, *, study_id: int) -> int:
    """How many participants the study has (bots included)."""
    return int(session.scalar(select(func.count()).where(Participant.study_id == study_id)) or 0)


def participant_counts(session: Session) -> dict[int, int]:
    """Participants per study id (studies without any are missing)."""
    rows = session.execute(
        select(Participant.study_id, func.count()).group_by(Participant.study_id)
    )
    return {int(study_id): int(n) for study_id, n in rows}


def delete_unplayed_participants(session: Session, *, participant_ids: Sequence[int]) -> int:
    """Delete those participants that recorded no decision (their runs go with them)."""
    from study.models import Decision, Run

    played = select(Run.participant_id).join(Decision, Decision.run_id == Run.id)
    doomed = list(
        session.scalars(
            select(Participant).where(
                Participant.id.in_(list(participant_ids)), Participant.id.not_in(played)
            )
        )
    )
    for participant in doomed:
        session.delete(participant)
    session.commit()
    return len(doomed)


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
