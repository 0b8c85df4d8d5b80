"""Participant links: unguessable tokens, stored only as their sha256."""

from __future__ import annotations

import hashlib

import pytest
from sqlalchemy import Engine, text
from sqlalchemy.orm import Session

from study import (
    StudyClosed,
    create_participants,
    create_study,
    hash_token,
    participant_for_token,
    record_consent,
    set_study_status,
    touch_participant,
)


def _study(session: Session) -> int:
    return create_study(session, name="tokens", scenarios=["a"], practice=False).id


def test_tokens_find_their_participant_and_are_never_stored(
    session: Session, engine: Engine
) -> None:
    study_id = _study(session)
    created = create_participants(session, study_id=study_id, n=5)
    tokens = [token for _, token in created]
    assert len(set(tokens)) == 5
    assert all(len(token) >= 32 for token in tokens)
    for participant, token in created:
        assert participant.token_hash == hashlib.sha256(token.encode()).hexdigest()
        found = participant_for_token(session, token=token)
        assert found is not None and found.id == participant.id
    with engine.connect() as connection:
        dump = repr(connection.execute(text("SELECT * FROM participants")).all())
    assert not any(token in dump for token in tokens)
    assert all(hash_token(token) in dump for token in tokens)


@pytest.mark.parametrize("token", ["", "nope", "x" * 10_000, "' OR 1=1 --", "é\u0000"])
def test_unknown_or_malformed_tokens_find_nobody(session: Session, token: str) -> None:
    create_participants(session, study_id=_study(session), n=2)
    assert participant_for_token(session, token=token) is None


def test_external_labels_and_visits_are_kept(session: Session) -> None:
    created = create_participants(
        session, study_id=_study(session), n=2, external_labels=["panel-17", None]
    )
    assert [p.external_label for p, _ in created] == ["panel-17", None]
    participant = touch_participant(session, participant_id=created[0][0].id)
    assert participant.last_seen_at is not None and participant.last_seen_at.tzinfo is not None
    consented = record_consent(session, participant_id=participant.id).consented_at
    assert consented is not None
    assert record_consent(session, participant_id=participant.id).consented_at == consented


def test_a_closed_study_takes_no_new_participants(session: Session) -> None:
    study_id = _study(session)
    set_study_status(session, study_id=study_id, status="closed")
    with pytest.raises(StudyClosed):
        create_participants(session, study_id=study_id, n=1)
