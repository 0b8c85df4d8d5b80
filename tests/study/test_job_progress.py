"""A running job's message counts its work and says about how long is left."""

from __future__ import annotations

from pathlib import Path

import pytest
from sqlalchemy.orm import Session, sessionmaker

from study.job_tasks import JobContext, format_duration, time_left_s
from study.jobs import create_job, get_job, start_job


class Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def test_time_left_is_the_pace_so_far_scaled_to_the_work_left() -> None:
    assert time_left_s(0.25, 30.0) == pytest.approx(90.0)
    assert time_left_s(0.5, 30.0) == pytest.approx(30.0)
    assert time_left_s(0.005, 30.0) is None  # too little done to tell
    assert time_left_s(0.5, 1.0) is None  # too early to tell
    assert time_left_s(1.0, 30.0) is None


def test_durations_read_as_a_person_would_say_them() -> None:
    assert format_duration(44.6) == "45 s"
    assert format_duration(200) == "3 min 20 s"
    assert format_duration(1250) == "20 min"
    assert format_duration(7500) == "2 h 05 min"


def test_the_stored_message_carries_the_estimate(
    sessions: sessionmaker[Session], tmp_path: Path
) -> None:
    with sessions() as session:
        job = create_job(session, kind="train", params={"learner": "svm"})
        start_job(session, job_id=job.id, worker_id="here:1", worker_pid=1)
    clock = Clock()
    context = JobContext(job.id, sessions, tmp_path, progress_interval_s=0, clock=clock)
    context.progress(0.0, "SVM halving: round 1/5 on 250 rows, cells 0/132 · folds 0/1980")
    with sessions() as session:
        assert get_job(session, job_id=job.id).message.endswith("folds 0/1980")
    clock.now += 40.0
    context.progress(0.2, "SVM halving: round 2/5 on 612 rows, cells 3/44 · folds 1350/1980")
    with sessions() as session:
        stored = get_job(session, job_id=job.id)
    assert stored.progress == pytest.approx(0.2)
    assert stored.message == (
        "SVM halving: round 2/5 on 612 rows, cells 3/44 · folds 1350/1980 · about 2 min 40 s left"
    )
    assert context.history[-1] == (0.2, stored.message)
