"""The jobs API with a real consumer: progress, cancel, SIGKILLed workers, restarts."""

from __future__ import annotations

import os
import signal
import socket
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session, sessionmaker

from server.app import create_app
from server.consumer import ConsumerSupervisor
from server.settings import Settings
from study.db import make_engine, make_session_factory
from tests.live_server import free_port
from tests.server.job_helpers import (
    TINY_RF,
    api_token,
    generation,
    parent_pid,
    poll,
    serve_process,
    stop,
    wait_gone,
    worker_process,
)
from tests.study.recorded import record_bot_study

LONG_NEAT = {
    "learner": "neat",
    "regime": "simplification",
    "population": 20,
    "generations": 100_000,  # it is cancelled or killed long before
    "cv_folds": 3,
    "figures": False,
}


@pytest.fixture
def job_settings(database_url: str, tmp_path: Path) -> Settings:
    return Settings(
        data_dir=tmp_path / "data",
        database_url=database_url,
        job_heartbeat_s=0.2,
        job_stale_after_s=3.0,
        job_progress_interval_s=0.0,
        embedded_worker=False,
    )


@pytest.fixture
def web(job_settings: Settings) -> Iterator[TestClient]:
    with TestClient(create_app(job_settings)) as client:
        yield client


@pytest.fixture
def web_sessions(web: TestClient) -> sessionmaker[Session]:
    factory: sessionmaker[Session] = web.app.state.session_factory  # type: ignore[attr-defined]
    return factory


@pytest.fixture
def admin(web_sessions: sessionmaker[Session]) -> dict[str, str]:
    return api_token(web_sessions)


@pytest.fixture
def supervisor(job_settings: Settings, tmp_path: Path) -> Iterator[ConsumerSupervisor]:
    with ConsumerSupervisor(
        job_settings, log_file=tmp_path / "worker.log", restart_delay_s=0.2
    ) as running:
        yield running


def test_the_jobs_api_is_for_admins_only(
    web: TestClient, web_sessions: sessionmaker[Session], admin: dict[str, str]
) -> None:
    assert web.get("/api/jobs").status_code == 401
    assert web.get("/api/jobs", headers={"Authorization": "Bearer nonsense"}).status_code == 401
    experimenter = api_token(web_sessions, role="experimenter")
    assert web.get("/api/models", headers=experimenter).status_code == 403
    assert web.post("/api/jobs", json={"kind": "train"}, headers=experimenter).status_code == 403
    assert web.get("/api/jobs", headers=admin).json() == {"jobs": []}


def test_submit_list_get_and_cancel_a_queued_job(web: TestClient, admin: dict[str, str]) -> None:
    created = web.post("/api/jobs", json={"kind": "train", "params": TINY_RF}, headers=admin)
    assert created.status_code == 201, created.text
    job = created.json()
    assert job["status"] == "queued" and job["progress"] == 0.0 and job["result"] is None
    assert job["params"]["learner"] == "rf" and job["params"]["population"] == 500
    listed = web.get("/api/jobs", params={"status": "queued"}, headers=admin).json()["jobs"]
    assert [j["id"] for j in listed] == [job["id"]] and "result" not in listed[0]
    assert web.get(f"/api/jobs/{job['id']}", headers=admin).json()["status"] == "queued"
    for _ in range(2):  # idempotent
        cancelled = web.post(f"/api/jobs/{job['id']}/cancel", headers=admin)
        assert cancelled.status_code == 200 and cancelled.json()["status"] == "cancelled"
    bad = web.post("/api/jobs", json={"kind": "train", "params": {"cv_folds": 1}}, headers=admin)
    assert bad.status_code == 422 and bad.json()["detail"]["code"] == "invalid_job"
    assert "cv_folds" in bad.json()["detail"]["message"]
    assert web.post("/api/jobs", json={"kind": "sing"}, headers=admin).status_code == 422
    assert web.get("/api/jobs/999", headers=admin).status_code == 404
    assert web.post("/api/jobs/999/cancel", headers=admin).status_code == 404
    assert web.get("/api/jobs", params={"status": "asleep"}, headers=admin).status_code == 422
    assert web.post("/api/models/999/activate", headers=admin).status_code == 404


