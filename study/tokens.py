"""Bearer secrets of experimenters and admins: browser sessions and API tokens.

Every secret is ``secrets.token_urlsafe(32)`` (256 random bits) and only its sha256 is
stored, as for participant links: with that much entropy a fast hash is enough.  The clear
values exist only in the return values of :func:`create_web_session` and
:func:`create_api_token`.  A disabled user's secrets stop working at once.
"""

from __future__ import annotations

import hashlib
import secrets
from datetime import datetime, timedelta
from typing import Any, NamedTuple, cast

from sqlalchemy import CursorResult, Result, delete, select, update
from sqlalchemy.orm import Session

from study.errors import NotFound
from study.models import ApiToken, User, WebSession, utcnow

SECRET_BYTES = 32  # 256 random bits per session id, CSRF token and API token
MAX_SECRET_LENGTH = 128  # longer strings are not ours; don't even hash them
API_TOKEN_PREFIX = "gwt_"  # makes a leaked token recognisable (e.g. by secret scanners)
SESSION_LIFETIME = timedelta(hours=12)  # a browser session ends this long after login
MAX_TOKEN_NAME_LENGTH = 100


class WebSessionTokens(NamedTuple):
    """What a login hands the browser: the session cookie and the CSRF token."""

    token: str  # goes in an HttpOnly cookie
    csrf_token: str  # the page echoes it in a header on every state-changing request


def new_secret() -> str:
    """A fresh unguessable URL-safe secret."""
    return secrets.token_urlsafe(SECRET_BYTES)


def hash_secret(secret: str) -> str:
    """The stored form of a secret: its sha256, hex."""
    return hashlib.sha256(secret.encode("utf-8")).hexdigest()


def affected_rows(result: Result[Any]) -> int:
    """How many rows a bulk UPDATE or DELETE changed."""
    return int(cast(CursorResult[Any], result).rowcount or 0)


def _plausible(secret: str | None) -> bool:
    return bool(secret) and len(secret or "") <= MAX_SECRET_LENGTH


def create_web_session(
    session: Session,
    *,
    user: User,
    now: datetime | None = None,
    lifetime: timedelta = SESSION_LIFETIME,
) -> WebSessionTokens:
    """Log ``user`` in from a browser: store a new session, return its clear tokens.

    The session ends after ``lifetime`` (the cookie's Max-Age should say the same), at
    :func:`end_web_session`, or when the user is disabled or changes password.  The
    user's expired sessions are deleted on the way.
    """
    now = now or utcnow()
    tokens = WebSessionTokens(new_secret(), new_secret())
    session.execute(
        delete(WebSession).where(WebSession.user_id == user.id, WebSession.expires_at <= now)
    )
    session.add(
        WebSession(
            user_id=user.id,
            token_hash=hash_secret(tokens.token),
            csrf_hash=hash_secret(tokens.csrf_token),
            created_at=now,
            expires_at=now + lifetime,
        )
    )
    session.commit()
    return tokens


def _holder_of(
    session: Session, kind: type[WebSession] | type[ApiToken], token: str | None
) -> tuple[Any, User] | None:
    """The stored session or API token whose hash matches ``token``, with its user."""
    if not _plausible(token):
        return None
    assert token is not None
    token_hash = hash_secret(token)
    found = session.execute(
        select(kind, User).join(User, User.id == kind.user_id).where(kind.token_hash == token_hash)
    ).one_or_none()
    if found is None:
        return None
    holder = cast(WebSession | ApiToken, found[0])
    if not secrets.compare_digest(holder.token_hash, token_hash):
        return None
    return holder, found[1]


def _live_web_session(
    session: Session, token: str | None, now: datetime | None
) -> tuple[WebSession, User] | None:
    found = _holder_of(session, WebSession, token)
    if found is None:
        return None
    web_session, user = found
    if web_session.expires_at <= (now or utcnow()) or not user.is_active:
        return None
    return web_session, user


def web_session_user(
    session: Session, *, token: str | None, now: datetime | None = None
) -> User | None:
    """The active user logged in with session cookie ``token``; None if unknown or expired."""
    found = _live_web_session(session, token, now)
    return None if found is None else found[1]


