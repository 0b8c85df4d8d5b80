"""A trained model as a decision maker behind the simulation's ``Operator`` protocol."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from learners.models import load_model
from sim.features import DecisionRequest, Move

__all__ = ["ModelOperator"]


@dataclass
class ModelOperator:
    """Plays the move a fitted classifier predicts from the request's 13 features.

    ``model`` is any fitted estimator whose ``predict`` takes rows in ``FEATURE_NAMES``
    order and returns ``"C"``/``"D"``.
    """

    model: Any
    name: str = "model"
    metadata: dict[str, Any] = field(default_factory=dict)

    def decide(self, request: DecisionRequest) -> Move:
        move = str(self.model.predict(request.feature_vector().reshape(1, -1))[0])
        if move == "C":
            return "C"
        if move == "D":
            return "D"
        raise ValueError(f"{self.name} predicted {move!r}; a move is C or D")

    @classmethod
    def load(cls, directory: str | Path) -> ModelOperator:
        """The model saved in ``directory`` (see :func:`learners.models.save_model`)."""
        saved = load_model(directory)
        learner = saved.metadata.get("learner", "model")
        name = f"model:{learner}:{saved.path.name}"
        return cls(model=saved.estimator, name=name, metadata=saved.metadata)
