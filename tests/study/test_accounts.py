"""Accounts: argon2 passwords, throttled logins, hashed session and API tokens, access."""

from __future__ import annotations

import hashlib
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest
from argon2 import PasswordHasher
from sqlalchemy import Engine, inspect, select, text
from sqlalchemy.orm import Session
from typer.testing import CliRunner

from server.cli import app
from server.settings import get_settings
from study import accounts, create_participants, create_study, participant_runs
from study.accounts import (
    LOGIN_MAX_FAILURES,
    LOGIN_WINDOW,
    AccountExists,
    InvalidAccount,
    InvalidCredentials,
    LoginThrottled,
    Permission,
    authenticate,
    change_password,
    check_login_allowed,
    clear_login_failures,
    create_user,
    disable_user,
    enable_user,
    has_permission,
    login,
    login_key,
    record_login_failure,
    require_permission,
)
from study.db import downgrade, make_engine, make_session_factory, upgrade
from study.models import ApiToken, User, WebSession
from study.ownership import can_access_study
from study.tokens import (
    check_csrf,
    create_api_token,
    create_web_session,
    end_web_session,
    list_api_tokens,
    purge_expired_sessions,
    revoke_api_token,
    user_for_api_token,
    web_session_user,
)

PASSWORD = "correct horse battery"
T0 = datetime(2026, 12, 12, 9, 0, tzinfo=UTC)
ACCOUNT_TABLES = {"users", "web_sessions", "api_tokens", "login_attempts"}


@pytest.fixture(autouse=True)
def fast_hashing(monkeypatch: pytest.MonkeyPatch) -> None:
    """argon2id with tiny costs, so that the tests run fast; one test checks the real ones."""
    cheap = PasswordHasher(time_cost=1, memory_cost=1024, parallelism=1)
    monkeypatch.setattr(accounts, "PASSWORD_HASHER", cheap)


def _dump(engine: Engine) -> str:
    """Every value of every table, as one string."""
    parts: list[str] = []
    with engine.connect() as connection:
        for table in inspect(connection).get_table_names():
            for row in connection.execute(text(f'SELECT * FROM "{table}"')):
                parts.extend(str(value) for value in row)
    return "\n".join(parts)