def check_csrf(
    session: Session, *, token: str | None, csrf_token: str | None, now: datetime | None = None
) -> bool:
    """Whether ``csrf_token`` is the CSRF token of the live browser session ``token``.

    Call it on every state-changing request made with a session cookie; requests with an
    API token (no cookie) need no CSRF token.
    """
    found = _live_web_session(session, token, now)
    if found is None or not _plausible(csrf_token):
        return False
    assert csrf_token is not None
    return secrets.compare_digest(found[0].csrf_hash, hash_secret(csrf_token))


def end_web_session(session: Session, *, token: str | None) -> bool:
    """Log out: delete the browser session ``token``; whether there was one."""
    if not _plausible(token):
        return False
    assert token is not None
    deleted = affected_rows(
        session.execute(delete(WebSession).where(WebSession.token_hash == hash_secret(token)))
    )
    session.commit()
    return deleted > 0


def end_user_sessions(session: Session, *, user_id: int, commit: bool = True) -> int:
    """Log a user out everywhere; the number of sessions ended."""
    deleted = affected_rows(
        session.execute(delete(WebSession).where(WebSession.user_id == user_id))
    )
    if commit:
        session.commit()
    return deleted


def create_api_token(
    session: Session, *, user: User, name: str, expires_at: datetime | None = None
) -> str:
    """A new bearer token for ``user``'s scripts, returned in clear this once only.

    ``name`` says what it is for (shown in listings).  ``expires_at`` None: valid until
    revoked.  Send it as ``Authorization: Bearer <token>``.
    """
    name = name.strip()
    if not name or len(name) > MAX_TOKEN_NAME_LENGTH:
        raise ValueError(f"a token needs a name of 1 to {MAX_TOKEN_NAME_LENGTH} characters")
    token = API_TOKEN_PREFIX + new_secret()
    session.add(
        ApiToken(user_id=user.id, name=name, token_hash=hash_secret(token), expires_at=expires_at)
    )
    session.commit()
    return token


def user_for_api_token(
    session: Session, *, token: str | None, now: datetime | None = None
) -> User | None:
    """The active user whose API token this is; None if unknown, revoked or expired."""
    found = _holder_of(session, ApiToken, token)
    if found is None:
        return None
    api_token, user = found
    now = now or utcnow()
    if (
        api_token.revoked_at is not None
        or (api_token.expires_at is not None and api_token.expires_at <= now)
        or not user.is_active
    ):
        return None
    return user


def list_api_tokens(session: Session, *, user_id: int) -> list[ApiToken]:
    """A user's API tokens, revoked ones included, oldest first (no secrets in them)."""
    return list(
        session.scalars(select(ApiToken).where(ApiToken.user_id == user_id).order_by(ApiToken.id))
    )


def revoke_api_token(session: Session, *, token_id: int, user_id: int | None = None) -> ApiToken:
    """Revoke one API token (of ``user_id``, when given); :class:`NotFound` otherwise."""
    api_token = session.get(ApiToken, token_id)
    if api_token is None or (user_id is not None and api_token.user_id != user_id):
        raise NotFound(f"no API token {token_id}")
    if api_token.revoked_at is None:
        api_token.revoked_at = utcnow()
        session.commit()
    return api_token


def revoke_user_tokens(session: Session, *, user_id: int, commit: bool = True) -> int:
    """Revoke every live API token of a user; how many were revoked."""
    revoked = affected_rows(
        session.execute(
            update(ApiToken)
            .where(ApiToken.user_id == user_id, ApiToken.revoked_at.is_(None))
            .values(revoked_at=utcnow())
        )
    )
    if commit:
        session.commit()
    return revoked


def purge_expired_sessions(session: Session, *, now: datetime | None = None) -> int:
    """Delete every expired browser session (housekeeping); how many went."""
    deleted = affected_rows(
        session.execute(delete(WebSession).where(WebSession.expires_at <= (now or utcnow())))
    )
    session.commit()
    return deleted
