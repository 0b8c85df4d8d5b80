"""Browser login: cookies and their flags, CSRF on state changes, throttling, no clear passwords."""

from __future__ import annotations

import logging
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from server.app import create_app
from server.settings import Settings
from study.accounts import LOGIN_MAX_FAILURES, create_user
from study.db import make_engine, make_session_factory
from study.models import Base
from tests.live_server import free_port
from tests.server.job_helpers import serve_process, stop

PASSWORD = "a long secret phrase 42"
NEW_PASSWORD = "another long secret 77"


@pytest.fixture
def admin(sessions: sessionmaker[Session]) -> str:
    with sessions() as session:
        create_user(session, email="ada@example.org", password=PASSWORD, role="admin")
    return "ada@example.org"


def log_in(client: TestClient, email: str, password: str = PASSWORD) -> dict[str, str]:
    response = client.post("/api/auth/login", json={"email": email, "password": password})
    assert response.status_code == 200, response.text
    return {"X-CSRF-Token": response.json()["csrf_token"]}


def test_login_sets_an_httponly_lax_session_cookie_and_a_readable_csrf_cookie(
    client: TestClient, admin: str
) -> None:
    response = client.post("/api/auth/login", json={"email": admin, "password": PASSWORD})
    assert response.status_code == 200
    cookies = {c.split("=", 1)[0]: c for c in response.headers.get_list("set-cookie")}
    session_cookie = cookies["gw_session"].lower()
    assert "httponly" in session_cookie and "samesite=lax" in session_cookie
    assert "secure" not in session_cookie  # plain http here; see the https test
    assert "httponly" not in cookies["gw_csrf"].lower()
    assert response.json()["user"]["email"] == admin
    assert client.get("/api/auth/me").json()["user"]["role"] == "admin"


def test_cookies_are_secure_over_https(settings: Settings, admin: str) -> None:
    with TestClient(create_app(settings), base_url="https://testserver") as client:
        response = client.post("/api/auth/login", json={"email": admin, "password": PASSWORD})
        assert response.status_code == 200
        for cookie in response.headers.get_list("set-cookie"):
            assert "secure" in cookie.lower()


def test_state_changes_with_a_cookie_need_the_csrf_token(client: TestClient, admin: str) -> None:
    csrf = log_in(client, admin)
    study = {"name": "csrf", "scenarios": ["a"]}
    assert client.get("/api/studies").status_code == 200  # reading needs none
    missing = client.post("/api/studies", json=study)
    assert missing.status_code == 403 and missing.json()["detail"]["code"] == "csrf_failed"
    wrong = client.post("/api/studies", json=study, headers={"X-CSRF-Token": "x" * 43})
    assert wrong.status_code == 403
    assert client.post("/api/studies", json=study, headers=csrf).status_code == 201
    assert client.post("/api/auth/logout").status_code == 403  # logout is a change too
    assert client.post("/api/auth/logout", headers=csrf).json() == {"logged_out": True}
    assert client.get("/api/studies").status_code == 401


def test_failed_logins_are_throttled_per_email_and_address(settings: Settings, admin: str) -> None:
    app = create_app(settings)
    with TestClient(app, client=("10.0.0.1", 1000)) as client:
        for _ in range(5):
            bad = client.post("/api/auth/login", json={"email": admin, "password": "wrong" * 3})
            assert bad.status_code == 401
        blocked = client.post("/api/auth/login", json={"email": admin, "password": PASSWORD})
        assert blocked.status_code == 429  # even the right password, nothing verified
        assert int(blocked.headers["retry-after"]) > 0
    with TestClient(app, client=("10.0.0.2", 1000)) as elsewhere:  # nobody locks Ada out
        log_in(elsewhere, admin)


def test_one_address_trying_many_emails_is_throttled(settings: Settings, admin: str) -> None:
    with TestClient(create_app(settings), client=("10.0.0.3", 1000)) as client:
        codes = [
            client.post(
                "/api/auth/login", json={"email": f"u{i}@example.org", "password": "w" * 12}
            ).status_code
            for i in range(31)
        ]
    assert codes[:30] == [401] * 30 and codes[30] == 429


