"""Jobs: parameters, the row's life cycle, the queue, cancel, dead workers, and the four bodies."""

from __future__ import annotations

import re
import secrets
import threading
import time
from collections.abc import Iterator
from datetime import timedelta
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import update
from sqlalchemy.orm import Session, sessionmaker

from study.job_tasks import run_job
from study.jobs import (
    InvalidJob,
    JobFinished,
    create_job,
    fail_stale_jobs,
    fail_worker_jobs,
    finish_job,
    get_job,
    list_jobs,
    report_progress,
    request_cancel,
    start_job,
)
from study.model_registry import activate_model, active_model, list_models
from study.models import Job
from study.queue import JobQueue, QueueConfig, make_huey, queue_kind
from tests.databases import throwaway_postgres
from tests.study.recorded import SHORT_RUNS, record_bot_study

TINY_RF = {"learner": "rf", "cv_folds": 3, "figures": False}
GENERATION = re.compile(r"(\d+)/(\d+)")


def _run(sessions: sessionmaker[Session], job_id: int, tmp_path: Path) -> str | None:
    return run_job(
        job_id, sessions, artifacts_dir=tmp_path / "models", heartbeat_s=0.2, progress_interval_s=0
    )


def _job(sessions: sessionmaker[Session], job_id: int) -> Job:
    with sessions() as session:
        return get_job(session, job_id=job_id)


def _watch(sessions: sessionmaker[Session], job_id: int, worker: threading.Thread) -> list[Job]:
    """Read the job row every few ms while ``worker`` runs; the states seen, in order."""
    seen = [_job(sessions, job_id)]
    worker.start()
    while worker.is_alive():
        seen.append(_job(sessions, job_id))
        time.sleep(0.005)
    worker.join()
    seen.append(_job(sessions, job_id))
    return seen


def test_parameters_are_validated_and_stored_with_their_defaults(session: Session) -> None:
    job = create_job(session, kind="train", params={"learner": "neat", "population": 20})
    assert job.status == "queued" and job.progress == 0.0 and not job.cancel_requested
    assert job.params["population"] == 20 and job.params["generations"] == 150
    assert job.params["dataset"] == {
        "study_id": None,
        "scenario": None,
        "participant_id": None,
        "decided_by": None,
        "include_practice": False,
    }
    with pytest.raises(InvalidJob, match="kind"):
        create_job(session, kind="dance", params={})
    with pytest.raises(InvalidJob, match="population"):
        create_job(session, kind="train", params={"population": 1})
    with pytest.raises(InvalidJob, match="Extra inputs"):
        create_job(session, kind="train", params={"learners": "rf"})
    with pytest.raises(InvalidJob, match="no model 99"):
        create_job(session, kind="simulate", params={"model_id": 99})
    with pytest.raises(InvalidJob, match="no study 7"):
        create_job(session, kind="train", params={"dataset": {"study_id": 7}})
    assert [j.id for j in list_jobs(session)] == [job.id]


def test_a_train_job_goes_queued_running_done_with_rising_progress(
    sessions: sessionmaker[Session], tmp_path: Path
) -> None:
    study_id = record_bot_study(sessions, participants=3)
    with sessions() as session:
        params = {**TINY_RF, "dataset": {"study_id": study_id}, "name": "pilot"}
        job_id = create_job(session, kind="train", params=params).id
    seen = _watch(
        sessions, job_id, threading.Thread(target=_run, args=(sessions, job_id, tmp_path))
    )
    statuses = [s.status for s in seen]
    assert statuses[0] == "queued" and statuses[-1] == "done"
    assert "running" in statuses
    assert statuses == sorted(statuses, key=["queued", "running", "done"].index)
    progress = [s.progress for s in seen]
    assert progress == sorted(progress) and progress[-1] == 1.0
    assert len(set(progress)) >= 3, f"progress should move in steps: {sorted(set(progress))}"
    done = seen[-1]
    assert done.error is None and done.result is not None
    assert done.started_at is not None and done.finished_at is not None
    assert done.result["n_decisions"] > 20
    [summary] = done.result["models"]
    assert summary["learner"] == "rf" and summary["name"] == "pilot · rf"
    assert done.result["report"]["cv"]["rf"]["n_splits"] == 3
    with sessions() as session:
        [model] = list_models(session)
        assert model.id == summary["id"] and model.job_id == job_id and not model.active
        assert (Path(model.artifact_path) / "model.pkl").is_file()
        assert len(model.dataset_fingerprint) == 64
        assert activate_model(session, model_id=model.id).active
        active = active_model(session)
        assert active is not None and active.id == model.id


