"""Log in and out of the experimenters' pages; who am I.

A login sets two cookies: ``gw_session`` (HttpOnly, SameSite=Lax, Secure over https) and
``gw_csrf`` (readable by the page, which echoes it in ``X-CSRF-Token``).  Failed logins
are throttled per (email, address) by ``study.accounts.login`` and, more coarsely, per
address here: 429 with ``Retry-After``; each attempt is counted before its password is
checked, so concurrent attempts cannot slip past the limit. The address is the peer's,
or ``X-Forwarded-For``'s from a ``GIVEWAY_TRUSTED_PROXIES`` peer (``server.client_address``).
Passwords are never logged or echoed.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException, Request, Response
from pydantic import BaseModel, Field

from server.auth import CSRF_COOKIE, SESSION_COOKIE, ActorDep, UserDep
from server.client_address import client_address
from server.deps import SessionDep, SettingsDep
from server.http_errors import error_detail
from study.accounts import (
    InvalidCredentials,
    LoginThrottled,
    clear_login_failures,
    login,
    login_key,
    reserve_login_attempt,
)
from study.models import Participant, User
from study.tokens import SESSION_LIFETIME, end_web_session

router = APIRouter(prefix="/api/auth", tags=["auth"])

ADDRESS_MAX_FAILURES = 30  # failed logins from one address (any email) within the window


class LoginBody(BaseModel):
    email: str = Field(max_length=320)
    # No length limit here: a validation error would echo the password back.
    password: str


def user_json(user: User) -> dict[str, Any]:
    return {
        "id": user.id,
        "email": user.email,
        "role": user.role,
        "is_active": user.is_active,
        "created_at": user.created_at,
        "last_login_at": user.last_login_at,
    }


def _throttled(retry_after_s: int) -> HTTPException:
    return HTTPException(
        429,
        error_detail("too_many_attempts", f"too many failed logins; retry in {retry_after_s} s"),
        headers={"Retry-After": str(retry_after_s)},
    )


@router.post("/login")
def log_in(
    body: LoginBody, request: Request, response: Response, session: SessionDep,
    settings: SettingsDep,
) -> Any:  # fmt: skip
    """Password login: sets the session and CSRF cookies; 401 wrong, 429 throttled."""
    client = client_address(request, settings.trusted_proxy_networks)
    address_key = login_key("*", client)
    try:
        reserve_login_attempt(session, key=address_key, max_failures=ADDRESS_MAX_FAILURES)
        user, tokens = login(session, email=body.email, password=body.password, client=client)
    except LoginThrottled as error:
        raise _throttled(error.retry_after_s) from None
    except InvalidCredentials:
        raise HTTPException(
            401, error_detail("invalid_credentials", "wrong email or password")
        ) from None
    clear_login_failures(session, key=address_key)
    secure = request.url.scheme == "https"
    max_age = int(SESSION_LIFETIME.total_seconds())
    response.set_cookie(
        SESSION_COOKIE, tokens.token, max_age=max_age, httponly=True, secure=secure,
        samesite="lax", path="/",
    )  # fmt: skip
    response.set_cookie(
        CSRF_COOKIE, tokens.csrf_token, max_age=max_age, httponly=False, secure=secure,
        samesite="lax", path="/",
    )  # fmt: skip
    return {"user": user_json(user), "csrf_token": tokens.csrf_token}


@router.post("/logout")
def log_out(
    request: Request, response: Response, session: SessionDep, user: UserDep
) -> dict[str, bool]:
    """Ends this browser session (a bearer token is not affected: revoke it instead)."""
    ended = end_web_session(session, token=request.cookies.get(SESSION_COOKIE))
    response.delete_cookie(SESSION_COOKIE, path="/")
    response.delete_cookie(CSRF_COOKIE, path="/")
    return {"logged_out": ended}


@router.get("/me")
def me(actor: ActorDep) -> dict[str, Any]:
    """The signed-in user (or, for a participant's token, which participant)."""
    if isinstance(actor, Participant):
        return {"participant": {"id": actor.id, "study_id": actor.study_id}}
    return {"user": user_json(actor)}
