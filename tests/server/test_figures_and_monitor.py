"""A job's figures are served from its own directory only; the monitor's session states."""

from __future__ import annotations

from datetime import timedelta
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session, sessionmaker

from server.live_view import IDLE_AFTER_S, LiveState, _state_of
from study.jobs import create_job, finish_job, start_job
from study.models import utcnow
from study.monitor import ParticipantProgress, RunProgress
from tests.server.job_helpers import api_token


@pytest.fixture
def figure_job(sessions: sessionmaker[Session], tmp_path: Path) -> int:
    figures = tmp_path / "job" / "figures"
    figures.mkdir(parents=True)
    (figures / "rf_oob.svg").write_text("<svg xmlns='http://www.w3.org/2000/svg'/>")
    (figures / "rf_oob.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    (tmp_path / "job" / "secret.svg").write_text("<svg/>")  # beside, not inside
    (figures / "link.svg").symlink_to(tmp_path / "job" / "secret.svg")
    with sessions() as session:
        job = create_job(session, kind="train", params={"learner": "rf"})
        start_job(session, job_id=job.id, worker_id="test:1", worker_pid=1)
        finish_job(session, job_id=job.id, result={"figures_dir": str(figures)})
        return job.id


def test_figures_are_served_from_the_jobs_directory_only(
    client: TestClient, sessions: sessionmaker[Session], figure_job: int
) -> None:
    admin = api_token(sessions)
    base = f"/api/jobs/{figure_job}/figures"
    listed = client.get(base, headers=admin).json()["figures"]
    assert listed == ["rf_oob.png", "rf_oob.svg"]  # not the link out of the directory
    svg = client.get(f"{base}/rf_oob.svg", headers=admin)
    assert svg.status_code == 200 and svg.headers["content-type"] == "image/svg+xml"
    assert "default-src 'none'" in svg.headers["content-security-policy"]
    assert client.get(f"{base}/rf_oob.png", headers=admin).headers["content-type"] == "image/png"
    for name in ("../secret.svg", "..%2Fsecret.svg", "link.svg", "report.json", "x.svg"):
        assert client.get(f"{base}/{name}", headers=admin).status_code == 404, name
    assert (
        client.get(f"/api/jobs/{figure_job + 1}/figures/rf_oob.svg", headers=admin).status_code
        == 404
    )
    experimenter = api_token(sessions, role="experimenter")
    assert client.get(f"{base}/rf_oob.svg", headers=experimenter).status_code == 403


def _person(**changes: object) -> ParticipantProgress:
    now = utcnow()
    run = RunProgress(1, 0, "a", False, "running", 2, now - timedelta(minutes=3), None, None)
    person = ParticipantProgress(
        id=1, label=None, created_at=now, consented_at=now, last_seen_at=now,
        completion_code=None, decisions=2, last_decision_at=now - timedelta(seconds=5),
        runs=[run],
    )  # fmt: skip
    for key, value in changes.items():
        setattr(person, key, value)
    return person


def test_monitor_states() -> None:
    now = utcnow()
    deciding = LiveState(attached=True, pending_index=2, sim_time=10.0, idle_s=1.0)
    running = LiveState(attached=True, pending_index=None, sim_time=10.0, idle_s=1.0)
    gone = LiveState(attached=False, pending_index=2, sim_time=10.0, idle_s=30.0)
    assert _state_of(_person(), deciding, now)[0] == "deciding"
    late = _person(last_decision_at=now - timedelta(seconds=IDLE_AFTER_S + 5))
    assert _state_of(late, deciding, now)[0] == "idle"
    assert _state_of(_person(), running, now)[0] == "playing"
    assert _state_of(_person(), gone, now)[0] == "dropped"
    assert _state_of(_person(), None, now)[0] == "dropped"  # running in the database only
    assert _state_of(_person(consented_at=None), None, now)[0] == "not started"
    assert _state_of(_person(completion_code="GW-1"), None, now)[0] == "completed"