def test_a_train_job_runs_in_the_supervised_consumer_and_its_model_can_be_activated(
    web: TestClient,
    web_sessions: sessionmaker[Session],
    admin: dict[str, str],
    supervisor: ConsumerSupervisor,
) -> None:
    study_id = record_bot_study(web_sessions, participants=3)
    params = {**TINY_RF, "dataset": {"study_id": study_id}}
    job = web.post("/api/jobs", json={"kind": "train", "params": params}, headers=admin).json()
    seen = poll(web, admin, job["id"], lambda j: j["status"] not in ("queued", "running"))
    done = seen[-1]
    assert done["status"] == "done", done["error"]
    assert done["worker"] == f"{socket.gethostname()}:{supervisor.pid}"
    progress = [j["progress"] for j in seen]
    assert progress == sorted(progress) and progress[-1] == 1.0
    assert "running" in {j["status"] for j in seen}
    [trained] = done["result"]["models"]
    models = web.get("/api/models", headers=admin).json()["models"]
    assert [m["id"] for m in models] == [trained["id"]] and not models[0]["active"]
    assert models[0]["metrics"]["cv"]["accuracy"] is not None
    activated = web.post(f"/api/models/{trained['id']}/activate", headers=admin).json()
    assert activated["active"] and activated["job_id"] == job["id"]


def test_cancel_and_sigkill_of_running_neat_jobs(
    web: TestClient,
    web_sessions: sessionmaker[Session],
    admin: dict[str, str],
    supervisor: ConsumerSupervisor,
) -> None:
    study_id = record_bot_study(web_sessions, participants=2)
    params = {**LONG_NEAT, "dataset": {"study_id": study_id}}

    # Cancel: the job stops within one generation of the request.
    job = web.post("/api/jobs", json={"kind": "train", "params": params}, headers=admin).json()
    poll(web, admin, job["id"], lambda j: generation(j) >= 3, every_s=0.002)
    asked = web.post(f"/api/jobs/{job['id']}/cancel", headers=admin).json()
    final = poll(web, admin, job["id"], lambda j: j["status"] != "running")[-1]
    assert final["status"] == "cancelled"
    assert 0 <= generation(final) - generation(asked) <= 1, (asked["message"], final["message"])
    assert web.post(f"/api/jobs/{job['id']}/cancel", headers=admin).json()["status"] == "cancelled"

    # SIGKILL of the worker mid-job: failed with the reason, never running for ever.
    job = web.post("/api/jobs", json={"kind": "train", "params": params}, headers=admin).json()
    running = poll(web, admin, job["id"], lambda j: generation(j) >= 2)[-1]
    killed = supervisor.pid
    assert killed is not None and running["worker"].endswith(f":{killed}")
    os.kill(killed, signal.SIGKILL)
    failed = poll(web, admin, job["id"], lambda j: j["status"] != "running", timeout_s=20)[-1]
    assert failed["status"] == "failed"
    assert "SIGKILL" in failed["error"] and str(killed) in failed["error"]

    # The supervisor started a fresh consumer, which takes the next job.
    job = web.post("/api/jobs", json={"kind": "train", "params": params}, headers=admin).json()
    poll(web, admin, job["id"], lambda j: generation(j) >= 1)
    assert supervisor.restarts == 1 and supervisor.pid not in (None, killed)
    web.post(f"/api/jobs/{job['id']}/cancel", headers=admin)
    poll(web, admin, job["id"], lambda j: j["status"] == "cancelled")


