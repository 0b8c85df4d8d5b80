"""The task queue: a huey instance chosen by one URL, and the one task it carries.

``GIVEWAY_QUEUE_URL`` picks the broker (docs/jobs.md):

- unset, or ``sqlite:///path`` — ``SqliteHuey`` on a file (default
  ``$GIVEWAY_DATA_DIR/queue.sqlite3``): no server, one machine;
- ``redis://…`` / ``rediss://…`` / ``unix://…`` — ``RedisHuey``;
- ``postgresql://…`` (or a SQLAlchemy ``postgresql+psycopg://…`` URL) — ``PostgresHuey``
  (huey ≥ 3, psycopg 3.2+), which makes its ``huey_*`` tables in that database.

The queue carries job ids only; a job's parameters, state and result live in the ``jobs``
table (:mod:`study.jobs`).  The task never raises (the runner stores failures in the row),
so huey's retries and its result store stay out of the way: ``results=False``,
``store_intermediate_errors=False``, ``retries=0``.
"""

from __future__ import annotations

import logging
import os
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from huey import PostgresHuey, RedisHuey, SqliteHuey
from huey.api import Huey
from huey.consumer import Consumer
from huey.signals import SIGNAL_INTERRUPTED
from sqlalchemy import Engine, make_url
from sqlalchemy.orm import Session, sessionmaker

from study.db import data_dir, database_url, make_engine, make_session_factory
from study.jobs import create_job, fail_job, fail_worker_jobs
from study.models import Job

__all__ = [
    "QUEUE_FILE",
    "QueueConfig",
    "QueueUnavailable",
    "JobQueue",
    "make_huey",
]

log = logging.getLogger(__name__)

QUEUE_URL_ENV = "GIVEWAY_QUEUE_URL"
QUEUE_NAME_ENV = "GIVEWAY_QUEUE_NAME"
ARTIFACTS_DIR_ENV = "GIVEWAY_ARTIFACTS_DIR"
QUEUE_FILE = "queue.sqlite3"
TASK_NAME = "giveway.run_job"


class QueueUnavailable(RuntimeError):
    """The broker could not take the job (the job row is then marked failed)."""


@dataclass(frozen=True)
class QueueConfig:
    """Where jobs are queued and how their workers behave."""

    database_url: str
    data_dir: Path
    queue_url: str | None = None  # None: SqliteHuey on data_dir / queue.sqlite3
    name: str = "giveway"  # the huey name: one queue per name on a broker
    artifacts_dir: Path | None = None  # None: data_dir / "models"
    heartbeat_s: float = 5.0  # s between a running job's heartbeats
    stale_after_s: float = 60.0  # s without heartbeat before a running job is failed
    progress_interval_s: float = 0.5  # s between progress writes of a job

    @property
    def artifacts(self) -> Path:
        """Where train jobs write their model directories (shared by all workers)."""
        return (self.artifacts_dir or self.data_dir / "models").resolve()

    @classmethod
    def from_env(cls, env: Mapping[str, str] | None = None) -> QueueConfig:
        """From ``GIVEWAY_DATABASE_URL``, ``GIVEWAY_DATA_DIR``, ``GIVEWAY_QUEUE_URL``, …"""
        env = os.environ if env is None else env
        artifacts = env.get(ARTIFACTS_DIR_ENV)
        return cls(
            database_url=database_url(env),
            data_dir=data_dir(env),
            queue_url=env.get(QUEUE_URL_ENV) or None,
            name=env.get(QUEUE_NAME_ENV) or "giveway",
            artifacts_dir=Path(artifacts) if artifacts else None,
        )


def queue_kind(queue_url: str | None) -> str:
    """``sqlite``, ``redis`` or ``postgresql`` for a queue URL; ValueError for others."""
    if not queue_url:
        return "sqlite"
    scheme = queue_url.split(":", 1)[0].lower()
    if scheme == "sqlite":
        return "sqlite"
    if scheme in ("redis", "rediss", "unix"):
        return "redis"
    if scheme in ("postgres", "postgresql") or scheme.startswith("postgresql+"):
        return "postgresql"
    raise ValueError(
        f"{QUEUE_URL_ENV} must be sqlite:///…, redis://… or postgresql://…; got {scheme}://…"
    )


