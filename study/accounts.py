"""Experimenter and admin accounts: passwords, login throttling, roles and access.

Passwords are kept only as argon2id hashes (argon2-cffi's defaults, RFC 9106's
low-memory profile) and are never logged.  Logins are throttled per (email, client
address): :data:`LOGIN_MAX_FAILURES` failures within :data:`LOGIN_WINDOW` block that pair
until the oldest of them is older than the window.  Browser sessions and API tokens are in
:mod:`study.tokens`.

Hashing takes a fraction of a second of CPU on purpose: call :func:`authenticate`,
:func:`login` and the password setters from a worker thread, never on an event loop.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass
from datetime import datetime, timedelta
from enum import StrEnum
from functools import lru_cache

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError
from sqlalchemy import delete, select, text
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from study.errors import NotFound, StudyError
from study.models import ROLES, LoginAttempt, Participant, User, utcnow
from study.password_strength import weak_password_reason
from study.tokens import (
    WebSessionTokens,
    affected_rows,
    create_web_session,
    end_user_sessions,
    revoke_user_tokens,
)

__all__ = [
    "LOGIN_MAX_FAILURES",
    "LOGIN_WINDOW",
    "MIN_PASSWORD_LENGTH",
    "ROLES",
    "AccountExists",
    "Forbidden",
    "InvalidAccount",
    "InvalidCredentials",
    "LoginCheck",
    "LoginThrottled",
    "Permission",
    "authenticate",
    "change_password",
    "check_login_allowed",
    "clear_login_failures",
    "create_user",
    "disable_user",
    "enable_user",
    "get_user",
    "has_permission",
    "list_users",
    "login",
    "login_key",
    "record_login_failure",
    "reserve_login_attempt",
    "require_permission",
    "set_password",
    "set_role",
    "user_by_email",
]

MIN_PASSWORD_LENGTH = 10
MAX_PASSWORD_LENGTH = 1024  # hashing is costly; refuse megabyte "passwords"
MAX_EMAIL_LENGTH = 320
LOGIN_MAX_FAILURES = 5  # failed logins per (email, client) within the window ...
LOGIN_WINDOW = timedelta(minutes=15)  # ... that block that pair until the oldest ages out
_EMAIL_RE = re.compile(r"[^@\s]+@[^@\s]+")

PASSWORD_HASHER = PasswordHasher()  # argon2id, t=3, m=64 MiB, p=4


class InvalidAccount(StudyError, ValueError):
    """A malformed email, an unknown role, or a password too short or too long (HTTP 422)."""


class AccountExists(StudyError):
    """A user with that email exists already (HTTP 409)."""


class InvalidCredentials(StudyError):
    """Wrong email or password, or a disabled account; never says which (HTTP 401)."""


class LoginThrottled(StudyError):
    """Too many failed logins for this email from this client (HTTP 429, Retry-After)."""

    def __init__(self, retry_after_s: int) -> None:
        super().__init__(f"too many failed logins; try again in {retry_after_s} s")
        self.retry_after_s = retry_after_s


class Forbidden(StudyError, PermissionError):
    """The actor is known but may not do this (HTTP 403)."""


# --- users and passwords -------------------------------------------------------------


def normalize_email(email: str) -> str:
    """The stored form of an email address: trimmed and lower-case."""
    return email.strip().lower()


def _checked_email(email: str) -> str:
    email = normalize_email(email)
    if len(email) > MAX_EMAIL_LENGTH or not _EMAIL_RE.fullmatch(email):
        raise InvalidAccount("not an email address")
    return email


def _checked_password(password: str, email: str) -> str:
    if not MIN_PASSWORD_LENGTH <= len(password) <= MAX_PASSWORD_LENGTH:
        raise InvalidAccount(
            f"a password needs {MIN_PASSWORD_LENGTH} to {MAX_PASSWORD_LENGTH} characters"
        )
    weak = weak_password_reason(password, user_inputs=[email, email.split("@")[0]])
    if weak:
        raise InvalidAccount(weak)
    return password


def _checked_role(role: str) -> str:
    if role not in ROLES:
        raise InvalidAccount(f"role must be one of {', '.join(ROLES)}")
    return role


def hash_password(password: str) -> str:
    """An argon2id hash (PHC string, salt included) of ``password``."""
    return PASSWORD_HASHER.hash(password)


def verify_password(password_hash: str, password: str) -> bool:
    """Whether ``password`` matches ``password_hash`` (False for a malformed hash too)."""
    try:
        return PASSWORD_HASHER.verify(password_hash, password)
    except (VerificationError, InvalidHashError):
        return False


@lru_cache(maxsize=1)
def _dummy_hash() -> str:
    # Verified when the email is unknown, so that answer takes as long as a wrong password.
    return hash_password("giveway: no such user")


def create_user(session: Session, *, email: str, password: str, role: str) -> User:
    """Create an active user; :class:`InvalidAccount` or :class:`AccountExists` otherwise."""
    user = User(
        email=_checked_email(email),
        password_hash=hash_password(_checked_password(password, email)),
        role=_checked_role(role),
    )
    if user_by_email(session, email=user.email) is not None:
        raise AccountExists(f"a user {user.email} exists already")
    session.add(user)
    try:
        session.commit()
    except IntegrityError:  # created concurrently
        session.rollback()
        raise AccountExists(f"a user {user.email} exists already") from None
    return user


def get_user(session: Session, *, user_id: int) -> User:
    """The user with ``user_id``; :class:`NotFound` if there is none."""
    user = session.get(User, user_id)
    if user is None:
        raise NotFound(f"no user {user_id}")
    return user


def user_by_email(session: Session, *, email: str) -> User | None:
    """The user with this email (any case), or None."""
    return session.scalars(select(User).where(User.email == normalize_email(email))).one_or_none()


def list_users(session: Session) -> list[User]:
    """Every user, in the order they were created."""
    return list(session.scalars(select(User).order_by(User.id)))


def authenticate(session: Session, *, email: str, password: str) -> User | None:
    """The active user with this email and password, or None.

    An unknown email costs one hash verification too, so timing does not tell which
    emails have accounts.  A hash made with older parameters is upgraded on success.
    """
    user = user_by_email(session, email=email) if len(email) <= MAX_EMAIL_LENGTH else None
    if len(password) > MAX_PASSWORD_LENGTH:
        return None
    if user is None:
        verify_password(_dummy_hash(), password)
        return None
    if not verify_password(user.password_hash, password) or not user.is_active:
        return None
    if PASSWORD_HASHER.check_needs_rehash(user.password_hash):
        user.password_hash = hash_password(password)
        session.commit()
    return user


def set_password(session: Session, *, user_id: int, new_password: str) -> User:
    """Give a user a new password (an admin's reset) and log them out everywhere."""
    user = get_user(session, user_id=user_id)
    user.password_hash = hash_password(_checked_password(new_password, user.email))
    user.password_changed_at = utcnow()
    end_user_sessions(session, user_id=user.id, commit=False)
    session.commit()
    return user


def change_password(
    session: Session, *, user_id: int, current_password: str, new_password: str
) -> User:
    """A user changes their own password; :class:`InvalidCredentials` if the current is wrong.

    Every browser session of the user ends (log in again with the new password).
    """
    user = get_user(session, user_id=user_id)
    if not verify_password(user.password_hash, current_password):
        raise InvalidCredentials("the current password is wrong")
    return set_password(session, user_id=user_id, new_password=new_password)


def set_role(session: Session, *, user_id: int, role: str) -> User:
    """Make a user an experimenter or an admin."""
    user = get_user(session, user_id=user_id)
    user.role = _checked_role(role)
    session.commit()
    return user


def disable_user(session: Session, *, user_id: int) -> User:
    """Lock a user out: no login, their sessions end and their API tokens are revoked."""
    user = get_user(session, user_id=user_id)
    user.is_active = False
    end_user_sessions(session, user_id=user.id, commit=False)
    revoke_user_tokens(session, user_id=user.id, commit=False)
    session.commit()
    return user


def enable_user(session: Session, *, user_id: int) -> User:
    """Let a disabled user log in again (their old tokens stay revoked)."""
    user = get_user(session, user_id=user_id)
    user.is_active = True
    session.commit()
    return user


# --- login throttling ----------------------------------------------------------------


@dataclass(frozen=True)
class LoginCheck:
    """Whether a login may be tried now, and if not, in how many seconds."""

    allowed: bool
    failures: int  # failures of this key within the window
    retry_after_s: int  # 0 when allowed


def login_key(email: str, client: str) -> str:
    """The throttling key of an (email, client address) pair: a sha256, so no email is kept."""
    raw = f"giveway/login/{normalize_email(email)}/{client}"
    return hashlib.sha256(raw.encode("utf-8")).hexdigest()


def check_login_allowed(
    session: Session,
    *,
    key: str,
    now: datetime | None = None,
    max_failures: int = LOGIN_MAX_FAILURES,
    window: timedelta = LOGIN_WINDOW,
) -> LoginCheck:
    """Whether ``key`` has fewer than ``max_failures`` failed logins within ``window``."""
    now = now or utcnow()
    times = list(
        session.scalars(
            select(LoginAttempt.failed_at)
            .where(LoginAttempt.key == key, LoginAttempt.failed_at > now - window)
            .order_by(LoginAttempt.failed_at)
        )
    )
    if len(times) < max_failures:
        return LoginCheck(True, len(times), 0)
    # Blocked until enough failures age out that fewer than max_failures remain.
    frees_at = times[len(times) - max_failures] + window
    retry = max(1, int((frees_at - now).total_seconds() + 0.999))
    return LoginCheck(False, len(times), retry)


def record_login_failure(
    session: Session, *, key: str, now: datetime | None = None, window: timedelta = LOGIN_WINDOW
) -> None:
    """Count a failed login of ``key`` (and forget its failures older than the window)."""
    now = now or utcnow()
    session.execute(
        delete(LoginAttempt).where(LoginAttempt.key == key, LoginAttempt.failed_at <= now - window)
    )
    session.add(LoginAttempt(key=key, failed_at=now))
    session.commit()


def clear_login_failures(session: Session, *, key: str) -> None:
    """Forget the failures of ``key`` (after a successful login)."""
    session.execute(delete(LoginAttempt).where(LoginAttempt.key == key))
    session.commit()


def purge_login_failures(
    session: Session, *, now: datetime | None = None, window: timedelta = LOGIN_WINDOW
) -> int:
    """Delete every failure older than the window (housekeeping); how many went."""
    cutoff = (now or utcnow()) - window
    deleted = affected_rows(
        session.execute(delete(LoginAttempt).where(LoginAttempt.failed_at <= cutoff))
    )
    session.commit()
    return deleted


def reserve_login_attempt(
    session: Session,
    *,
    key: str,
    now: datetime | None = None,
    max_failures: int = LOGIN_MAX_FAILURES,
    window: timedelta = LOGIN_WINDOW,
) -> None:
    """Count an attempt of ``key`` as failed *before* its password is checked.

    Atomic per key, so concurrent attempts cannot all pass a check made before any of
    them was counted: PostgreSQL takes a transaction-level advisory lock on the key,
    SQLite's INSERT takes the database's write lock, and the count (this attempt
    included) is read under it. Past ``max_failures`` the attempt is taken back and
    :class:`LoginThrottled` raised; a successful login clears the key afterwards.
    """
    now = now or utcnow()
    if session.get_bind().dialect.name == "postgresql":
        lock_id = int(key[:15], 16)  # 60 bits of the key's sha256: fits a bigint
        session.execute(text("SELECT pg_advisory_xact_lock(:id)"), {"id": lock_id})
    session.execute(
        delete(LoginAttempt).where(LoginAttempt.key == key, LoginAttempt.failed_at <= now - window)
    )
    attempt = LoginAttempt(key=key, failed_at=now)
    session.add(attempt)
    session.flush()
    times = list(
        session.scalars(
            select(LoginAttempt.failed_at)
            .where(
                LoginAttempt.key == key,
                LoginAttempt.failed_at > now - window,
                LoginAttempt.id != attempt.id,
            )
            .order_by(LoginAttempt.failed_at)
        )
    )
    if len(times) >= max_failures:
        session.rollback()
        frees_at = times[len(times) - max_failures] + window
        raise LoginThrottled(max(1, int((frees_at - now).total_seconds() + 0.999)))
    session.commit()


def login(
    session: Session, *, email: str, password: str, client: str, now: datetime | None = None
) -> tuple[User, WebSessionTokens]:
    """The whole password login of a browser: throttle, authenticate, open a session.

    The attempt is counted first (:func:`reserve_login_attempt`), so at most
    :data:`LOGIN_MAX_FAILURES` passwords of one (email, client) are ever checked per
    window, however many requests arrive at once. Raises :class:`LoginThrottled`
    (nothing is verified then) or :class:`InvalidCredentials`. On success the key's
    failures are forgotten, ``last_login_at`` is set and the new session's tokens are
    returned.
    """
    now = now or utcnow()
    key = login_key(email, client)
    reserve_login_attempt(session, key=key, now=now)
    user = authenticate(session, email=email, password=password)
    if user is None:
        raise InvalidCredentials("wrong email or password")
    clear_login_failures(session, key=key)
    user.last_login_at = now
    return user, create_web_session(session, user=user, now=now)


# --- roles and access ----------------------------------------------------------------


class Permission(StrEnum):
    """What a signed-in user may do; participants have none of these."""

    MANAGE_STUDIES = "manage_studies"  # create, edit and close studies; make links
    READ_DATA = "read_data"  # monitor, dataset statistics, export, replay
    MANAGE_ACCOUNTS = "manage_accounts"  # users and their roles
    MANAGE_JOBS = "manage_jobs"  # train/score jobs, model activation


ROLE_PERMISSIONS: dict[str, frozenset[Permission]] = {
    "experimenter": frozenset({Permission.MANAGE_STUDIES, Permission.READ_DATA}),
    "admin": frozenset(Permission),
}

Actor = User | Participant


def _active_user(actor: Actor | None) -> User | None:
    return actor if isinstance(actor, User) and actor.is_active else None


def has_permission(actor: Actor | None, permission: Permission) -> bool:
    """Whether ``actor`` (a user, a participant or nobody) holds ``permission``."""
    user = _active_user(actor)
    return user is not None and permission in ROLE_PERMISSIONS.get(user.role, frozenset())


def require_permission(actor: Actor | None, permission: Permission) -> None:
    """:class:`Forbidden` unless ``actor`` holds ``permission`` (check login first: 401)."""
    if not has_permission(actor, permission):
        raise Forbidden(f"{permission.value} is not allowed")


def is_admin(actor: Actor | None) -> bool:
    user = _active_user(actor)
    return user is not None and user.role == "admin"
