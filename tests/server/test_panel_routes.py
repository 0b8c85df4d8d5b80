"""Online panels over HTTP: the settings through ``PUT /api/studies/{id}``, the open link
reading the panel's id from ``panel_param``, and the URLs in the participant's state."""

from __future__ import annotations

from fastapi.testclient import TestClient
from sqlalchemy.orm import Session, sessionmaker

import study
from tests.server.job_helpers import api_token

DONE = "https://app.prolific.com/submissions/complete?cc={code}"
BACK = "https://app.prolific.com/submissions/complete?cc=CNOCONS"


def test_panel_settings_are_edited_with_exactly_their_field_names(
    client: TestClient, sessions: sessionmaker[Session]
) -> None:
    manager = api_token(sessions, role="experimenter")
    made = client.post("/api/studies", json={"name": "panel", "scenarios": ["a"]}, headers=manager)
    assert made.status_code == 201
    assert {k: made.json()[k] for k in ("panel_param", "completion_url", "return_url")} == {
        "panel_param": "label", "completion_url": None, "return_url": None,
    }  # fmt: skip
    study_id = made.json()["id"]
    settings = {"panel_param": "PROLIFIC_PID", "completion_url": DONE, "return_url": BACK,
                "idle_reminder_s": 15}  # fmt: skip
    edited = client.put(f"/api/studies/{study_id}", json=settings, headers=manager)
    assert edited.status_code == 200, edited.text
    assert {k: edited.json()[k] for k in settings} == settings
    assert client.get(f"/api/studies/{study_id}", headers=manager).json()["panel_param"] == (
        "PROLIFIC_PID"
    )
    for bad in ({"completion_url": "https://e.org/no-code"}, {"panel_param": "a b"},
                {"return_url": "mailto:x@e.org"}, {"idle_reminder_s": -5}):  # fmt: skip
        refused = client.put(f"/api/studies/{study_id}", json=bad, headers=manager)
        assert refused.status_code == 422, (bad, refused.text)
    assert client.get(f"/api/studies/{study_id}", headers=manager).json()["completion_url"] == DONE

    url = client.post(f"/api/studies/{study_id}/open-link", headers=manager).json()["url"]
    path = url.split("testserver", 1)[1]
    client.cookies.clear()
    visit = client.get(f"{path}?PROLIFIC_PID=abc&STUDY_ID=s1&label=ignored", follow_redirects=False)
    assert visit.status_code == 303, visit.text
    token = visit.headers["location"].rsplit("/p/", 1)[1]
    state = client.get(f"/api/participant/{token}").json()
    assert state["study"]["return_url"] == BACK and state["study"]["idle_reminder_s"] == 15
    assert state["study"]["completion_url"] is None  # not finished yet
    rows = client.get(f"/api/studies/{study_id}/monitor", headers=manager).json()["participants"]
    assert [r["label"] for r in rows] == ["abc"]


def test_a_finished_participant_gets_the_completion_url_with_their_code(
    client: TestClient, sessions: sessionmaker[Session]
) -> None:
    with sessions() as session:
        made = study.create_study(session, name="done", scenarios=["a"], practice=False,
                                  completion_url=DONE)  # fmt: skip
        [(participant, token)] = study.create_participants(session, study_id=made.id, n=1)
        participant.completion_code = "GW-TEST1"
        for run in study.participant_runs(session, participant=participant):
            run.status = "finished"
        session.commit()
    state = client.get(f"/api/participant/{token}").json()
    assert state["completed"] and state["completion_code"] == "GW-TEST1"
    assert state["study"]["completion_url"] == DONE.replace("{code}", "GW-TEST1")