def make_huey(config: QueueConfig) -> Huey:
    """The huey instance for ``config``'s broker (nothing is connected until it is used)."""
    common: dict[str, Any] = {"results": False, "store_intermediate_errors": False, "utc": True}
    kind = queue_kind(config.queue_url)
    if kind == "redis":
        return RedisHuey(config.name, url=config.queue_url, **common)
    if kind == "postgresql":
        assert config.queue_url is not None
        # libpq wants postgresql://…; SQLAlchemy URLs name a driver after a '+'.
        dsn = make_url(config.queue_url).set(drivername="postgresql")
        return PostgresHuey(config.name, dsn=dsn.render_as_string(hide_password=False), **common)
    if config.queue_url:
        filename = Path(make_url(config.queue_url).database or QUEUE_FILE)
    else:
        filename = config.data_dir / QUEUE_FILE
    filename.parent.mkdir(parents=True, exist_ok=True)
    return SqliteHuey(config.name, filename=str(filename.resolve()), **common)


class JobQueue:
    """A huey instance with giveway's one task registered: run a job by its id.

    The web process uses :meth:`submit`; a consumer process (``giveway worker`` or the one
    ``giveway serve`` supervises) runs :meth:`consumer`.  The task builds its own database
    engine in the consumer, from ``config.database_url``, on first use.
    """

    def __init__(self, config: QueueConfig) -> None:
        self.config = config
        self.huey = make_huey(config)
        self._task = self.huey.task(name=TASK_NAME, retries=0)(self._execute)
        self.huey.signal(SIGNAL_INTERRUPTED)(self._interrupted)
        self._engine: Engine | None = None
        self._sessions: sessionmaker[Session] | None = None
        self._lock = threading.Lock()

    # --- the web side ---------------------------------------------------------------

    def submit(self, session: Session, *, kind: str, params: dict[str, Any] | None = None) -> Job:
        """Store a new queued job and put it on the queue.

        If the broker refuses it, the job is stored as failed and :class:`QueueUnavailable`
        is raised; invalid parameters raise :class:`study.jobs.InvalidJob` first.
        """
        job = create_job(session, kind=kind, params=params)
        self.enqueue(session, job)
        return job

    def enqueue(self, session: Session, job: Job) -> None:
        """Put a stored job on the queue (again: a job that is not queued is skipped)."""
        try:
            self._task(job.id)
        except Exception as error:
            fail_job(session, job_id=job.id, error=f"could not queue the job: {error}")
            raise QueueUnavailable(f"the job queue is unavailable: {error}") from error

    def pending_count(self) -> int:
        """Jobs waiting on the broker (not yet taken by a consumer)."""
        return int(self.huey.pending_count())

    # --- the consumer side ----------------------------------------------------------

    def consumer(self, *, workers: int = 1, **options: Any) -> Consumer:
        """A huey consumer of this queue with thread workers (``run()`` blocks).

        NEAT draws from the global ``random``: keep ``workers=1`` for reproducible runs
        and start more processes instead.
        """
        options.setdefault("periodic", False)
        options.setdefault("max_delay", 1.0)  # poll an idle SQLite queue at least every second
        options.setdefault("worker_type", "thread")
        return self.huey.create_consumer(workers=workers, **options)

    def sessions(self) -> sessionmaker[Session]:
        """The consumer's session factory (its engine is made on first use)."""
        with self._lock:
            if self._sessions is None:
                self._engine = make_engine(self.config.database_url)
                self._sessions = make_session_factory(self._engine)
            return self._sessions

    def close(self) -> None:
        """Release the database engine and the broker's connections."""
        if self._engine is not None:
            self._engine.dispose()
        self.huey.storage.close()

    def _execute(self, job_id: int) -> None:
        from study.job_tasks import run_job

        run_job(
            job_id,
            self.sessions(),
            artifacts_dir=self.config.artifacts,
            heartbeat_s=self.config.heartbeat_s,
            progress_interval_s=self.config.progress_interval_s,
        )

    def _interrupted(self, signal: str, task: Any, *args: Any) -> None:
        """The consumer shut down while a job ran: the job fails now, not at a heartbeat timeout."""
        from study.job_tasks import worker_identity

        log.warning("consumer stopped while job %s ran", task.args)
        with self.sessions()() as session:
            fail_worker_jobs(
                session,
                worker_id=worker_identity(),
                reason="interrupted: the worker shut down while the job ran",
            )