def test_passwords_and_tokens_are_stored_only_as_hashes(
    session: Session, engine: Engine, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(accounts, "PASSWORD_HASHER", PasswordHasher())  # the real costs
    user = create_user(session, email="Ada@Example.org", password=PASSWORD, role="admin")
    assert user.email == "ada@example.org"
    assert user.password_hash.startswith("$argon2id$v=19$m=65536,t=3,p=4$")
    web = create_web_session(session, user=user)
    api = create_api_token(session, user=user, name="nightly export")
    with pytest.raises(InvalidCredentials):
        login(session, email=user.email, password="wrong password!", client="10.0.0.7")
    dump = _dump(engine)
    for secret in (PASSWORD, web.token, web.csrf_token, api, "10.0.0.7"):
        assert secret not in dump
    assert hashlib.sha256(web.token.encode()).hexdigest() in dump
    assert hashlib.sha256(api.encode()).hexdigest() in dump


def test_authenticate_accepts_only_the_right_password_of_an_active_user(
    session: Session, monkeypatch: pytest.MonkeyPatch
) -> None:
    user = create_user(session, email="bo@example.org", password=PASSWORD, role="experimenter")
    assert authenticate(session, email="BO@example.org ", password=PASSWORD) is user
    assert authenticate(session, email="bo@example.org", password=PASSWORD + "!") is None
    assert authenticate(session, email="bo@example.org", password="x" * 5000) is None
    verified: list[str] = []
    real = accounts.verify_password

    def counting(password_hash: str, password: str) -> bool:
        verified.append(password_hash)
        return real(password_hash, password)

    monkeypatch.setattr(accounts, "verify_password", counting)
    # An unknown email still costs a verification, against a dummy hash.
    assert authenticate(session, email="nobody@example.org", password=PASSWORD) is None
    assert len(verified) == 1 and verified[0].startswith("$argon2id$")
    disable_user(session, user_id=user.id)
    assert authenticate(session, email="bo@example.org", password=PASSWORD) is None
    enable_user(session, user_id=user.id)
    assert authenticate(session, email="bo@example.org", password=PASSWORD) is user


def test_accounts_are_checked(session: Session) -> None:
    create_user(session, email="cy@example.org", password=PASSWORD, role="experimenter")
    with pytest.raises(AccountExists):
        create_user(session, email="CY@example.org", password=PASSWORD, role="admin")
    for email, password, role in (
        ("not-an-email", PASSWORD, "admin"),
        ("dee@example.org", "short", "admin"),
        ("dee@example.org", PASSWORD, "root"),
    ):
        with pytest.raises(InvalidAccount):
            create_user(session, email=email, password=password, role=role)
    assert [u.email for u in accounts.list_users(session)] == ["cy@example.org"]


def test_changing_the_password_needs_the_current_one_and_logs_out(session: Session) -> None:
    user = create_user(session, email="eve@example.org", password=PASSWORD, role="experimenter")
    web = create_web_session(session, user=user)
    with pytest.raises(InvalidCredentials):
        change_password(
            session, user_id=user.id, current_password="not it at all", new_password="x" * 12
        )
    assert web_session_user(session, token=web.token) is user
    change_password(
        session, user_id=user.id, current_password=PASSWORD, new_password="a new long secret"
    )
    assert web_session_user(session, token=web.token) is None
    assert authenticate(session, email=user.email, password=PASSWORD) is None
    assert authenticate(session, email=user.email, password="a new long secret") is user


def test_login_is_blocked_after_repeated_failures_and_freed_after_the_window(
    session: Session,
) -> None:
    key = login_key("Fay@example.org", "192.0.2.1")
    assert key == login_key("fay@example.org ", "192.0.2.1") != login_key("fay@x.org", "192.0.2.1")
    for minute in range(LOGIN_MAX_FAILURES - 1):
        record_login_failure(session, key=key, now=T0 + timedelta(minutes=minute))
    later = T0 + timedelta(minutes=5)
    assert check_login_allowed(session, key=key, now=later).allowed
    record_login_failure(session, key=key, now=later)
    check = check_login_allowed(session, key=key, now=later)
    assert not check.allowed and check.failures == LOGIN_MAX_FAILURES
    assert check.retry_after_s == int((LOGIN_WINDOW - timedelta(minutes=5)).total_seconds())
    other = login_key("fay@example.org", "198.51.100.9")  # the same email from elsewhere
    assert check_login_allowed(session, key=other, now=later).allowed
    # The oldest failure ages out of the window: one more try is allowed.
    freed = T0 + LOGIN_WINDOW + timedelta(seconds=1)
    assert not check_login_allowed(session, key=key, now=freed - timedelta(seconds=2)).allowed
    assert check_login_allowed(session, key=key, now=freed).allowed
    clear_login_failures(session, key=key)
    assert check_login_allowed(session, key=key, now=later).failures == 0


def test_the_login_flow_throttles_then_opens_a_session(session: Session) -> None:
    user = create_user(session, email="gus@example.org", password=PASSWORD, role="admin")
    for k in range(LOGIN_MAX_FAILURES):
        with pytest.raises(InvalidCredentials):
            login(
                session,
                email=user.email,
                password=f"wrong guess {k}",
                client="203.0.113.5",
                now=T0 + timedelta(seconds=k),
            )
    with pytest.raises(LoginThrottled) as blocked:  # even the right password now
        login(session, email=user.email, password=PASSWORD, client="203.0.113.5", now=T0)
    assert 0 < blocked.value.retry_after_s <= LOGIN_WINDOW.total_seconds()
    after = T0 + LOGIN_WINDOW + timedelta(seconds=5)
    logged_in, tokens = login(
        session, email=user.email, password=PASSWORD, client="203.0.113.5", now=after
    )
    assert logged_in is user and user.last_login_at == after
    assert web_session_user(session, token=tokens.token, now=after) is user
    key = login_key(user.email, "203.0.113.5")
    assert check_login_allowed(session, key=key, now=after).failures == 0


def test_browser_sessions_resolve_check_csrf_expire_and_end(session: Session) -> None:
    user = create_user(session, email="hal@example.org", password=PASSWORD, role="experimenter")
    first = create_web_session(session, user=user, now=T0, lifetime=timedelta(hours=1))
    second = create_web_session(session, user=user, now=T0)
    assert web_session_user(session, token=first.token, now=T0) is user
    assert check_csrf(session, token=first.token, csrf_token=first.csrf_token, now=T0)
    assert not check_csrf(session, token=first.token, csrf_token=second.csrf_token, now=T0)
    assert not check_csrf(session, token=first.token, csrf_token=None, now=T0)
    assert web_session_user(session, token="x" * 500) is None
    assert web_session_user(session, token=None) is None
    expired = T0 + timedelta(hours=1)
    assert web_session_user(session, token=first.token, now=expired) is None
    assert not check_csrf(session, token=first.token, csrf_token=first.csrf_token, now=expired)
    assert purge_expired_sessions(session, now=expired) == 1
    assert end_web_session(session, token=second.token)
    assert web_session_user(session, token=second.token, now=T0) is None
    assert not end_web_session(session, token=second.token)
    assert session.scalars(select(WebSession)).all() == []


def test_api_tokens_resolve_until_revoked_or_expired(session: Session) -> None:
    user = create_user(session, email="ivy@example.org", password=PASSWORD, role="admin")
    token = create_api_token(session, user=user, name="export script")
    short = create_api_token(session, user=user, name="one hour", expires_at=T0)
    assert token.startswith("gwt_") and len(token) > 40
    assert user_for_api_token(session, token=token) is user
    assert user_for_api_token(session, token=short, now=T0 - timedelta(minutes=1)) is user
    assert user_for_api_token(session, token=short, now=T0) is None
    altered = token[:-1] + ("B" if token.endswith("A") else "A")
    assert user_for_api_token(session, token=altered) is None
    listed = list_api_tokens(session, user_id=user.id)
    assert [t.name for t in listed] == ["export script", "one hour"]
    revoke_api_token(session, token_id=listed[0].id, user_id=user.id)
    assert user_for_api_token(session, token=token) is None
    with pytest.raises(accounts.NotFound):
        revoke_api_token(session, token_id=listed[1].id, user_id=user.id + 1)


def test_disabling_a_user_ends_sessions_and_revokes_tokens(session: Session) -> None:
    user = create_user(session, email="jo@example.org", password=PASSWORD, role="experimenter")
    web = create_web_session(session, user=user)
    token = create_api_token(session, user=user, name="script")
    disable_user(session, user_id=user.id)
    assert web_session_user(session, token=web.token) is None
    assert user_for_api_token(session, token=token) is None
    enable_user(session, user_id=user.id)
    assert user_for_api_token(session, token=token) is None  # stays revoked
    assert all(t.revoked_at is not None for t in session.scalars(select(ApiToken)))


def test_roles_and_access(session: Session) -> None:
    admin = create_user(session, email="kim@example.org", password=PASSWORD, role="admin")
    experimenter = create_user(
        session, email="lee@example.org", password=PASSWORD, role="experimenter"
    )
    one = create_study(session, name="one", scenarios=["d"], practice=False)
    two = create_study(session, name="two", scenarios=["d"], practice=False)
    [(p1, _)] = create_participants(session, study_id=one.id, n=1)
    [(p2, _)] = create_participants(session, study_id=two.id, n=1)
    [run1] = participant_runs(session, participant=p1)
    [run2] = participant_runs(session, participant=p2)

    assert has_permission(experimenter, Permission.MANAGE_STUDIES)
    assert has_permission(experimenter, Permission.READ_DATA)
    assert not has_permission(experimenter, Permission.MANAGE_ACCOUNTS)
    assert not has_permission(experimenter, Permission.MANAGE_JOBS)
    assert all(has_permission(admin, permission) for permission in Permission)
    with pytest.raises(accounts.Forbidden):
        require_permission(experimenter, Permission.MANAGE_ACCOUNTS)
    require_permission(admin, Permission.MANAGE_ACCOUNTS)
    for actor in (None, p1):
        assert not any(has_permission(actor, permission) for permission in Permission)

    # Which studies a user may work on is study.ownership's (tests/study/test_ownership.py).
    one.owner_id = experimenter.id
    session.commit()
    assert can_access_study(session, user=experimenter, study=one)
    assert not can_access_study(session, user=experimenter, study=two)
    assert can_access_study(session, user=admin, study=two)
    assert run1.study_id == one.id and run2.study_id == two.id
    disable_user(session, user_id=experimenter.id)
    assert not can_access_study(session, user=experimenter, study=one)
    assert not has_permission(experimenter, Permission.READ_DATA)


def test_the_accounts_migration_goes_down_and_up(db_url: str) -> None:
    upgrade(db_url)
    downgrade(db_url, "0001")
    engine = make_engine(db_url)
    try:
        assert not ACCOUNT_TABLES & set(inspect(engine).get_table_names())
        upgrade(db_url)
        assert set(inspect(engine).get_table_names()) >= ACCOUNT_TABLES
    finally:
        engine.dispose()


# --- giveway admin ------------------------------------------------------------------------


@pytest.fixture
def cli_url(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    url = f"sqlite:///{tmp_path / 'cli.sqlite3'}"
    monkeypatch.setenv("GIVEWAY_DATABASE_URL", url)
    get_settings.cache_clear()
    yield url
    get_settings.cache_clear()


def _user(url: str, email: str) -> User | None:
    engine = make_engine(url)
    try:
        with make_session_factory(engine)() as session:
            return accounts.user_by_email(session, email=email)
    finally:
        engine.dispose()


def test_admin_create_user_prompts_twice_and_never_echoes_the_password(cli_url: str) -> None:
    runner = CliRunner()
    args = ["admin", "create-user", "--email", "root@example.org", "--role", "admin"]
    result = runner.invoke(app, args, input=f"{PASSWORD}\n{PASSWORD}\n")
    assert result.exit_code == 0, result.output
    assert "created admin root@example.org" in result.output
    assert PASSWORD not in result.output
    user = _user(cli_url, "root@example.org")
    assert user is not None and user.role == "admin"

    mismatch = runner.invoke(
        app,
        ["admin", "create-user", "--email", "two@example.org", "--role", "experimenter"],
        input=f"{PASSWORD}\nsomething else\n{PASSWORD}\n{PASSWORD}\n",
    )
    assert mismatch.exit_code == 0 and "do not match" in mismatch.output.lower()
    short = runner.invoke(
        app,
        ["admin", "create-user", "--email", "x@example.org", "--role", "admin", "--password-stdin"],
        input="short\n",
    )
    assert short.exit_code == 1 and "password needs" in short.output
    assert _user(cli_url, "x@example.org") is None


def test_admin_list_users_and_create_token(cli_url: str) -> None:
    runner = CliRunner()
    args = ["admin", "create-user", "--email", "ops@example.org", "--role", "experimenter"]
    result = runner.invoke(app, [*args, "--password-stdin"], input=f"{PASSWORD}\n")
    assert result.exit_code == 0, result.output
    listed = runner.invoke(app, ["admin", "list-users"])
    assert listed.exit_code == 0 and "experimenter\tactive\tops@example.org" in listed.stdout
    made = runner.invoke(app, ["admin", "create-token", "--email", "ops@example.org"])
    assert made.exit_code == 0, made.output
    token = made.stdout.strip()
    engine = make_engine(cli_url)
    with make_session_factory(engine)() as session:
        user = user_for_api_token(session, token=token)
        assert user is not None and user.email == "ops@example.org"
    engine.dispose()
    missing = runner.invoke(app, ["admin", "create-token", "--email", "who@example.org"])
    assert missing.exit_code == 1 and "no user" in missing.output


@pytest.mark.parametrize("weak", ["aaaaaaaaaa", "1111111111", "password123", "qwertyuiop12"])
def test_common_and_trivially_weak_passwords_are_refused(session: Session, weak: str) -> None:
    with pytest.raises(accounts.InvalidAccount, match="too easy to guess"):
        create_user(session, email="weak@example.org", password=weak, role="experimenter")
    user = create_user(session, email="weak@example.org", password=PASSWORD, role="experimenter")
    with pytest.raises(accounts.InvalidAccount, match="too easy to guess"):
        accounts.set_password(session, user_id=user.id, new_password=weak)
    with pytest.raises(accounts.InvalidAccount, match="too easy to guess"):
        create_user(session, email="weakling@example.org", password="weakling@example.org",
                    role="experimenter")  # fmt: skip
