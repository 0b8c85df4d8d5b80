"""Invalid Unicode is a 422 on every JSON route; only allowed Host headers are served."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session, sessionmaker

import study
from server.app import create_app
from server.settings import Settings
from study.accounts import create_user
from study.tokens import create_api_token

LONE = "\\ud800"  # as JSON spells it: Python decodes it into an unencodable str


@pytest.fixture
def admin_headers(sessions: sessionmaker[Session]) -> dict[str, str]:
    with sessions() as session:
        user = create_user(
            session, email="ada@example.org", password="a long secret phrase 42", role="admin"
        )
        token = create_api_token(session, user=user, name="t")
    return {"Authorization": f"Bearer {token}", "Content-Type": "application/json"}


def test_lone_surrogates_are_422_not_500(
    client: TestClient, admin_headers: dict[str, str], make_study: object
) -> None:
    links = make_study()  # type: ignore[operator]
    bodies = [
        ("/api/auth/login", f'{{"email": "a{LONE}@example.org", "password": "x"}}'),
        ("/api/auth/login", f'{{"email": "ada@example.org", "password": "pw{LONE}pw"}}'),
        ("/api/studies", f'{{"name": "s{LONE}", "scenarios": ["a"]}}'),
        ("/api/tokens", f'{{"name": "t{LONE}"}}'),
        (f"/api/studies/{links.study_id}/links", f'{{"n": 1, "labels": ["p{LONE}"]}}'),
        ("/api/users", f'{{"email": "b@example.org", "password": "p{LONE}", "role": "admin"}}'),
    ]
    for path, body in bodies:
        response = client.post(path, content=body.encode(), headers=admin_headers)
        assert response.status_code == 422, (path, response.status_code, response.text)
        assert response.json()["detail"][0]["type"] == "invalid_text"
    # A surrogate *pair* (an emoji spelled as two escapes) is valid text.
    fine = client.post(
        "/api/studies", content=b'{"name": "s \\ud83d\\ude00", "scenarios": ["a"]}',
        headers=admin_headers,
    )  # fmt: skip
    assert fine.status_code == 201 and fine.json()["name"] == "s \U0001f600"


@pytest.fixture
def local_app(tmp_path: Path) -> Iterator[tuple[Settings, TestClient]]:
    settings = Settings(
        data_dir=tmp_path / "data",
        database_url=f"sqlite:///{tmp_path / 'g.sqlite3'}",
        allowed_hosts="127.0.0.1,localhost",
    )
    with TestClient(create_app(settings), base_url="http://127.0.0.1:8000") as client:
        yield settings, client


def test_an_unknown_host_header_is_refused(local_app: tuple[Settings, TestClient]) -> None:
    _, client = local_app
    assert client.get("/api/health").status_code == 200
    assert client.get("/api/health", headers={"Host": "localhost:8000"}).status_code == 200
    evil = client.get("/api/studies/", headers={"Host": "evil.example"}, follow_redirects=False)
    assert evil.status_code == 400  # not a redirect to http://evil.example/…
    assert evil.headers["x-frame-options"] == "DENY"


def test_links_use_the_public_url_whatever_the_host(tmp_path: Path) -> None:
    settings = Settings(
        data_dir=tmp_path / "data",
        database_url=f"sqlite:///{tmp_path / 'g.sqlite3'}",
        allowed_hosts="*",
        public_url="https://study.example.org/",
    )
    with TestClient(create_app(settings)) as client:
        factory = client.app.state.session_factory  # type: ignore[attr-defined]
        with factory() as session:
            user = create_user(
                session, email="ada@example.org", password="a long secret phrase 42", role="admin"
            )
            headers = {"Authorization": f"Bearer {create_api_token(session, user=user, name='t')}"}
            made = study.create_study(session, name="s", scenarios=["a"], owner_id=user.id)
        response = client.post(
            f"/api/studies/{made.id}/links", json={"n": 1},
            headers={**headers, "Host": "evil.example"},
        )  # fmt: skip
        assert response.status_code == 201
        assert response.json()["links"][0]["url"].startswith("https://study.example.org/p/")


def test_the_public_urls_host_is_allowed(tmp_path: Path) -> None:
    settings = Settings(
        data_dir=tmp_path, allowed_hosts="127.0.0.1", public_url="https://study.example.org"
    )
    assert settings.allowed_host_names == ["127.0.0.1", "study.example.org"]
