"""The bodies of the background jobs, and the runner that drives a job's row around them.

:func:`run_job` is what the queue's consumer calls with a job id and a session factory:
it claims the queued job, keeps a heartbeat going in a thread, runs the body of its kind
(train, score, simulate, agreement) and stores the result, the error or the cancellation.
A body reports through :meth:`JobContext.progress`, between folds, generations and runs;
that call also checks the cancel flag and raises :class:`JobCancelled` to stop the body.
Everything here is plain code: a notebook can run a job without any queue.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import socket
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
from sqlalchemy.orm import Session

from study.export import EXPORT_COLUMNS, decision_rows
from study.jobs import (
    AgreementParams,
    DatasetFilter,
    ScoreParams,
    SimulateParams,
    TrainParams,
    fail_job,
    finish_job,
    heartbeat,
    job_params,
    keep_going,
    mark_cancelled,
    report_progress,
    start_job,
)
from study.model_registry import get_model, register_model
from study.models import TrainedModel
from study.studies import get_study, scenario_overrides

__all__ = ["JobCancelled", "JobContext", "load_dataset", "run_job", "worker_identity"]

log = logging.getLogger(__name__)
SessionFactory = Callable[[], Session]


class JobCancelled(Exception):  # noqa: N818 - it is a request, not an error
    """Raised inside a body when its job was cancelled (or is no longer running)."""


def worker_identity(pid: int | None = None) -> str:
    """``host:pid`` of a consumer process, as stored in ``jobs.worker_id``."""
    return f"{socket.gethostname()}:{os.getpid() if pid is None else pid}"


ETA_AFTER_S = 3.0  # no estimate of the time left before the job has run this long
ETA_AFTER_FRACTION = 0.01  # … or before it has done this share of its work


def time_left_s(fraction: float, elapsed_s: float) -> float | None:
    """Seconds a job still needs if it goes on at its average pace so far (None: too early)."""
    if not ETA_AFTER_FRACTION <= fraction < 1.0 or elapsed_s < ETA_AFTER_S:
        return None
    return elapsed_s * (1.0 - fraction) / fraction


def format_duration(seconds: float) -> str:
    """``45 s``, ``3 min 20 s``, ``2 h 05 min`` (rounded to what a person reads)."""
    seconds = max(round(seconds), 0)
    if seconds < 60:
        return f"{seconds} s"
    minutes, rest = divmod(seconds, 60)
    if minutes < 60:
        return f"{minutes} min {rest:02d} s" if minutes < 10 else f"{minutes} min"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


@dataclass
class JobContext:
    """What a job body may use: its id, sessions, where to write files, progress reports.

    Each reported message gets the estimated time left appended (``· about 3 min 20 s
    left``): the time so far scaled by the work left, as the body's fraction measures it
    (the train body's fraction grows with the estimated seconds of its stages).
    """

    job_id: int
    sessions: SessionFactory
    artifacts_dir: Path
    progress_interval_s: float = 0.5  # at most one progress write per interval
    history: list[tuple[float, str]] = field(default_factory=list)
    clock: Callable[[], float] = time.monotonic
    _last_write: float = field(default=-float("inf"), repr=False)
    _started: float = field(default=0.0, repr=False)

    def __post_init__(self) -> None:
        self._started = self.clock()

    def progress(self, fraction: float, message: str) -> None:
        """Report progress; raises :class:`JobCancelled` if the job should stop now.

        The cancel flag is read on every call; the progress itself is written at most once
        per ``progress_interval_s`` (and always when the job is about to stop or finish).
        """
        now = self.clock()
        left = time_left_s(fraction, now - self._started)
        if left is not None:
            message = f"{message} · about {format_duration(left)} left"
        self.history.append((fraction, message))
        with self.sessions() as session:
            if now - self._last_write >= self.progress_interval_s or fraction >= 1.0:
                self._last_write = now
                going = report_progress(
                    session, job_id=self.job_id, fraction=fraction, message=message
                )
            else:
                going = keep_going(session, job_id=self.job_id)
                if not going:  # leave the last step done in the row's message
                    report_progress(session, job_id=self.job_id, fraction=fraction, message=message)
        if not going:
            raise JobCancelled(message)

    def check(self) -> None:
        """Raise :class:`JobCancelled` if the job should stop now."""
        with self.sessions() as session:
            if not keep_going(session, job_id=self.job_id):
                raise JobCancelled("stopped")


class _Heartbeat:
    """A thread that tells the database the worker is alive while the body runs."""

    def __init__(self, sessions: SessionFactory, job_id: int, interval_s: float) -> None:
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self._beat,
            args=(sessions, job_id, interval_s),
            name=f"giveway-job-{job_id}-heartbeat",
            daemon=True,
        )

    def _beat(self, sessions: SessionFactory, job_id: int, interval_s: float) -> None:
        while not self._stop.wait(interval_s):
            try:
                with sessions() as session:
                    if not heartbeat(session, job_id=job_id):
                        return
            except Exception:  # a database hiccup must not kill the job; the next beat retries
                log.warning("heartbeat of job %s failed", job_id, exc_info=True)

    def __enter__(self) -> _Heartbeat:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)


def run_job(
    job_id: int,
    sessions: SessionFactory,
    *,
    artifacts_dir: str | Path,
    worker_id: str | None = None,
    heartbeat_s: float = 5.0,
    progress_interval_s: float = 0.5,
) -> str | None:
    """Run the queued job ``job_id`` to its end; its final status (None: not queued any more)."""
    pid = os.getpid()
    with sessions() as session:
        job = start_job(
            session, job_id=job_id, worker_id=worker_id or worker_identity(pid), worker_pid=pid
        )
    if job is None:
        log.info("job %s is not queued any more; skipped", job_id)
        return None
    context = JobContext(job_id, sessions, Path(artifacts_dir), progress_interval_s)
    log.info("job %s (%s) started", job_id, job.kind)
    with _Heartbeat(sessions, job_id, heartbeat_s):
        try:
            result = BODIES[job.kind](context, job_params(job.kind, job.params))
        except JobCancelled:
            with sessions() as session:
                status = mark_cancelled(session, job_id=job_id).status
        except Exception as error:
            log.exception("job %s failed", job_id)
            with sessions() as session:
                status = fail_job(
                    session,
                    job_id=job_id,
                    error=f"{type(error).__name__}: {error}",
                    result={"traceback": traceback.format_exc(limit=20)},
                ).status
        else:
            with sessions() as session:
                status = finish_job(session, job_id=job_id, result=result).status
    log.info("job %s ended: %s", job_id, status)
    return status


# --- the bodies ---------------------------------------------------------------------------


def load_dataset(session: Session, dataset: DatasetFilter) -> pd.DataFrame:
    """The stored decisions matching ``dataset`` as the learners' table (export columns)."""
    rows = list(decision_rows(session, **dataset.model_dump()))
    if not rows:
        raise ValueError(f"no stored decisions match {dataset.model_dump(exclude_defaults=True)}")
    return pd.DataFrame(rows, columns=list(EXPORT_COLUMNS))


def _model_summary(model: TrainedModel) -> dict[str, Any]:
    return {"id": model.id, "name": model.name, "learner": model.learner}


def train_body(context: JobContext, params: TrainParams) -> dict[str, Any]:
    """Train the learners on the stored decisions; every saved model joins the registry.

    ``n_jobs`` defaults to ``GIVEWAY_TRAIN_JOBS``, else every core but one (the web app's);
    with ``GIVEWAY_CLUSTER_URL`` set the grid, forests and folds run on that cluster.
    """
    from learners.models import META_FILE
    from learners.parallel import resolve_jobs
    from learners.training import train

    context.progress(0.0, "reading the stored decisions")
    with context.sessions() as session:
        frame = load_dataset(session, params.dataset)
    out_dir = context.artifacts_dir / f"job-{context.job_id}"
    tuning: dict[str, Any] = {
        name: value
        for name, value in (("ig_threshold", params.ig_threshold), ("variance", params.variance))
        if value is not None
    }
    try:
        report = train(
            frame,
            params.learner,
            out_dir=out_dir,
            regime=params.regime,
            population=params.population,
            generations=params.generations,
            seed=params.seed,
            n_jobs=resolve_jobs(params.n_jobs, reserve=1),
            svm_search=params.svm_search,
            train_scenarios=tuple(params.train_scenarios),
            test_fraction=params.test_fraction,
            cv_folds=params.cv_folds,
            nested=params.nested,
            figures=params.figures,
            progress=context.progress,
            **tuning,
        )
    except JobCancelled:
        shutil.rmtree(out_dir, ignore_errors=True)
        raise
    label = params.name or f"job {context.job_id}"
    models = []
    with context.sessions() as session:
        for key, path in report["models"].items():
            meta = json.loads((Path(path) / META_FILE).read_text())
            details = {k: meta[k] for k in ("regime", "trained_on", "seed", "classes") if k in meta}
            model = register_model(
                session,
                name=f"{label} · {key}",
                learner=str(meta.get("learner", key.split("-")[0])),
                artifact_path=Path(path).resolve(),
                metrics=meta.get("metrics", {}),
                dataset_fingerprint=str(meta.get("dataset_fingerprint", "")),
                details={**details, "key": key, "versions": meta.get("versions", {})},
                job_id=context.job_id,
            )
            models.append({**_model_summary(model), "key": key})
    return {
        "models": models,
        "n_decisions": len(frame),
        "out_dir": str(out_dir.resolve()),
        "figures_dir": str((out_dir / "figures").resolve()) if params.figures else None,
        "report": report,
    }


def score_body(context: JobContext, params: ScoreParams) -> dict[str, Any]:
    """A registered model's accuracy per scenario (and confusion) on stored decisions."""
    from learners.training import score

    context.progress(0.0, "reading the stored decisions")
    with context.sessions() as session:
        model = get_model(session, model_id=params.model_id)
        frame = load_dataset(session, params.dataset)
    context.progress(0.5, f"scoring {model.name} on {len(frame)} decisions")
    table = score(model.artifact_path, frame)
    return {"model": _model_summary(model), "n_decisions": len(frame), "table": table}


def simulate_body(context: JobContext, params: SimulateParams) -> dict[str, Any]:
    """The model drives the robot in seeded crossings, beside the stored runs' figures."""
    from learners.operator import ModelOperator
    from sim.config import SCENARIOS
    from study.comparisons import simulate_model, stored_run_figures

    with context.sessions() as session:
        model = get_model(session, model_id=params.model_id)
        study = None if params.study_id is None else get_study(session, study_id=params.study_id)
    scenarios = params.scenarios or (list(study.scenario_order) if study else list(SCENARIOS))
    overrides = {
        s: {**(scenario_overrides(study, s) if study else {}), **params.overrides}
        for s in scenarios
    }
    operator = ModelOperator.load(model.artifact_path)
    context.progress(0.0, f"building the market for {operator.name}")
    runs, by_scenario = simulate_model(
        operator,
        scenarios,
        runs_per_scenario=params.runs_per_scenario,
        seed=params.seed,
        overrides=overrides,
        progress=lambda f, m: context.progress(0.95 * f, m),
    )
    stored: dict[str, Any] = {}
    if params.compare_stored:
        with context.sessions() as session:
            stored = stored_run_figures(session, scenarios=scenarios, study_id=params.study_id)
    table = [{"source": "model", "scenario": s, **by_scenario[s]} for s in scenarios]
    table += [
        {"source": decider, "scenario": s, **summary}
        for decider, groups in stored.items()
        for s, summary in groups.items()
    ]
    return {
        "model": _model_summary(model),
        "scenarios": scenarios,
        "runs_per_scenario": params.runs_per_scenario,
        "overrides": overrides,
        "table": table,
        "runs": runs,
    }


def agreement_body(context: JobContext, params: AgreementParams) -> dict[str, Any]:
    """The model on the exact situations of the stored runs: agreement per scenario/person."""
    from learners.models import load_model
    from study.comparisons import agreement

    with context.sessions() as session:
        model = get_model(session, model_id=params.model_id)
    estimator = load_model(model.artifact_path).estimator
    context.progress(0.0, "replaying the stored runs")
    with context.sessions() as session:
        result = agreement(
            session,
            estimator,
            **params.dataset.model_dump(),
            max_runs=params.max_runs,
            progress=context.progress,
        )
    return {"model": _model_summary(model), **result}


Body = Callable[[JobContext, Any], dict[str, Any]]
BODIES: dict[str, Body] = {
    "train": train_body,
    "score": score_body,
    "simulate": simulate_body,
    "agreement": agreement_body,
}
