"""A study's open link: ``/o/<token>`` makes a participant per visit, or resumes one by label.

Single-use links (``create_participants``) suit invitations; panels (Prolific, MTurk)
send everyone the same URL with their own ID appended, ``/o/<token>?label=<panel id>``.
The browser that first visited with a label resumes it (its cookie holds the link token);
a visit without a label is a new participant.  As with every
link, only the sha256 of the open token is kept: :func:`create_open_link` returns the
clear token once, and making a new one retires the old.

A label is not a secret: a second browser with a known label does not get that
participant (see :func:`visit_open_link`). Labels are plain text; bots are marked by
``participants.is_bot``, never by their label.
"""

from __future__ import annotations

import secrets
from dataclasses import dataclass

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from study.errors import InvalidStudy, NotFound, StudyClosed, StudyError
from study.models import Participant, Study, utcnow
from study.participants import (
    MAX_TOKEN_LENGTH,
    checked_label,
    create_participants,
    hash_token,
    new_token,
    participant_for_token,
)
from study.studies import get_study
from study.tokens import affected_rows

__all__ = [
    "LabelInUse",
    "OpenVisit",
    "close_open_link",
    "create_open_link",
    "participant_with_label",
    "release_label",
    "study_for_open_token",
    "visit_open_link",
]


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


class LabelInUse(StudyError):
    """The label belongs to a participant whose browser is another one (HTTP 409)."""


def visit_open_link(
    session: Session, *, token: str, label: str | None = None, known_token: str | None = None
) -> OpenVisit:
    """A visit of the open link ``token``, by a visitor with ``label`` (e.g. a panel ID).

    ``label`` is the visitor's ID whatever URL parameter carried it (the study's
    ``panel_param``). The takeover rule: a label names a participant, but it is not a
    secret, so it never hands one over by itself.

    - ``known_token`` (the open-link cookie of an earlier visit) resumes its participant
      when it belongs to this study and to ``label`` (or no label is given);
    - a label nobody has yet makes a new participant with it;
    - a label that a participant already has raises :class:`LabelInUse`: another browser
      holds it, and it keeps it (its link, its socket, its runs) — unless the
      experimenter released it (:func:`release_label`); then this visit takes the
      participant over with a fresh token, and the old link stops working;
    - no label: a new participant.

    Raises :class:`NotFound` for an unknown token, :class:`StudyClosed` (or
    :class:`StudyFull`) when no newcomer is admitted, :class:`InvalidStudy` for a bad
    label.
    """
    study = study_for_open_token(session, token=token)
    if study is None:
        raise NotFound("no study has this open link")
    label = checked_label(label)
    if known_token:
        mine = participant_for_token(session, token=known_token)
        if mine is not None and mine.study_id == study.id and label in (None, mine.external_label):
            return OpenVisit(mine, known_token, resumed=True)
    if label is not None:
        holder = participant_with_label(session, study_id=study.id, label=label)
        if holder is not None:
            return _take_over_released(session, holder)
    if study.status != "open":
        raise StudyClosed(f"study {study.id} is {study.status}")
    [(participant, fresh)] = create_participants(
        session, study_id=study.id, n=1, external_labels=[label]
    )
    return OpenVisit(participant, fresh, resumed=False)


def participant_with_label(session: Session, *, study_id: int, label: str) -> Participant | None:
    """The (first) participant of the study with this external label, or None."""
    return session.scalars(
        select(Participant)
        .where(Participant.study_id == study_id, Participant.external_label == label)
        .order_by(Participant.id)
        .limit(1)
    ).first()


def _take_over_released(session: Session, holder: Participant) -> OpenVisit:
    # One conditional UPDATE: of two visits racing for a released label, one wins.
    fresh = new_token()
    taken = session.execute(
        update(Participant)
        .where(Participant.id == holder.id, Participant.released_at.is_not(None))
        .values(token_hash=hash_token(fresh), released_at=None)
    )
    session.commit()
    if affected_rows(taken) != 1:
        raise LabelInUse(
            "this ID has already started the study in another browser; if that was you,"
            " continue there, or ask the experimenter to release it"
        )
    session.refresh(holder)
    return OpenVisit(holder, fresh, resumed=True)


def release_label(session: Session, *, study_id: int, participant_id: int) -> Participant:
    """Let the next open-link visit with this participant's label take them over.

    For a participant who lost their browser (or cookie): the experimenter, having
    checked who is asking, releases the label in the monitor. Their current link keeps
    working until that visit happens. :class:`NotFound` for a participant of another
    study; :class:`InvalidStudy` for one without a label.
    """
    participant = session.get(Participant, participant_id)
    if participant is None or participant.study_id != study_id:
        raise NotFound(f"study {study_id} has no participant {participant_id}")
    if participant.external_label is None:
        raise InvalidStudy("only a participant with a label (an open-link ID) can be released")
    participant.released_at = utcnow()
    session.commit()
    return participant
