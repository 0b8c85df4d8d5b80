"""A study's condition: who decides at each game — the participant, or a trained model.

In the *model* condition the robot decides by itself with a model of the registry (a
given one, or whichever is active when the run starts) and the participant watches; when
the study allows overrides, the participant may still answer within a short window, and
their move is then the one stored (``decided_by = "human"``).  The model's moves are
stored with ``decided_by = "model"`` and the model's name as ``operator``.
"""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy.orm import Session

from study.errors import InvalidStudy, NotFound
from study.model_registry import active_model, get_model
from study.models import DECIDERS, Study, TrainedModel
from study.studies import get_study

__all__ = ["Condition", "condition_of", "set_condition", "study_model"]


@dataclass(frozen=True)
class Condition:
    """What the study's session loop needs to know about who decides."""

    decider: str  # "human" or "model"
    model_id: int | None  # the model that decides (resolved), None in the human condition
    allow_override: bool

    @property
    def model_decides(self) -> bool:
        return self.decider == "model"


def set_condition(
    session: Session,
    *,
    study_id: int,
    decider: str,
    model_id: int | None = None,
    allow_override: bool = False,
) -> Study:
    """Make a study's robot decide by the participant (``"human"``) or a model.

    ``model_id`` None in the model condition means "the active model when a run
    starts"; a given id must exist.  Runs already played are unchanged.
    """
    if decider not in DECIDERS:
        raise InvalidStudy(f"decider must be one of {', '.join(DECIDERS)}, got {decider!r}")
    study = get_study(session, study_id=study_id)
    if model_id is not None:
        try:
            get_model(session, model_id=model_id)
        except NotFound:
            raise InvalidStudy(f"no model {model_id}") from None
    study.decider = decider
    study.decider_model_id = model_id if decider == "model" else None
    study.allow_override = bool(allow_override) and decider == "model"
    session.commit()
    return study


def study_model(session: Session, study: Study) -> TrainedModel | None:
    """The model that decides in ``study`` now (its own, else the active one); None if none."""
    if study.decider != "model":
        return None
    if study.decider_model_id is not None:
        return session.get(TrainedModel, study.decider_model_id)
    return active_model(session)


def condition_of(session: Session, *, study_id: int) -> Condition:
    """The study's condition with its model resolved.

    A model condition without any model to use (none given and none active) raises
    :class:`InvalidStudy`: the run cannot be played as the study says.
    """
    study = get_study(session, study_id=study_id)
    if study.decider != "model":
        return Condition("human", None, False)
    model = study_model(session, study)
    if model is None:
        raise InvalidStudy(f"study {study_id} is in the model condition but no model is active")
    return Condition("model", model.id, bool(study.allow_override))
