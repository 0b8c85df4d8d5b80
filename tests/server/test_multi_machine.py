"""Several machines: PostgreSQL for the data, Redis or PostgreSQL for the queue, and a
separate ``giveway worker`` process that runs the job the web app was given."""

from __future__ import annotations

import secrets
import socket
from collections.abc import Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session, sessionmaker

from server.app import create_app
from server.settings import Settings
from study.queue import JobQueue, QueueConfig
from tests.databases import throwaway_postgres
from tests.server.job_helpers import TINY_RF, api_token, poll, stop, worker_process
from tests.study.recorded import record_bot_study

pytestmark = pytest.mark.postgres


@pytest.fixture
def fresh_postgres(postgres_url: str) -> Iterator[str]:
    """A throw-away PostgreSQL database for this test."""
    with throwaway_postgres(postgres_url, "giveway_mm") as url:
        yield url


@pytest.fixture(params=[pytest.param("redis", marks=pytest.mark.redis), "postgresql"])
def broker(request: pytest.FixtureRequest, fresh_postgres: str) -> str:
    """The queue's URL: Redis, or PostgresHuey in the (fresh) application database."""
    if request.param == "redis":
        url: str = request.getfixturevalue("redis_url")
        return url
    return fresh_postgres


def test_a_job_submitted_to_the_web_app_runs_on_another_machine(
    fresh_postgres: str, broker: str, tmp_path: Path
) -> None:
    queue_name = f"giveway-mm-{secrets.token_hex(4)}"  # tests share the Redis database
    shared_models = tmp_path / "shared-models"  # e.g. an NFS mount on every machine
    settings = Settings(
        data_dir=tmp_path / "web",
        database_url=fresh_postgres,
        queue_url=broker,
        queue_name=queue_name,
        artifacts_dir=shared_models,
        embedded_worker=False,  # no consumer on the web machine
    )
    worker_env = {
        "GIVEWAY_DATABASE_URL": fresh_postgres,
        "GIVEWAY_QUEUE_URL": broker,
        "GIVEWAY_QUEUE_NAME": queue_name,
        "GIVEWAY_DATA_DIR": str(tmp_path / "worker"),  # the other machine's own disk
        "GIVEWAY_ARTIFACTS_DIR": str(shared_models),
    }
    with TestClient(create_app(settings)) as web:
        sessions: sessionmaker[Session] = web.app.state.session_factory  # type: ignore[attr-defined]
        admin = api_token(sessions)
        study_id = record_bot_study(sessions, participants=3)
        worker = worker_process(worker_env, tmp_path / "worker.log")
        try:
            params = {**TINY_RF, "dataset": {"study_id": study_id}, "name": "remote"}
            created = web.post("/api/jobs", json={"kind": "train", "params": params}, headers=admin)
            assert created.status_code == 201, created.text
            job_id = created.json()["id"]
            seen = poll(web, admin, job_id, lambda j: j["status"] in ("done", "failed"))
        finally:
            stop(worker)
            queue = JobQueue(
                QueueConfig(
                    database_url=fresh_postgres,
                    data_dir=tmp_path,
                    queue_url=broker,
                    name=queue_name,
                )
            )
            queue.huey.flush()
            queue.close()
        done = seen[-1]
        assert done["status"] == "done", (done["error"], (tmp_path / "worker.log").read_text())
        assert done["worker"] == f"{socket.gethostname()}:{worker.pid}"  # it ran over there
        progress = [j["progress"] for j in seen]
        assert progress == sorted(progress) and progress[-1] == 1.0
        [trained] = done["result"]["models"]
        assert done["result"]["report"]["scenario_table"]["overall"]["rf"] is not None
        listed = web.get("/api/models", headers=admin).json()["models"]
        assert [(m["id"], m["name"]) for m in listed] == [(trained["id"], "remote · rf")]
        assert Path(listed[0]["artifact_path"]).parent.parent == shared_models.resolve()
        assert (Path(listed[0]["artifact_path"]) / "model.pkl").is_file()
        assert not (tmp_path / "web" / "models").exists()
