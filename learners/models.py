"""A trained model on disk: ``model.pkl`` (the fitted estimator, joblib) + ``model.json``.

``model.json`` holds what a reader needs without unpickling: the learner, the feature
order the model expects, its metrics, the fingerprint of the data it was trained on and
the library versions.  Only load model directories you trust: unpickling runs code.
"""

from __future__ import annotations

import copy
import importlib.metadata
import json
import platform
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import joblib
from sklearn.base import BaseEstimator

from sim.features import FEATURE_NAMES

__all__ = ["META_FILE", "MODEL_FILE", "SavedModel", "library_versions", "load_model", "save_model"]

MODEL_FILE = "model.pkl"
META_FILE = "model.json"
FORMAT = 1
_DISTRIBUTIONS = ("numpy", "scipy", "scikit-learn", "pandas", "joblib", "matplotlib", "neat-python")


def library_versions() -> dict[str, str]:
    """Python and the installed versions of the libraries a model depends on."""
    versions = {"python": platform.python_version()}
    for name in _DISTRIBUTIONS:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


@dataclass(frozen=True)
class SavedModel:
    estimator: Any
    metadata: dict[str, Any]
    path: Path


def _estimators_within(obj: Any) -> list[Any]:
    found = []
    for value in vars(obj).values():
        for item in value if isinstance(value, list | tuple) else (value,):
            if isinstance(item, tuple) and len(item) >= 2:  # Pipeline steps: (name, step)
                item = item[1]
            if isinstance(item, BaseEstimator):
                found.append(item)
    return found


def _single_threaded(estimator: Any) -> Any:
    """A copy whose estimators, fitted ones inside included, predict without worker pools.

    One-row decisions in the simulation gain nothing from threads and pay their start-up.
    """
    copied = copy.deepcopy(estimator)
    pending, seen = [copied], set()
    while pending:
        obj = pending.pop()
        if id(obj) in seen:
            continue
        seen.add(id(obj))
        if hasattr(obj, "n_jobs"):
            obj.n_jobs = None
        pending.extend(_estimators_within(obj))
    return copied


def save_model(
    estimator: Any,
    directory: str | Path,
    *,
    learner: str,
    metrics: dict[str, Any],
    dataset_fingerprint: str,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write ``model.pkl`` and ``model.json`` into ``directory`` (created); returns it."""
    path = Path(directory)
    path.mkdir(parents=True, exist_ok=True)
    joblib.dump(_single_threaded(estimator), path / MODEL_FILE)
    metadata: dict[str, Any] = {
        "format": FORMAT,
        "learner": learner,
        "features": list(FEATURE_NAMES),
        "classes": [str(c) for c in getattr(estimator, "classes_", [])],
        "metrics": metrics,
        "dataset_fingerprint": dataset_fingerprint,
        "versions": library_versions(),
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
        **(extra or {}),
    }
    (path / META_FILE).write_text(json.dumps(metadata, indent=2, allow_nan=False) + "\n")
    return path


def load_model(directory: str | Path) -> SavedModel:
    """Read a model directory written by :func:`save_model`.

    A training run's output directory holds one model directory per learner; naming it
    instead of one of them is a ``ValueError`` that lists them.
    """
    path = Path(directory)
    meta_path = path / META_FILE
    if not meta_path.exists():
        inner = sorted(p.parent.name for p in path.glob(f"*/{META_FILE}"))
        if inner:
            choices = ", ".join(str(path / name) for name in inner)
            raise ValueError(f"{path} is a training run, not a model; pick one of: {choices}")
        raise FileNotFoundError(f"no {META_FILE} in {path}")
    metadata = json.loads(meta_path.read_text())
    if metadata.get("features") != list(FEATURE_NAMES):
        expected = metadata.get("features")
        raise ValueError(f"{path}: the model expects features {expected}, not FEATURE_NAMES")
    estimator = joblib.load(path / MODEL_FILE)
    return SavedModel(estimator=estimator, metadata=metadata, path=path)
