"""A study's open link: ``/o/<token>`` makes a participant per visit, or resumes one by label.

Single-use links (``create_participants``) suit invitations; panels (Prolific, MTurk)
send everyone the same URL with their own ID appended, ``/o/<token>?label=<panel id>``.
A visit with a label seen before gets that participant back (with a fresh link token, as
only hashes are stored); a visit without a label is a new participant.  As with every
link, only the sha256 of the open token is kept: :func:`create_open_link` returns the
clear token once, and making a new one retires the old.

Labels starting with ``bot-`` are refused: those mark bot participants (docs/protocol.md).
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from study.errors import InvalidStudy, NotFound, StudyClosed
from study.models import Participant, Study
from study.participants import (
    MAX_TOKEN_LENGTH,
    create_participants,
    hash_token,
    new_token,
    participant_for_token,
)
from study.studies import get_study

__all__ = [
    "BOT_LABEL_PREFIX",
    "MAX_LABEL_LENGTH",
    "OpenVisit",
    "close_open_link",
    "create_open_link",
    "study_for_open_token",
    "visit_open_link",
]

MAX_LABEL_LENGTH = 200  # participants.external_label's size
BOT_LABEL_PREFIX = "bot-"  # the server treats such participants as bots


@dataclass(frozen=True)
class OpenVisit:
    """Where a visit of the open link leads: the participant and their (new) link token."""

    participant: Participant
    token: str
    resumed: bool  # an existing participant (same label, or the visitor's own token)


def create_open_link(session: Session, *, study_id: int) -> str:
    """Give the study a (new) open link token and return it in clear, this once.

    An earlier open link of the study stops working.
    """
    study = get_study(session, study_id=study_id)
    token = new_token()
    study.open_token_hash = hash_token(token)
    session.commit()
    return token


def close_open_link(session: Session, *, study_id: int) -> Study:
    """The study has no open link any more."""
    study = get_study(session, study_id=study_id)
    study.open_token_hash = None
    session.commit()
    return study


def study_for_open_token(session: Session, *, token: str) -> Study | None:
    """The study whose open link carries ``token``, or None."""
    if not token or len(token) > MAX_TOKEN_LENGTH:
        return None
    token_hash = hash_token(token)
    found = session.scalars(select(Study).where(Study.open_token_hash == token_hash)).one_or_none()
    if found is None or not secrets.compare_digest(found.open_token_hash or "", token_hash):
        return None
    return found


def _checked_label(label: str | None) -> str | None:
    if label is None:
        return None
    label = label.strip()
    if not label:
        return None
    if len(label) > MAX_LABEL_LENGTH:
        raise InvalidStudy(f"a label has at most {MAX_LABEL_LENGTH} characters")
    if label.lower().startswith(BOT_LABEL_PREFIX):
        raise InvalidStudy(f"labels starting with {BOT_LABEL_PREFIX!r} are reserved for bots")
    return label


def visit_open_link(
    session: Session, *, token: str, label: str | None = None, known_token: str | None = None
) -> OpenVisit:
    """A visit of the open link ``token``, by a visitor with ``label`` (e.g. a panel ID).

    ``known_token`` is a participant token the visitor already holds (a cookie of an
    earlier visit): it is reused when it belongs to this study and, if a label is given,
    to that label.  Otherwise a labelled visitor gets the participant with that label
    (its link token replaced), and everyone else a new participant.  Raises
    :class:`NotFound` for an unknown token, :class:`StudyClosed` for a closed study,
    :class:`InvalidStudy` for a bad label.
    """
    study = study_for_open_token(session, token=token)
    if study is None:
        raise NotFound("no study has this open link")
    label = _checked_label(label)
    if known_token:
        mine = participant_for_token(session, token=known_token)
        if mine is not None and mine.study_id == study.id and label in (None, mine.external_label):
            return OpenVisit(mine, known_token, resumed=True)
    if label is not None:
        existing = session.scalars(
            select(Participant)
            .where(Participant.study_id == study.id, Participant.external_label == label)
            .order_by(Participant.id)
            .limit(1)
        ).first()
        if existing is not None:
            fresh = new_token()
            session.execute(
                update(Participant)
                .where(Participant.id == existing.id)
                .values(token_hash=hash_token(fresh))
            )
            session.commit()
            session.refresh(existing)
            return OpenVisit(existing, fresh, resumed=True)
    if study.status != "open":
        raise StudyClosed(f"study {study.id} is {study.status}")
    [(participant, fresh)] = create_participants(
        session, study_id=study.id, n=1, external_labels=[label]
    )
    return OpenVisit(participant, fresh, resumed=False)
