"""The registry of trained decision makers: one row per model directory a train job wrote.

At most one model is *active*: the one a study's model condition lets drive the robot.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from study.errors import NotFound
from study.jobs import json_ready
from study.models import TrainedModel

__all__ = [
    "activate_model",
    "active_model",
    "deactivate_models",
    "get_model",
    "list_models",
    "register_model",
]


def register_model(
    session: Session,
    *,
    name: str,
    learner: str,
    artifact_path: str | Path,
    metrics: dict[str, Any],
    dataset_fingerprint: str,
    details: dict[str, Any] | None = None,
    job_id: int | None = None,
) -> TrainedModel:
    """Add a model directory (``model.pkl`` + ``model.json``) to the registry, inactive."""
    model = TrainedModel(
        name=name[:200],
        learner=learner,
        artifact_path=str(artifact_path),
        metrics=json_ready(metrics),
        dataset_fingerprint=dataset_fingerprint,
        details=json_ready(details or {}),
        active=False,
        job_id=job_id,
    )
    session.add(model)
    session.commit()
    return model


def get_model(session: Session, *, model_id: int) -> TrainedModel:
    """The model with ``model_id``; :class:`NotFound` if there is none."""
    model = session.get(TrainedModel, model_id, populate_existing=True)
    if model is None:
        raise NotFound(f"no model {model_id}")
    return model


def list_models(
    session: Session, *, learner: str | None = None, job_id: int | None = None
) -> list[TrainedModel]:
    """Registered models, newest first."""
    query = select(TrainedModel).order_by(TrainedModel.id.desc())
    if learner is not None:
        query = query.where(TrainedModel.learner == learner)
    if job_id is not None:
        query = query.where(TrainedModel.job_id == job_id)
    return list(session.scalars(query.execution_options(populate_existing=True)))


def activate_model(session: Session, *, model_id: int) -> TrainedModel:
    """Make ``model_id`` the one active model (every other one becomes inactive)."""
    get_model(session, model_id=model_id)
    session.execute(
        update(TrainedModel)
        .where(TrainedModel.id != model_id, TrainedModel.active.is_(True))
        .values(active=False)
        .execution_options(synchronize_session=False)
    )
    session.execute(
        update(TrainedModel)
        .where(TrainedModel.id == model_id)
        .values(active=True)
        .execution_options(synchronize_session=False)
    )
    session.commit()
    return get_model(session, model_id=model_id)


def deactivate_models(session: Session) -> None:
    """No model is active any more."""
    session.execute(
        update(TrainedModel)
        .where(TrainedModel.active.is_(True))
        .values(active=False)
        .execution_options(synchronize_session=False)
    )
    session.commit()


def active_model(session: Session) -> TrainedModel | None:
    """The active model, or None."""
    return session.scalars(
        select(TrainedModel)
        .where(TrainedModel.active.is_(True))
        .order_by(TrainedModel.id.desc())
        .limit(1)
        .execution_options(populate_existing=True)
    ).first()
