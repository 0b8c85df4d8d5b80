"""Open links: nobody takes over another's label, floods are rate-limited, studies capped;
labels are validated and bots are made only by admins (or the CLI)."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import func, select
from sqlalchemy.orm import Session, sessionmaker
from starlette.websockets import WebSocketDisconnect

from server.settings import Settings
from study.models import Participant
from tests.server.job_helpers import api_token


@pytest.fixture
def manager(sessions: sessionmaker[Session]) -> dict[str, str]:
    return api_token(sessions, role="experimenter")


def open_study(client: TestClient, headers: dict[str, str], **fields: Any) -> tuple[int, str]:
    body = {"name": "open", "scenarios": ["a"], "practice": False, **fields}
    study_id = client.post("/api/studies", json=body, headers=headers).json()["id"]
    url = client.post(f"/api/studies/{study_id}/open-link", headers=headers).json()["url"]
    return study_id, url.split("testserver", 1)[1]


def count(sessions: sessionmaker[Session], study_id: int) -> int:
    with sessions() as session:
        query = select(func.count()).where(Participant.study_id == study_id)
        return int(session.scalar(query) or 0)


def test_a_second_browser_with_a_known_label_takes_nothing_over(
    client: TestClient, manager: dict[str, str], sessions: sessionmaker[Session]
) -> None:
    study_id, path = open_study(client, manager)
    first = client.get(f"{path}?label=P-1", follow_redirects=False)
    assert first.status_code == 303
    token = first.headers["location"].rsplit("/p/", 1)[1]
    holder_cookies = dict(client.cookies)
    client.post(f"/api/participant/{token}/consent")
    with client.websocket_connect(f"/ws/run/{token}") as holder:
        assert holder.receive_json()["type"] == "map"
        client.cookies.clear()  # another browser, the same (not secret) label
        second = client.get(f"{path}?label=P-1", follow_redirects=False)
        assert second.status_code == 409 and "already started" in second.text
        holder.send_json({"type": "ping"})  # the first holder's socket is still theirs
        while (reply := holder.receive_json())["type"] != "pong":
            assert reply["type"] in ("frame", "decision_request")
    assert client.get(f"/api/participant/{token}").status_code == 200  # their link works
    assert count(sessions, study_id) == 1
    client.cookies.update(holder_cookies)  # the first browser resumes with the same link
    again = client.get(f"{path}?label=P-1", follow_redirects=False)
    assert again.headers["location"] == f"/p/{token}"


def test_the_experimenter_releases_a_label_for_a_new_browser(
    client: TestClient, manager: dict[str, str]
) -> None:
    study_id, path = open_study(client, manager)
    old = client.get(f"{path}?label=P-2", follow_redirects=False).headers["location"]
    rows = client.get(f"/api/studies/{study_id}/monitor", headers=manager).json()["participants"]
    released = client.post(
        f"/api/studies/{study_id}/participants/{rows[0]['id']}/release", headers=manager
    )
    assert released.status_code == 200 and released.json()["released"]
    client.cookies.clear()
    new = client.get(f"{path}?label=P-2", follow_redirects=False)
    assert new.status_code == 303 and new.headers["location"] != old
    assert client.get(f"/api/participant/{old.rsplit('/', 1)[1]}").status_code == 404
    client.cookies.clear()  # released once: a third browser is refused again
    assert client.get(f"{path}?label=P-2", follow_redirects=False).status_code == 409


def test_cookieless_floods_are_rate_limited_per_address(
    settings: Settings, manager: dict[str, str], sessions: sessionmaker[Session]
) -> None:
    from server.app import create_app

    limited = settings.model_copy(update={"open_link_visits_per_minute": 10})
    with TestClient(create_app(limited)) as client:
        study_id, path = open_study(client, manager)
        codes = []
        for _ in range(25):
            client.cookies.clear()
            codes.append(client.get(path, follow_redirects=False))
        assert [r.status_code for r in codes[:10]] == [303] * 10
        refused = codes[10:]
        assert all(r.status_code == 429 for r in refused)
        assert int(refused[0].headers["retry-after"]) >= 1
        assert count(sessions, study_id) == 10


def test_a_study_takes_no_more_than_its_cap(
    client: TestClient, manager: dict[str, str], sessions: sessionmaker[Session]
) -> None:
    study_id, path = open_study(client, manager, max_participants=3)
    for _ in range(3):
        client.cookies.clear()
        assert client.get(path, follow_redirects=False).status_code == 303
    client.cookies.clear()
    full = client.get(path, follow_redirects=False)
    assert full.status_code == 409 and "full" in full.text
    links = client.post(f"/api/studies/{study_id}/links", json={"n": 1}, headers=manager)
    assert links.status_code == 409 and links.json()["detail"]["code"] == "study_full"
    assert count(sessions, study_id) == 3
    raised = client.put(f"/api/studies/{study_id}", json={"max_participants": 0}, headers=manager)
    assert raised.json()["max_participants"] is None  # 0: no cap
    assert (
        client.post(f"/api/studies/{study_id}/links", json={"n": 1}, headers=manager).status_code
        == 201
    )


def test_labels_are_validated_and_never_make_a_bot(
    client: TestClient, manager: dict[str, str], sessions: sessionmaker[Session]
) -> None:
    study_id, _ = open_study(client, manager)
    links = f"/api/studies/{study_id}/links"
    too_long = client.post(links, json={"n": 1, "labels": ["x" * 5000]}, headers=manager)
    assert too_long.status_code == 422
    control = client.post(links, json={"n": 1, "labels": ["a\nb"]}, headers=manager)
    assert control.status_code == 422
    made = client.post(links, json={"n": 1, "labels": ["bot-evil"]}, headers=manager)
    assert made.status_code == 201
    token = made.json()["links"][0]["url"].rsplit("/p/", 1)[1]
    with sessions() as session:
        [person] = session.scalars(select(Participant).where(Participant.study_id == study_id))
        assert person.external_label == "bot-evil" and not person.is_bot
    client.post(f"/api/participant/{token}/consent")
    with client.websocket_connect(f"/ws/run/{token}") as ws:
        ws.send_json({"type": "speed", "speed": 10})  # only bots may speed up
        while (reply := ws.receive_json())["type"] not in ("error", "speed"):
            pass
        assert reply == {"type": "error", "code": "forbidden",
                         "message": "only bot sessions change speed"}  # fmt: skip


def test_only_admins_make_bot_participants_over_http(
    client: TestClient, manager: dict[str, str], sessions: sessionmaker[Session]
) -> None:
    study_id, _ = open_study(client, manager)
    body = {"n": 2, "operator": "noisy-best-response"}
    assert (
        client.post(f"/api/studies/{study_id}/bots", json=body, headers=manager).status_code == 403
    )
    admin = api_token(sessions, role="admin")
    made = client.post(f"/api/studies/{study_id}/bots", json=body, headers=admin)
    assert made.status_code == 201, made.text
    with sessions() as session:
        bots = session.scalars(select(Participant).where(Participant.study_id == study_id))
        assert [(p.is_bot, p.external_label) for p in bots] == [
            (True, "bot-noisy-best-response-0"), (True, "bot-noisy-best-response-1"),
        ]  # fmt: skip
    bad = client.post(f"/api/studies/{study_id}/bots", json={"operator": "=HYPERLINK(1)"},
                      headers=admin)  # fmt: skip
    assert bad.status_code == 422


def test_the_open_link_label_may_not_be_a_lone_surrogate(
    client: TestClient, manager: dict[str, str]
) -> None:
    _, path = open_study(client, manager)
    response = client.get(f"{path}?label=%ED%A0%80", follow_redirects=False)
    assert response.status_code < 500
    with (
        pytest.raises(WebSocketDisconnect),
        client.websocket_connect("/ws/run/" + "%ED%A0%80" * 8) as ws,
    ):
        ws.receive_json()


def test_two_workers_together_allow_only_the_configured_visits(
    settings: Settings, manager: dict[str, str], sessions: sessionmaker[Session]
) -> None:
    """``--workers 2`` (or two hosts) share one budget: two apps on one database, the
    visits alternating between them, make 10 participants a minute, not 20."""
    from server.app import create_app

    limited = settings.model_copy(update={"open_link_visits_per_minute": 10})
    with TestClient(create_app(limited)) as one, TestClient(create_app(limited)) as two:
        study_id, path = open_study(one, manager)
        codes = []
        for visit in range(30):
            client = (one, two)[visit % 2]
            client.cookies.clear()
            codes.append(client.get(path, follow_redirects=False).status_code)
        assert codes.count(303) == 10 and codes[:10] == [303] * 10
        assert codes[10:] == [429] * 20
        assert count(sessions, study_id) == 10


def test_concurrent_processes_never_spend_the_same_token(
    settings: Settings, client: TestClient
) -> None:
    """Four engines (as four processes would) take tokens of one bucket at once: exactly
    the burst goes through."""
    import threading

    from study.db import make_engine, make_session_factory
    from study.rate_buckets import take_token

    engines = [make_engine(settings.resolved_database_url) for _ in range(4)]
    allowed: list[int] = []
    start = threading.Barrier(len(engines))

    def visit(engine: object) -> None:
        factory = make_session_factory(engine)  # type: ignore[arg-type]
        start.wait()
        for _ in range(10):
            with factory() as session:
                if take_token(session, key="test:10.0.0.1", per_minute=12, now=1000.0) == 0:
                    allowed.append(1)

    try:
        threads = [threading.Thread(target=visit, args=(e,)) for e in engines]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    finally:
        for engine in engines:
            engine.dispose()
    assert len(allowed) == 12  # the burst, from 40 attempts at the same instant


def test_a_bucket_refills_at_its_rate(settings: Settings, client: TestClient) -> None:
    from study.db import make_engine, make_session_factory
    from study.rate_buckets import take_token

    engine = make_engine(settings.resolved_database_url)
    try:
        with make_session_factory(engine)() as session:
            waits = [take_token(session, key="k", per_minute=6, now=0.0) for _ in range(7)]
            assert waits[:6] == [0] * 6 and waits[6] == 10  # 6 a minute: one every 10 s
            assert take_token(session, key="k", per_minute=6, now=9.0) == 1
            assert take_token(session, key="k", per_minute=6, now=10.0) == 0
            assert take_token(session, key="other", per_minute=6, now=10.0) == 0
    finally:
        engine.dispose()
