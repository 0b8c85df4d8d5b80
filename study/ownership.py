"""Who may see and change a study: its owner, its collaborators, and admins.

Experimenters see only the studies they own or that are shared with them; admins see
all. A study made through the API is owned by the user who made it; one made by the CLI
by ``--owner`` (none: admins only). The owner and admins add and remove collaborators;
a collaborator may do everything else the owner may (edit, links, monitor, export,
replay).
"""

from __future__ import annotations

from sqlalchemy import exists, or_, select
from sqlalchemy.orm import Session

from study.accounts import Forbidden, is_admin, user_by_email
from study.errors import InvalidStudy, NotFound
from study.models import Study, StudyCollaborator, User
from study.studies import get_study

__all__ = [
    "add_collaborator",
    "can_access_study",
    "collaborators",
    "remove_collaborator",
    "studies_for",
    "study_for_user",
    "study_owner",
]


def _shared_with(user: User) -> object:
    return exists().where(
        StudyCollaborator.study_id == Study.id, StudyCollaborator.user_id == user.id
    )


def studies_for(session: Session, *, user: User) -> list[Study]:
    """The studies ``user`` may see, newest first: all for an admin."""
    query = select(Study).order_by(Study.id.desc())
    if not is_admin(user):
        query = query.where(or_(Study.owner_id == user.id, _shared_with(user)))  # type: ignore[arg-type]
    return list(session.scalars(query))


def can_access_study(session: Session, *, user: User, study: Study) -> bool:
    """Whether ``user`` is an admin, the owner or a collaborator of ``study``."""
    if not user.is_active:
        return False
    if is_admin(user) or study.owner_id == user.id:
        return True
    return session.get(StudyCollaborator, (study.id, user.id)) is not None


def study_for_user(session: Session, *, study_id: int, user: User) -> Study:
    """The study, if ``user`` may access it: :class:`NotFound`, or :class:`Forbidden`."""
    study = get_study(session, study_id=study_id)
    if not can_access_study(session, user=user, study=study):
        raise Forbidden("this study is not yours, nor shared with you")
    return study


def study_owner(session: Session, *, study: Study) -> User | None:
    """The study's owner, or None (a study only admins see)."""
    return None if study.owner_id is None else session.get(User, study.owner_id)


def collaborators(session: Session, *, study_id: int) -> list[User]:
    """The users the study is shared with, in the order they were added."""
    return list(
        session.scalars(
            select(User)
            .join(StudyCollaborator, StudyCollaborator.user_id == User.id)
            .where(StudyCollaborator.study_id == study_id)
            .order_by(StudyCollaborator.added_at, User.id)
        )
    )


def _require_sharer(study: Study, user: User) -> None:
    if not (is_admin(user) or study.owner_id == user.id):
        raise Forbidden("only the study's owner or an admin shares it")


def add_collaborator(session: Session, *, study_id: int, email: str, by: User) -> User:
    """Share the study with the user of ``email`` (idempotent); returns that user.

    Only the owner or an admin may (:class:`Forbidden`); :class:`NotFound` for an unknown
    email; :class:`InvalidStudy` for the owner themselves.
    """
    study = study_for_user(session, study_id=study_id, user=by)
    _require_sharer(study, by)
    other = user_by_email(session, email=email)
    if other is None:
        raise NotFound("no user has this email")
    if other.id == study.owner_id:
        raise InvalidStudy("the owner already has the study")
    if session.get(StudyCollaborator, (study.id, other.id)) is None:
        session.add(StudyCollaborator(study_id=study.id, user_id=other.id))
        session.commit()
    return other


def remove_collaborator(session: Session, *, study_id: int, user_id: int, by: User) -> None:
    """Stop sharing the study with ``user_id`` (the owner or an admin; a no-op if not shared)."""
    study = study_for_user(session, study_id=study_id, user=by)
    _require_sharer(study, by)
    row = session.get(StudyCollaborator, (study.id, user_id))
    if row is not None:
        session.delete(row)
        session.commit()
