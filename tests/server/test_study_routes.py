"""The experimenters' API on recorded data: studies, links, open links, monitor, stats,
the streamed export (byte for byte ``stream_export``), the replay and the condition."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session, sessionmaker

import study
from study.export_formats import FORMATS, stream_export
from study.tokens import user_for_api_token
from tests.server.job_helpers import api_token
from tests.study.recorded import record_bot_study


@pytest.fixture
def reader(sessions: sessionmaker[Session]) -> dict[str, str]:
    return api_token(sessions, role="experimenter")


@pytest.fixture
def recorded(sessions: sessionmaker[Session], reader: dict[str, str]) -> int:
    """A recorded study owned by ``reader`` (experimenters see only their own studies)."""
    study_id = record_bot_study(sessions, scenarios=("a",), participants=2)
    with sessions() as session:
        owner = user_for_api_token(session, token=reader["Authorization"].split()[1])
        assert owner is not None
        study.get_study(session, study_id=study_id).owner_id = owner.id
        session.commit()
    return study_id


def test_create_edit_links_and_close_a_study(client: TestClient, reader: dict[str, str]) -> None:
    body = {
        "name": "pilot",
        "scenarios": ["a", "d"],
        "runs_per_scenario": 2,
        "practice": True,
        "consent_text": "ok?",
        "crowd_overrides": {"*": {"crowd_size": 10}},
    }
    made = client.post("/api/studies", json=body, headers=reader)
    assert made.status_code == 201, made.text
    study_id = made.json()["id"]
    bad = client.put(f"/api/studies/{study_id}", json={"scenarios": ["zz"]}, headers=reader)
    assert bad.status_code == 422
    edited = client.put(
        f"/api/studies/{study_id}", json={"runs_per_scenario": 3, "name": "pilot 2"}, headers=reader
    )
    assert edited.json()["runs_per_scenario"] == 3 and edited.json()["scenario_order"] == ["a", "d"]
    links = client.post(
        f"/api/studies/{study_id}/links", json={"n": 2, "labels": ["p1", None]}, headers=reader
    ).json()["links"]
    assert [link["label"] for link in links] == ["p1", None]
    token = links[0]["url"].rsplit("/p/", 1)[1]
    state = client.get(f"/api/participant/{token}").json()
    assert state["progress"]["total"] == 1 + 2 * 3  # practice + 2 scenarios x 3 runs
    assert (
        client.post(f"/api/studies/{study_id}/close", headers=reader).json()["status"] == "closed"
    )
    refused = client.post(f"/api/studies/{study_id}/links", json={"n": 1}, headers=reader)
    assert refused.status_code == 409


def test_an_open_link_makes_a_participant_per_visit_and_keeps_labels_to_their_browser(
    client: TestClient, reader: dict[str, str], sessions: sessionmaker[Session]
) -> None:
    study_id = client.post(
        "/api/studies", json={"name": "open", "scenarios": ["a"]}, headers=reader
    ).json()["id"]
    url = client.post(f"/api/studies/{study_id}/open-link", headers=reader).json()["url"]
    path = url.split("testserver", 1)[1]

    def visit(label: str | None, fresh: bool = True) -> str:
        if fresh:
            client.cookies.clear()
        query = "" if label is None else f"?label={label}"
        response = client.get(path + query, follow_redirects=False)
        assert response.status_code == 303, response.text
        return str(response.headers["location"])

    first = visit("PANEL-1")
    cookies = dict(client.cookies)
    client.cookies.clear()  # another browser, same panel id: refused, nobody's link changes
    assert client.get(path + "?label=PANEL-1").status_code == 409
    client.cookies.update(cookies)
    assert visit("PANEL-1", fresh=False) == first  # the first browser resumes, same token
    visit(None)
    visit(None)
    rows = client.get(f"/api/studies/{study_id}/monitor", headers=reader).json()["participants"]
    assert sorted(r["label"] or "" for r in rows) == ["", "", "PANEL-1"]
    sneaky = visit("bot-sneaky")  # a label is only text: never a bot
    with sessions() as session:
        made = study.participant_for_token(session, token=sneaky.rsplit("/", 1)[1])
        assert made is not None and not made.is_bot
    client.post(f"/api/studies/{study_id}/close", headers=reader)
    assert client.get(path + "?label=PANEL-2").status_code == 409
    client.cookies.update(cookies)
    assert visit("PANEL-1", fresh=False) == first  # a returning visitor still resumes
    client.delete(f"/api/studies/{study_id}/open-link", headers=reader)
    assert client.get(path).status_code == 404


def test_monitor_and_stats_of_a_recorded_study(
    client: TestClient, reader: dict[str, str], recorded: int
) -> None:
    rows = client.get(f"/api/studies/{recorded}/monitor", headers=reader).json()["participants"]
    assert [r["state"] for r in rows] == ["completed", "completed"]
    assert all(r["decisions"] > 0 and r["runs_done"] == r["runs_total"] == 1 for r in rows)
    stats = client.get(f"/api/studies/{recorded}/stats", headers=reader).json()
    assert stats["rows"] == sum(r["decisions"] for r in rows)
    assert stats["balance"]["C"] + stats["balance"]["D"] == stats["rows"]
    assert set(stats["by_decided_by"]) == {"bot"} and stats["reaction_time"]["n"] == 0
    one = client.get(
        f"/api/studies/{recorded}/stats?participant={rows[0]['id']}", headers=reader
    ).json()
    assert one["rows"] == rows[0]["decisions"]


@pytest.mark.parametrize("fmt", FORMATS)
def test_the_streamed_export_equals_stream_export(
    client: TestClient,
    reader: dict[str, str],
    recorded: int,
    sessions: sessionmaker[Session],
    fmt: str,
) -> None:
    with sessions() as session:
        participant = study.list_studies(session)[0].participants[0].id
        filters: dict[str, Any] = {
            "study_id": recorded,
            "scenario": "a",
            "participant_id": participant,
        }
        expected = b"".join(stream_export(study.decision_rows(session, **filters), fmt))
    response = client.get(
        f"/api/studies/{recorded}/export",
        params={"format": fmt, "scenario": "a", "participant": participant},
        headers=reader,
    )
    assert response.status_code == 200
    assert response.content == expected and len(expected) > 100
    assert (
        f'decisions.{"jsonl" if fmt == "jsonl" else fmt}"'
        in response.headers["content-disposition"]
    )
    unknown = client.get(f"/api/studies/{recorded}/export?format=xlsx", headers=reader)
    assert unknown.status_code == 422


def test_replay_rebuilds_every_game_exactly(
    client: TestClient, reader: dict[str, str], recorded: int, sessions: sessionmaker[Session]
) -> None:
    with sessions() as session:
        run = study.list_studies(session)[0].participants[0].runs[0]
        moves = study.run_moves(session, run_id=run.id)
    playback = client.get(f"/api/runs/{run.id}/replay", headers=reader).json()
    games = playback["games"]
    assert [g["decision"]["label"] for g in games] == moves
    assert playback["max_feature_diff"] == 0.0 and playback["end"] is not None
    assert all(playback["frames"][g["frame"]]["pending"] for g in games)
    assert {"RCC", "ODD", "delta_mission"} <= set(games[0]["payoffs"])
    again = client.get(f"/api/runs/{run.id}/replay", headers=reader).json()
    assert again["games"] == games  # deterministic (and served from the cache)


def test_the_condition_needs_an_admin_and_a_model(
    client: TestClient, sessions: sessionmaker[Session], reader: dict[str, str]
) -> None:
    admin = api_token(sessions)
    study_id = client.post(
        "/api/studies", json={"name": "model", "scenarios": ["a"]}, headers=reader
    ).json()["id"]
    path = f"/api/studies/{study_id}/condition"
    assert client.put(path, json={"decider": "model"}, headers=reader).status_code == 403
    assert client.put(path, json={"decider": "robot"}, headers=admin).status_code == 422
    assert (
        client.put(path, json={"decider": "model", "model_id": 999}, headers=admin).status_code
        == 422
    )
    made = client.put(path, json={"decider": "model", "allow_override": True}, headers=admin)
    assert made.json()["decider"] == "model" and made.json()["allow_override"] is True