def test_cancelling_a_running_neat_job_stops_it_within_one_generation(
    sessions: sessionmaker[Session], tmp_path: Path
) -> None:
    study_id = record_bot_study(sessions, participants=2)
    params = {
        "learner": "neat",
        "regime": "simplification",
        "population": 20,
        "generations": 100_000,  # far more than it will run
        "cv_folds": 3,
        "figures": False,
        "dataset": {"study_id": study_id},
    }
    with sessions() as session:
        job_id = create_job(session, kind="train", params=params).id
    worker = threading.Thread(target=_run, args=(sessions, job_id, tmp_path))
    worker.start()
    deadline = time.monotonic() + 60
    while True:
        match = GENERATION.search(_job(sessions, job_id).message)
        if match and int(match[1]) >= 3:
            break
        assert time.monotonic() < deadline, "NEAT did not get going"
        time.sleep(0.002)
    with sessions() as session:
        asked = request_cancel(session, job_id=job_id)
    worker.join(timeout=30)
    assert not worker.is_alive()
    generation_at_request = int(GENERATION.search(asked.message)[1])  # type: ignore[index]
    final = _job(sessions, job_id)
    assert final.status == "cancelled" and final.cancel_requested
    generation_at_stop = int(GENERATION.search(final.message)[1])  # type: ignore[index]
    assert 0 <= generation_at_stop - generation_at_request <= 1, (asked.message, final.message)
    assert final.message.startswith("cancelled")
    with sessions() as session:
        assert list_models(session) == []
        assert finish_job(session, job_id=job_id, result={}).status == "cancelled"  # no-op
        assert request_cancel(session, job_id=job_id).status == "cancelled"  # idempotent
    assert not (tmp_path / "models" / f"job-{job_id}").exists()


def test_a_job_cancelled_while_queued_never_runs(
    sessions: sessionmaker[Session], tmp_path: Path
) -> None:
    with sessions() as session:
        job_id = create_job(session, kind="train", params=TINY_RF).id
        assert request_cancel(session, job_id=job_id).status == "cancelled"
    assert _run(sessions, job_id, tmp_path) is None
    with sessions() as session:
        job = get_job(session, job_id=job_id)
        assert job.status == "cancelled" and job.started_at is None
        assert start_job(session, job_id=job_id, worker_id="w:1", worker_pid=1) is None


def test_a_failing_body_leaves_the_job_failed_with_its_reason(
    sessions: sessionmaker[Session], tmp_path: Path
) -> None:
    with sessions() as session:
        params = {**TINY_RF, "dataset": {"scenario": "z"}}
        job_id = create_job(session, kind="train", params=params).id
    assert _run(sessions, job_id, tmp_path) == "failed"
    job = _job(sessions, job_id)
    assert job.error is not None and job.error.startswith("ValueError: no stored decisions")
    assert job.result is not None and "Traceback" in job.result["traceback"]
    with sessions() as session, pytest.raises(JobFinished):
        request_cancel(session, job_id=job_id)


def test_a_silent_or_dead_worker_leaves_its_job_failed_never_running(session: Session) -> None:
    silent = create_job(session, kind="train", params=TINY_RF).id
    dead = create_job(session, kind="train", params=TINY_RF).id
    fresh = create_job(session, kind="train", params=TINY_RF).id
    for job_id, worker in ((silent, "host:11"), (dead, "host:12"), (fresh, "host:13")):
        assert start_job(session, job_id=job_id, worker_id=worker, worker_pid=1) is not None
    assert report_progress(session, job_id=fresh, fraction=0.4, message="going")
    assert report_progress(session, job_id=fresh, fraction=0.1, message="back?")
    assert get_job(session, job_id=fresh).progress == 0.4  # never decreases
    earlier = get_job(session, job_id=silent).heartbeat_at
    assert earlier is not None
    session.execute(
        update(Job).where(Job.id == silent).values(heartbeat_at=earlier - timedelta(seconds=120))
    )
    session.commit()
    assert fail_stale_jobs(session, stale_after_s=60) == [silent]
    assert fail_worker_jobs(session, worker_id="host:12", reason="worker 12 was killed") == [dead]
    failed = get_job(session, job_id=silent)
    assert failed.status == "failed" and failed.error is not None
    assert "no heartbeat for 120 s" in failed.error and "host:11" in failed.error
    assert get_job(session, job_id=dead).error == "worker 12 was killed"
    assert get_job(session, job_id=fresh).status == "running"
    # A worker that comes back after its job was failed cannot flip it to done.
    assert not report_progress(session, job_id=silent, fraction=0.9, message="late")
    assert finish_job(session, job_id=silent, result={"late": True}).status == "failed"


def test_queue_urls_pick_the_broker(tmp_path: Path) -> None:
    assert queue_kind(None) == "sqlite"
    assert queue_kind("sqlite:////tmp/q.sqlite3") == "sqlite"
    assert queue_kind("redis://127.0.0.1:6379/0") == "redis"
    assert queue_kind("postgresql+psycopg://u@h/db") == "postgresql"
    with pytest.raises(ValueError, match="GIVEWAY_QUEUE_URL"):
        queue_kind("amqp://broker")
    config = QueueConfig(database_url="sqlite://", data_dir=tmp_path)
    huey = make_huey(config)
    assert type(huey).__name__ == "SqliteHuey"
    assert huey.storage.filename == str(tmp_path / "queue.sqlite3")
    assert not huey.results and not huey.store_intermediate_errors


