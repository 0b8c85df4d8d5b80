"""The job consumer: ``giveway worker`` runs it; ``giveway serve`` starts and supervises it.

The consumer is huey's, in its own process (an in-process consumer would fight uvicorn
for the signal handlers).  Under ``giveway serve`` a :class:`ConsumerSupervisor` starts
``python -m server.consumer`` as a child process, restarts it when it dies and, when it
dies mid-job (SIGKILL, out of memory), marks that job failed with the reason at once.
Every consumer also sweeps the jobs table: a running job whose worker sent no heartbeat
for ``job_stale_after_s`` (a worker lost on another machine), or whose worker process on
this host is gone, is marked failed, so no job stays "running" for ever.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from server.settings import Settings, get_settings
from study.job_tasks import worker_identity
from study.jobs import fail_stale_jobs, fail_worker_jobs
from study.models import Job
from study.queue import JobQueue, QueueConfig

__all__ = [
    "ConsumerSupervisor",
    "job_queue",
    "queue_config",
    "run_consumer",
    "supervised_consumer",
    "sweep_jobs",
]

log = logging.getLogger(__name__)

SUPERVISOR_PID_ENV = "GIVEWAY_SUPERVISOR_PID"
QUICK_DEATH_S = 10.0  # a child that dies sooner than this is restarted with a growing delay


def queue_config(settings: Settings) -> QueueConfig:
    """The queue and worker settings of ``settings``."""
    return QueueConfig(
        database_url=settings.resolved_database_url,
        data_dir=settings.data_dir.resolve(),
        queue_url=settings.queue_url,
        name=settings.queue_name,
        artifacts_dir=settings.artifacts_dir,
        heartbeat_s=settings.job_heartbeat_s,
        stale_after_s=settings.job_stale_after_s,
        progress_interval_s=settings.job_progress_interval_s,
    )


def job_queue(settings: Settings) -> JobQueue:
    """The job queue of ``settings`` (the web side submits to it, consumers run it)."""
    return JobQueue(queue_config(settings))


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, someone else's
        return True
    return True


def sweep_jobs(sessions: sessionmaker[Session], *, stale_after_s: float) -> list[int]:
    """Fail running jobs whose worker is gone: silent too long, or a dead process here."""
    host = socket.gethostname()
    with sessions() as session:
        failed = fail_stale_jobs(session, stale_after_s=stale_after_s)
        local = session.execute(
            select(Job.worker_id, Job.worker_pid).where(
                Job.status == "running", Job.worker_id.like(f"{host}:%")
            )
        ).all()
        for worker_id, pid in {(w, p) for w, p in local if p is not None}:
            if worker_id == worker_identity(pid) and not _process_alive(pid):
                reason = f"worker {worker_id} is gone: its process exited while the job ran"
                failed += fail_worker_jobs(session, worker_id=worker_id, reason=reason)
    if failed:
        log.warning("jobs %s failed: their worker is gone", failed)
    return failed


def _every(interval_s: float, stop: threading.Event, action: Callable[[], object]) -> None:
    while not stop.wait(interval_s):
        try:
            action()
        except Exception:
            log.warning("periodic job check failed", exc_info=True)


def run_consumer(
    settings: Settings, *, workers: int = 1, supervisor_pid: int | None = None
) -> None:
    """Consume jobs until SIGINT (after the running jobs) or SIGTERM (at once).

    Jobs interrupted by SIGTERM are marked failed.  With ``supervisor_pid`` the consumer
    also stops when that process is gone (``giveway serve`` was killed).
    """
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    queue = job_queue(settings)
    sessions = queue.sessions()
    stop = threading.Event()
    stale = settings.job_stale_after_s
    sweep_jobs(sessions, stale_after_s=stale)  # what a previous consumer left running
    threads = [
        threading.Thread(
            target=_every,
            args=(min(stale / 4, 10.0), stop, lambda: sweep_jobs(sessions, stale_after_s=stale)),
            name="giveway-job-sweeper",
            daemon=True,
        )
    ]
    if supervisor_pid is not None:

        def orphaned() -> None:
            if os.getppid() != supervisor_pid:
                log.warning("the supervising process %s is gone; stopping", supervisor_pid)
                os.kill(os.getpid(), signal.SIGTERM)

        threads.append(
            threading.Thread(
                target=_every, args=(1.0, stop, orphaned), name="giveway-watchdog", daemon=True
            )
        )
    for thread in threads:
        thread.start()
    log.info("giveway worker %s consuming queue %r", worker_identity(), settings.queue_name)
    try:
        queue.consumer(workers=workers).run()
    finally:
        stop.set()
        queue.close()


def _exit_reason(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class ConsumerSupervisor:
    """Runs the consumer as a child process of ``giveway serve`` and keeps it running."""

    def __init__(
        self,
        settings: Settings,
        *,
        workers: int = 1,
        log_file: Path | None = None,
        restart_delay_s: float = 1.0,
        max_restart_delay_s: float = 30.0,
    ) -> None:
        from study.db import make_engine, make_session_factory

        self.settings = settings
        self.workers = workers
        self.log_file = log_file
        self.restart_delay_s = restart_delay_s
        self.max_restart_delay_s = max_restart_delay_s
        self.restarts = 0
        self._engine = make_engine(settings.resolved_database_url)
        self._sessions = make_session_factory(self._engine)
        self._stopping = threading.Event()
        self._child: subprocess.Popen[bytes] | None = None
        self._log: IO[bytes] | None = None
        self._monitor: threading.Thread | None = None
        self._lock = threading.Lock()

    @property
    def pid(self) -> int | None:
        """The consumer child's pid (None before start and between restarts)."""
        child = self._child
        return None if child is None or child.poll() is not None else child.pid

    def start(self) -> ConsumerSupervisor:
        """Start the child and the thread that watches it."""
        if self.log_file is not None:
            self.log_file.parent.mkdir(parents=True, exist_ok=True)
            self._log = self.log_file.open("ab")
        self._spawn()
        self._monitor = threading.Thread(
            target=self._watch, name="giveway-consumer-supervisor", daemon=True
        )
        self._monitor.start()
        return self

    def stop(self, timeout_s: float = 10.0) -> None:
        """Stop the child (SIGTERM: running jobs are marked failed; queued ones stay queued)."""
        self._stopping.set()
        with self._lock:
            child = self._child
        if child is not None and child.poll() is None:
            child.terminate()
            try:
                child.wait(timeout_s)
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()
        if self._monitor is not None:
            self._monitor.join(timeout_s)
        if self._log is not None:
            self._log.close()
        self._engine.dispose()

    def __enter__(self) -> ConsumerSupervisor:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _command(self) -> list[str]:
        return [
            sys.executable,
            "-m",
            "server.consumer",
            "--workers",
            str(self.workers),
            "--supervisor-pid",
            str(os.getpid()),
        ]

    def _environment(self) -> dict[str, str]:
        settings = self.settings
        env = dict(os.environ)
        env.update(
            GIVEWAY_DATABASE_URL=settings.resolved_database_url,
            GIVEWAY_DATA_DIR=str(settings.data_dir.resolve()),
            GIVEWAY_QUEUE_NAME=settings.queue_name,
            GIVEWAY_JOB_HEARTBEAT_S=str(settings.job_heartbeat_s),
            GIVEWAY_JOB_STALE_AFTER_S=str(settings.job_stale_after_s),
            GIVEWAY_JOB_PROGRESS_INTERVAL_S=str(settings.job_progress_interval_s),
        )
        for name, value in (
            ("GIVEWAY_QUEUE_URL", settings.queue_url),
            ("GIVEWAY_ARTIFACTS_DIR", settings.artifacts_dir),
        ):
            if value is None:
                env.pop(name, None)
            else:
                env[name] = str(value)
        # The child must import this very code, wherever the server was started from.
        root = str(Path(__file__).resolve().parent.parent)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
        return env

    def _spawn(self) -> None:
        output = self._log if self._log is not None else None
        child = subprocess.Popen(
            self._command(),
            env=self._environment(),
            stdin=subprocess.DEVNULL,
            stdout=output,
            stderr=subprocess.STDOUT if output is not None else None,
            start_new_session=True,  # Ctrl+C in the terminal is for serve; serve stops the child
        )
        with self._lock:
            self._child = child
        log.info("job consumer started (pid %s)", child.pid)

    def _watch(self) -> None:
        delay = self.restart_delay_s
        while True:
            with self._lock:
                child = self._child
            assert child is not None
            started = time.monotonic()
            code = child.wait()
            reason = _exit_reason(code)
            self._fail_jobs_of(child.pid, reason)
            if self._stopping.is_set():
                return
            log.warning("job consumer (pid %s) died: %s; restarting", child.pid, reason)
            quick = time.monotonic() - started < QUICK_DEATH_S
            delay = min(delay * 2, self.max_restart_delay_s) if quick else self.restart_delay_s
            if self._stopping.wait(delay):
                return
            self.restarts += 1
            self._spawn()

    def _fail_jobs_of(self, pid: int, reason: str) -> None:
        stopping = self._stopping.is_set()
        why = "the server stopped" if stopping else f"worker process {pid} died ({reason})"
        try:
            with self._sessions() as session:
                failed = fail_worker_jobs(
                    session, worker_id=worker_identity(pid), reason=f"{why} while the job ran"
                )
        except Exception:
            log.exception("could not mark the jobs of consumer %s failed", pid)
            return
        if failed:
            log.warning("jobs %s failed: consumer %s %s", failed, pid, reason)


@contextmanager
def supervised_consumer(settings: Settings) -> Iterator[ConsumerSupervisor | None]:
    """What ``giveway serve`` wraps uvicorn in: the supervised consumer, unless disabled."""
    if not settings.embedded_worker:
        yield None
        return
    log_file = settings.data_dir.resolve() / "logs" / "worker.log"
    supervisor = ConsumerSupervisor(settings, log_file=log_file).start()
    try:
        yield supervisor
    finally:
        supervisor.stop()


def main(argv: list[str] | None = None) -> None:
    """``python -m server.consumer``: the child process the supervisor starts."""
    parser = argparse.ArgumentParser(prog="python -m server.consumer")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--supervisor-pid", type=int, default=None)
    args = parser.parse_args(argv)
    run_consumer(get_settings(), workers=args.workers, supervisor_pid=args.supervisor_pid)


if __name__ == "__main__":
    main()