def test_a_lost_worker_is_found_out_by_the_next_consumer(
    web: TestClient,
    web_sessions: sessionmaker[Session],
    admin: dict[str, str],
    job_settings: Settings,
    tmp_path: Path,
) -> None:
    study_id = record_bot_study(web_sessions, participants=2)
    env = {
        "GIVEWAY_DATABASE_URL": job_settings.resolved_database_url,
        "GIVEWAY_DATA_DIR": str(job_settings.data_dir),
        "GIVEWAY_JOB_HEARTBEAT_S": "0.2",
        "GIVEWAY_JOB_STALE_AFTER_S": "600",  # so it is the dead process that gives it away
    }
    lone = worker_process(env, tmp_path / "lone.log")  # no supervisor watches this one
    try:
        params = {**LONG_NEAT, "dataset": {"study_id": study_id}}
        job = web.post("/api/jobs", json={"kind": "train", "params": params}, headers=admin).json()
        poll(web, admin, job["id"], lambda j: generation(j) >= 1)
        lone.send_signal(signal.SIGKILL)
        lone.wait()
    finally:
        stop(lone)
    assert web.get(f"/api/jobs/{job['id']}", headers=admin).json()["status"] == "running"
    successor = worker_process(env, tmp_path / "successor.log")
    try:
        failed = poll(web, admin, job["id"], lambda j: j["status"] != "running", timeout_s=30)[-1]
    finally:
        stop(successor)
    assert failed["status"] == "failed"
    assert f":{lone.pid} is gone" in failed["error"]


def test_queued_jobs_survive_a_server_restart(job_settings: Settings, tmp_path: Path) -> None:
    with TestClient(create_app(job_settings)) as first:
        sessions: sessionmaker[Session] = first.app.state.session_factory  # type: ignore[attr-defined]
        admin = api_token(sessions)
        study_id = record_bot_study(sessions, participants=2)
        params = {**TINY_RF, "dataset": {"study_id": study_id}}
        job = first.post("/api/jobs", json={"kind": "train", "params": params}, headers=admin)
        job_id = job.json()["id"]
    # The server is down; nothing consumed the job.
    with TestClient(create_app(job_settings)) as second:
        assert second.get(f"/api/jobs/{job_id}", headers=admin).json()["status"] == "queued"
        with ConsumerSupervisor(job_settings, log_file=tmp_path / "worker.log"):
            done = poll(second, admin, job_id, lambda j: j["status"] not in ("queued", "running"))
        assert done[-1]["status"] == "done", done[-1]["error"]


def test_giveway_serve_starts_and_supervises_the_consumer(
    database_url: str, tmp_path: Path
) -> None:
    port = free_port()
    env = {
        "GIVEWAY_DATA_DIR": str(tmp_path / "data"),
        "GIVEWAY_DATABASE_URL": database_url,
        "GIVEWAY_PORT": str(port),
        "GIVEWAY_JOB_HEARTBEAT_S": "0.2",
    }
    url = f"http://127.0.0.1:{port}"
    for ending in (signal.SIGTERM, signal.SIGKILL):
        server = serve_process(env, tmp_path / "serve.log")
        try:
            engine = make_engine(database_url)
            admin = api_token(make_session_factory(engine))
            engine.dispose()
            params = {**TINY_RF, "dataset": {"scenario": "nowhere"}}
            job = httpx.post(
                f"{url}/api/jobs", json={"kind": "train", "params": params}, headers=admin
            ).json()
            deadline = time.monotonic() + 60
            while (state := httpx.get(f"{url}/api/jobs/{job['id']}", headers=admin).json())[
                "status"
            ] in ("queued", "running"):
                assert time.monotonic() < deadline, state
                time.sleep(0.1)
            assert state["status"] == "failed" and "no stored decisions" in state["error"]
            consumer = int(state["worker"].rsplit(":", 1)[1])
            assert parent_pid(consumer) == server.pid  # the consumer is serve's child
            server.send_signal(ending)
            server.wait(timeout=20)
            # Stopped or killed, serve leaves no consumer behind.
            assert wait_gone(consumer), f"consumer {consumer} outlived serve ({ending.name})"
        finally:
            stop(server)