@pytest.fixture(
    params=[
        "sqlite",
        pytest.param("redis", marks=pytest.mark.redis),
        pytest.param("postgresql", marks=pytest.mark.postgres),
    ]
)
def queue_url(request: pytest.FixtureRequest) -> Iterator[str | None]:
    """No URL (the SQLite file), a Redis database, or a fresh PostgreSQL database."""
    if request.param == "sqlite":
        yield None
    elif request.param == "redis":
        yield request.getfixturevalue("redis_url")
    else:
        with throwaway_postgres(request.getfixturevalue("postgres_url"), "giveway_queue") as url:
            yield url


def test_queued_jobs_survive_the_process_that_queued_them(
    sessions: sessionmaker[Session], tmp_path: Path, queue_url: str | None
) -> None:
    url = sessions.kw["bind"].url.render_as_string(hide_password=False)
    config = QueueConfig(
        database_url=url,
        data_dir=tmp_path,
        queue_url=queue_url,
        name=f"giveway-test-{secrets.token_hex(4)}",  # tests share the Redis database
        heartbeat_s=0.2,
        progress_interval_s=0,
    )
    web = JobQueue(config)
    with sessions() as session:
        job_id = web.submit(
            session, kind="train", params={**TINY_RF, "dataset": {"scenario": "z"}}
        ).id
    web.close()
    del web  # the server stops; the queue file stays

    worker = JobQueue(config)
    assert worker.pending_count() == 1
    task = worker.huey.dequeue()
    assert task is not None and task.args == (job_id,)
    worker.huey.execute(task)
    assert worker.pending_count() == 0
    worker.huey.flush()
    worker.close()
    job = _job(sessions, job_id)
    assert job.status == "failed" and job.worker_id is not None  # it ran, in the worker
    assert job.error is not None and "no stored decisions" in job.error


def test_train_score_simulate_agreement_on_data_recorded_by_bots(
    sessions: sessionmaker[Session], tmp_path: Path
) -> None:
    study_id = record_bot_study(sessions)
    dataset = {"study_id": study_id}

    def run(kind: str, params: dict[str, Any]) -> dict[str, Any]:
        with sessions() as session:
            job_id = create_job(session, kind=kind, params=params).id
        assert _run(sessions, job_id, tmp_path) == "done", _job(sessions, job_id).error
        result = _job(sessions, job_id).result
        assert result is not None
        return result

    trained = run("train", {**TINY_RF, "dataset": dataset})
    model_id = trained["models"][0]["id"]

    scored = run("score", {"model_id": model_id, "dataset": dataset})
    table = scored["table"]
    assert {s for s, n in table["n"].items() if n} == {"a", "b", "d"}
    assert 0.0 <= table["overall"]["rf"] <= 1.0
    assert scored["n_decisions"] == trained["n_decisions"]

    simulated = run(
        "simulate",
        {
            "model_id": model_id,
            "study_id": study_id,
            "scenarios": ["a", "d"],
            "runs_per_scenario": 2,
        },
    )
    rows = {(row["source"], row["scenario"]): row for row in simulated["table"]}
    assert set(rows) == {("model", "a"), ("model", "d"), ("bot", "a"), ("bot", "d")}
    assert simulated["overrides"]["a"] == SHORT_RUNS["*"]
    seeds = [r["seed"] for r in simulated["runs"]]
    assert len(set(seeds)) == len(seeds) == 4
    for (source, _), row in rows.items():
        assert row["n_runs"] == (2 if source == "model" else 4)
        for figure in ("mission_time_s", "time_delay_s", "social_cost", "contacts"):
            assert row[figure]["mean"] is not None and row[figure]["mean"] >= 0.0
        assert row["games_per_conflict"]["n_conflicts"] >= 1
        assert 0.0 <= row["cooperation_rate"] <= 1.0
        assert row["mission_time_s"]["mean"] <= SHORT_RUNS["*"]["time_limit_s"] + 1e-6

    agreed = run("agreement", {"model_id": model_id, "dataset": dataset})
    assert agreed["replay"] == {
        "runs": 12,
        "decisions": trained["n_decisions"],
        "max_feature_diff": 0.0,  # the replayed situations are exactly the stored ones
        "problems": [],
    }
    assert set(agreed["by_scenario"]) == {"a", "b", "d"}
    assert len(agreed["by_participant"]) == 4 and set(agreed["by_decided_by"]) == {"bot"}
    overall = agreed["overall"]
    assert overall["n"] == trained["n_decisions"]
    assert sum(map(sum, overall["confusion"]["matrix"])) == overall["n"]
    # Same situations, same model: agreement with the bots is the model's accuracy on them.
    assert overall["agreement"] == pytest.approx(table["overall"]["rf"])
    for scenario, tally in agreed["by_scenario"].items():
        assert tally["agreement"] == pytest.approx(table["accuracy"]["rf"][scenario])
