"""Who is asking: the actor behind a request, CSRF checks and permission dependencies.

An actor is found, in this order, from

- ``Authorization: Bearer <token>``: an API token of a user (``gwt_…``), or a participant's
  link token (participants reach only their own run through the API);
- the ``gw_session`` cookie of a browser that logged in; every state-changing request made
  with it must echo the session's CSRF token in the ``X-CSRF-Token`` header (the page
  reads it from the ``gw_csrf`` cookie), else 403 ``csrf_failed``.

No actor: 401.  An actor without the permission (a participant, an experimenter on admin
actions): 403.  The dependencies are ``Annotated`` aliases: ``ReaderDep`` (read study data),
``StudyManagerDep``, ``AccountAdminDep``, ``JobAdminDep``, ``ActorDep`` (anyone known), and
for routes of one study ``StudyDep`` (the study, if the user owns it, shares it or is an
admin) and ``StudyReaderDep`` (also its own participant).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated

from fastapi import Depends, HTTPException, Request
from sqlalchemy.orm import Session

import study
from server.deps import RowId, SessionDep, end_read
from server.http_errors import answer_errors, error_detail
from study.accounts import Permission, has_permission
from study.models import Participant, Study, User
from study.ownership import study_for_user
from study.tokens import API_TOKEN_PREFIX, check_csrf, user_for_api_token, web_session_user

SESSION_COOKIE = "gw_session"
CSRF_COOKIE = "gw_csrf"
CSRF_HEADER = "x-csrf-token"
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})

Actor = User | Participant


def not_signed_in() -> HTTPException:
    return HTTPException(
        401,
        error_detail("not_signed_in", "log in, or send an API token as Bearer"),
        headers={"WWW-Authenticate": "Bearer"},
    )


def forbidden(message: str) -> HTTPException:
    return HTTPException(403, error_detail("forbidden", message))


def bearer_token(request: Request) -> str | None:
    scheme, _, token = request.headers.get("authorization", "").partition(" ")
    token = token.strip()
    return token if scheme.lower() == "bearer" and token else None


def resolve_actor(request: Request, session: Session) -> Actor | None:
    """The user or participant behind the request, or None; 403 on a failed CSRF check.

    The result is kept on ``request.state`` so several dependencies share one lookup.
    """
    if hasattr(request.state, "actor"):
        found: Actor | None = request.state.actor
        return found
    actor: Actor | None = None
    token = bearer_token(request)
    if token is not None:
        if token.startswith(API_TOKEN_PREFIX):
            actor = user_for_api_token(session, token=token)
        else:
            actor = study.participant_for_token(session, token=token)
    else:
        cookie = request.cookies.get(SESSION_COOKIE)
        if cookie:
            actor = web_session_user(session, token=cookie)
            if actor is not None and request.method not in SAFE_METHODS:
                csrf = request.headers.get(CSRF_HEADER)
                if not check_csrf(session, token=cookie, csrf_token=csrf):
                    raise HTTPException(
                        403, error_detail("csrf_failed", "the CSRF token is missing or wrong")
                    )
    request.state.actor = actor
    end_read(session)  # the route runs in another thread: don't hold the connection
    return actor


def require_actor(request: Request, session: SessionDep) -> Actor:
    """Any known actor (a user or a participant); 401 otherwise."""
    actor = resolve_actor(request, session)
    if actor is None:
        raise not_signed_in()
    return actor


def require_user(request: Request, session: SessionDep) -> User:
    """A signed-in user (any role); 401 without an actor, 403 for a participant."""
    actor = require_actor(request, session)
    if not isinstance(actor, User):
        raise forbidden("participants may only reach their own run")
    return actor


def permission_dependency(permission: Permission, why: str) -> Callable[..., User]:
    """A dependency returning the user if they hold ``permission`` (401 / 403 otherwise)."""

    def dependency(request: Request, session: SessionDep) -> User:
        user = require_user(request, session)
        if not has_permission(user, permission):
            raise forbidden(why)
        return user

    dependency.__name__ = f"require_{permission.value}"
    return dependency


require_reader = permission_dependency(Permission.READ_DATA, "you may not read study data")
require_study_manager = permission_dependency(
    Permission.MANAGE_STUDIES, "you may not manage studies"
)
require_account_admin = permission_dependency(Permission.MANAGE_ACCOUNTS, "only admins do this")
require_jobs_permission = permission_dependency(Permission.MANAGE_JOBS, "only admins run jobs")


def require_study_access(study_id: RowId, request: Request, session: SessionDep) -> Study:
    """The study in the path, for a user who may work on it: an admin, its owner or a
    collaborator (``study.ownership``); 401 / 403 otherwise, 404 if there is none."""
    user = require_reader(request, session)
    with answer_errors():
        found = study_for_user(session, study_id=study_id, user=user)
    end_read(session)
    return found


def require_study_reader(study_id: RowId, request: Request, session: SessionDep) -> Actor:
    """Who may read the study's description: a user with access, or its own participant."""
    actor = require_actor(request, session)
    if isinstance(actor, Participant):
        if actor.study_id != study_id:
            raise forbidden("not your study")
        return actor
    require_study_access(study_id, request, session)
    return actor


ActorDep = Annotated[Actor, Depends(require_actor)]
StudyDep = Annotated[Study, Depends(require_study_access)]
StudyReaderDep = Annotated[Actor, Depends(require_study_reader)]
UserDep = Annotated[User, Depends(require_user)]
ReaderDep = Annotated[User, Depends(require_reader)]
StudyManagerDep = Annotated[User, Depends(require_study_manager)]
AccountAdminDep = Annotated[User, Depends(require_account_admin)]
# The jobs API's guard (admins): an API token or a browser session with its CSRF token.
JobAdminDep = Annotated[User, Depends(require_jobs_permission)]