def _database_text(sessions: sessionmaker[Session]) -> str:
    """Every value of every table, as one string."""
    parts: list[str] = []
    with sessions() as session:
        for table in Base.metadata.sorted_tables:
            parts.extend(repr(tuple(row)) for row in session.execute(select(table)))
    return "\n".join(parts)


def test_passwords_are_never_stored_logged_or_echoed(
    client: TestClient,
    admin: str,
    sessions: sessionmaker[Session],
    caplog: pytest.LogCaptureFixture,
) -> None:
    caplog.set_level(logging.DEBUG)
    csrf = log_in(client, admin)
    answers = [
        client.post(
            "/api/users",
            json={"email": "bo@example.org", "password": NEW_PASSWORD, "role": "experimenter"},
            headers=csrf,
        ),
        client.post("/api/users", json={"email": "x@example.org", "password": "short!"}),
        client.post("/api/auth/login", json={"email": admin, "password": NEW_PASSWORD}),
        client.post("/api/auth/login", json={"email": "bo@example.org", "password": 12345}),
    ]
    assert answers[0].status_code == 201
    user = answers[0].json()
    reset = client.patch(f"/api/users/{user['id']}", json={"password": PASSWORD}, headers=csrf)
    answers.append(reset)
    assert reset.status_code == 200
    stored = _database_text(sessions)
    assert "argon2id" in stored  # the hashes are there ...
    for secret in (PASSWORD, NEW_PASSWORD, "short!"):  # ... never the passwords
        assert secret not in stored
        assert secret not in caplog.text
        assert not any(secret in a.text for a in answers)


def test_concurrent_wrong_logins_check_at_most_the_limit_of_passwords(
    client: TestClient, admin: str
) -> None:
    """Every attempt is counted before its check: 40 at once get 5 checks (401), 35 x 429."""

    def attempt(_: int) -> int:
        return client.post(
            "/api/auth/login", json={"email": admin, "password": "wrong password 1"}
        ).status_code

    with ThreadPoolExecutor(max_workers=40) as pool:
        codes = list(pool.map(attempt, range(40)))
    assert codes.count(401) == LOGIN_MAX_FAILURES, codes
    assert codes.count(429) == 40 - LOGIN_MAX_FAILURES


def test_forwarded_for_is_believed_only_from_a_trusted_proxy(
    settings: Settings, admin: str
) -> None:
    wrong = {"email": admin, "password": "wrong password 1"}

    def codes(app_settings: Settings) -> list[int]:
        with TestClient(create_app(app_settings), client=("127.0.0.1", 1000)) as local:
            return [
                local.post(
                    "/api/auth/login", json=wrong, headers={"X-Forwarded-For": f"203.0.113.{i}"}
                ).status_code
                for i in range(7)
            ]

    # Untrusted (the default): a local peer's header changes nothing; 5 checks, then 429.
    assert codes(settings) == [401] * 5 + [429] * 2
    trusted = settings.model_copy(update={"trusted_proxies": "127.0.0.1/32"})
    assert codes(trusted) == [401] * 7  # seven clients behind the proxy, one try each


def test_giveway_serve_ignores_forwarded_for_from_a_local_peer(tmp_path: Path) -> None:
    """uvicorn's own proxy-header rewriting is off: X-Forwarded-For cannot dodge throttling."""
    port = free_port()
    database = f"sqlite:///{tmp_path / 'giveway.sqlite3'}"
    env = {"GIVEWAY_PORT": str(port), "GIVEWAY_DATABASE_URL": database,
           "GIVEWAY_DATA_DIR": str(tmp_path), "GIVEWAY_EMBEDDED_WORKER": "false"}  # fmt: skip
    process = serve_process(env, tmp_path / "serve.log")
    try:
        engine = make_engine(database)
        with make_session_factory(engine)() as session:
            create_user(session, email="ada@example.org", password=PASSWORD, role="admin")
        engine.dispose()
        wrong = {"email": "ada@example.org", "password": "wrong password 1"}
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=60) as http:
            codes = [
                http.post(
                    "/api/auth/login", json=wrong, headers={"X-Forwarded-For": f"198.51.100.{i}"}
                ).status_code
                for i in range(7)
            ]
    finally:
        stop(process)
    assert codes == [401] * 5 + [429] * 2
