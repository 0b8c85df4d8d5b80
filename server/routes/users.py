"""Accounts (admins) and one's own API tokens (any user).

Thin: the services are ``study.accounts`` and ``study.tokens``.  Clear passwords are only
ever in request bodies; clear tokens only in the answer that creates them.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, Field

from server.auth import AccountAdminDep, UserDep
from server.deps import RowId, SessionDep
from server.http_errors import answer_errors, error_detail
from server.routes.auth import user_json
from study.accounts import (
    create_user,
    disable_user,
    enable_user,
    get_user,
    list_users,
    set_password,
    set_role,
)
from study.models import ROLES, ApiToken
from study.tokens import create_api_token, list_api_tokens, revoke_api_token

router = APIRouter(prefix="/api", tags=["accounts"])


class NewUser(BaseModel):
    email: str = Field(max_length=320)
    password: str  # checked by the service; no limit here, so errors never echo it
    role: str = Field(description=" / ".join(ROLES))


class UserChange(BaseModel):
    """Only the fields given change."""

    role: str | None = Field(default=None, description=" / ".join(ROLES))
    is_active: bool | None = None
    password: str | None = None  # an admin's reset: the user is logged out everywhere


class NewToken(BaseModel):
    name: str = Field(min_length=1, max_length=100, description="what it is for")


def token_json(token: ApiToken) -> dict[str, Any]:
    return {
        "id": token.id,
        "user_id": token.user_id,
        "name": token.name,
        "created_at": token.created_at,
        "expires_at": token.expires_at,
        "revoked_at": token.revoked_at,
    }


@router.get("/users")
def users(session: SessionDep, admin: AccountAdminDep) -> dict[str, Any]:
    return {"users": [user_json(u) for u in list_users(session)]}


@router.post("/users", status_code=201)
def new_user(body: NewUser, session: SessionDep, admin: AccountAdminDep) -> dict[str, Any]:
    with answer_errors():
        return user_json(
            create_user(session, email=body.email, password=body.password, role=body.role)
        )


@router.patch("/users/{user_id}")
def change_user(
    user_id: RowId, body: UserChange, session: SessionDep, admin: AccountAdminDep
) -> dict[str, Any]:
    """Role, enabled/disabled (disabling ends sessions and revokes tokens), password reset."""
    if user_id == admin.id and (body.is_active is False or body.role not in (None, "admin")):
        raise HTTPException(409, error_detail("self", "you cannot lock yourself out"))
    with answer_errors():
        user = get_user(session, user_id=user_id)
        if body.role is not None:
            user = set_role(session, user_id=user_id, role=body.role)
        if body.password is not None:
            user = set_password(session, user_id=user_id, new_password=body.password)
        if body.is_active is False:
            user = disable_user(session, user_id=user_id)
        elif body.is_active is True:
            user = enable_user(session, user_id=user_id)
    return user_json(user)


@router.get("/tokens")
def tokens(session: SessionDep, user: UserDep) -> dict[str, Any]:
    """Your API tokens (no secrets: those are shown once, when made)."""
    return {"tokens": [token_json(t) for t in list_api_tokens(session, user_id=user.id)]}


@router.post("/tokens", status_code=201)
def new_token(body: NewToken, session: SessionDep, user: UserDep) -> dict[str, Any]:
    """A new bearer token for your scripts, in clear this once."""
    try:
        secret = create_api_token(session, user=user, name=body.name)
    except ValueError as error:
        raise HTTPException(422, error_detail("invalid_token", str(error))) from None
    made = list_api_tokens(session, user_id=user.id)[-1]
    return {**token_json(made), "token": secret}


@router.post("/tokens/{token_id}/revoke")
def revoke(token_id: RowId, session: SessionDep, user: UserDep) -> dict[str, Any]:
    """Revoke one of your tokens (admins: anyone's)."""
    owner = None if user.role == "admin" else user.id
    with answer_errors():
        return token_json(revoke_api_token(session, token_id=token_id, user_id=owner))
