"""How the decision makers are scored: stratified k-fold CV, leave-one-participant-out,
C/D confusion matrices, and the paper's Table 4 (accuracy per scenario a–d).

Every fold refits a clone of the whole estimator, so preprocessing inside a Pipeline is
fitted on the fold's training rows only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from joblib import Parallel, delayed
from numpy.typing import ArrayLike, NDArray
from sklearn.base import clone
from sklearn.metrics import confusion_matrix
from sklearn.model_selection import LeaveOneGroupOut, StratifiedKFold, train_test_split

__all__ = [
    "LABELS",
    "SCENARIOS",
    "CVResult",
    "confusion",
    "confusion_json",
    "held_out_split",
    "leave_one_participant_out",
    "scenario_table",
    "stratified_cv",
]

LABELS: tuple[str, str] = ("C", "D")
SCENARIOS: tuple[str, ...] = ("a", "b", "c", "d")
TRAIN_SCENARIOS: tuple[str, ...] = ("a", "b", "d")  # the paper's Table 4: c is never seen


def confusion(y_true: ArrayLike, y_pred: ArrayLike) -> NDArray[np.int64]:
    """2×2 counts, rows the true move (C, D), columns the predicted move (C, D)."""
    matrix = confusion_matrix(np.asarray(y_true), np.asarray(y_pred), labels=list(LABELS))
    return np.asarray(matrix, dtype=np.int64)


def confusion_json(matrix: ArrayLike) -> dict[str, Any]:
    """JSON form of :func:`confusion`, with its layout spelled out."""
    return {
        "labels": list(LABELS),
        "rows": "true",
        "columns": "predicted",
        "matrix": np.asarray(matrix, dtype=np.int64).tolist(),
    }


@dataclass(frozen=True)
class CVResult:
    """Out-of-fold predictions of a cross-validation and what they score."""

    accuracy: float  # pooled over all out-of-fold predictions
    fold_accuracies: tuple[float, ...]
    confusion: NDArray[np.int64]
    predictions: NDArray[Any]
    n_splits: int

    def to_json(self) -> dict[str, Any]:
        return {
            "accuracy": self.accuracy,
            "fold_accuracies": list(self.fold_accuracies),
            "n_splits": self.n_splits,
            "confusion": confusion_json(self.confusion),
        }


def _fit_predict(
    estimator: Any,
    X: NDArray[Any],
    y: NDArray[Any],
    train: NDArray[np.intp],
    test: NDArray[np.intp],
) -> NDArray[Any]:
    model = clone(estimator).fit(X[train], y[train])
    return np.asarray(model.predict(X[test]))


def _out_of_fold(
    estimator: Any,
    X: NDArray[Any],
    y: NDArray[Any],
    folds: list[tuple[NDArray[np.intp], NDArray[np.intp]]],
    n_jobs: int | None,
) -> tuple[NDArray[Any], tuple[float, ...]]:
    # Threads: libsvm and the forests' tree building release the GIL, and threads start
    # at once where worker processes take seconds (joblib's Dask backend, when active,
    # sends the folds to the cluster instead).  An estimator drawing from a global
    # generator (NEAT: ``random``) asks for processes with ``fold_workers = "processes"``.
    prefer = getattr(estimator, "fold_workers", "threads")
    fold_predictions = Parallel(n_jobs=n_jobs, prefer=prefer)(
        delayed(_fit_predict)(estimator, X, y, train, test) for train, test in folds
    )
    predictions = np.empty(len(y), dtype=y.dtype)
    fold_accuracies = []
    for (_, test), predicted in zip(folds, fold_predictions, strict=True):
        predictions[test] = predicted
        fold_accuracies.append(float(np.mean(predicted == y[test])))
    return predictions, tuple(fold_accuracies)


def stratified_cv(
    estimator: Any,
    X: ArrayLike,
    y: ArrayLike,
    *,
    n_splits: int = 10,
    seed: int = 0,
    n_jobs: int | None = None,
) -> CVResult:
    """Stratified, shuffled k-fold CV of a clone of ``estimator``.

    ``n_splits`` is lowered to the size of the smallest class when that is smaller; a
    class with a single row makes CV impossible (``ValueError``).
    """
    X_arr = np.asarray(X)
    y_arr = np.asarray(y)
    _, counts = np.unique(y_arr, return_counts=True)
    k = min(int(n_splits), int(counts.min()))
    if k < 2:
        raise ValueError("cross-validation needs at least 2 rows of every class")
    folds = list(StratifiedKFold(k, shuffle=True, random_state=seed).split(X_arr, y_arr))
    predictions, fold_accuracies = _out_of_fold(estimator, X_arr, y_arr, folds, n_jobs)
    return CVResult(
        accuracy=float(np.mean(predictions == y_arr)),
        fold_accuracies=fold_accuracies,
        confusion=confusion(y_arr, predictions),
        predictions=predictions,
        n_splits=k,
    )


def leave_one_participant_out(
    estimator: Any,
    X: ArrayLike,
    y: ArrayLike,
    participants: ArrayLike,
    *,
    n_jobs: int | None = None,
) -> dict[str, Any]:
    """Train on all participants but one, score on that one, for each participant.

    Returns ``{"accuracy", "per_participant": {id: {"accuracy", "n"}}, "confusion"}``.
    """
    X_arr = np.asarray(X)
    y_arr = np.asarray(y)
    groups = np.asarray(participants).astype(str)
    if np.any(groups == "") or np.unique(groups).size < 2:
        raise ValueError(
            "leave-one-participant-out needs a participant on every row, and at least two"
        )
    folds = list(LeaveOneGroupOut().split(X_arr, y_arr, groups))
    predictions, fold_accuracies = _out_of_fold(estimator, X_arr, y_arr, folds, n_jobs)
    per_participant = {
        str(groups[test[0]]): {"accuracy": acc, "n": int(len(test))}
        for (_, test), acc in zip(folds, fold_accuracies, strict=True)
    }
    return {
        "accuracy": float(np.mean(predictions == y_arr)),
        "per_participant": per_participant,
        "confusion": confusion_json(confusion(y_arr, predictions)),
    }


def held_out_split(
    y: ArrayLike,
    scenarios: ArrayLike,
    *,
    train_scenarios: Sequence[str] = TRAIN_SCENARIOS,
    test_fraction: float = 0.3,
    seed: int = 0,
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Row indices ``(train, test)`` for Table 4.

    Training rows come from ``train_scenarios`` only, with ``test_fraction`` of them held
    out (stratified by label); every row of any other scenario is a test row.  A table
    without scenario values is treated as one training scenario.
    """
    if not 0.0 <= test_fraction < 1.0:
        raise ValueError(f"test_fraction must be in [0, 1), got {test_fraction}")
    y_arr = np.asarray(y)
    scen = np.asarray(scenarios).astype(str)
    in_train = np.isin(scen, list(train_scenarios)) | bool(np.all(scen == ""))
    candidates = np.flatnonzero(in_train)
    if candidates.size == 0:
        present = ", ".join(sorted(set(scen.tolist()))) or "none"
        wanted = ", ".join(train_scenarios)
        raise ValueError(
            f"no rows of scenarios {wanted} to train on; the data has scenarios: {present}"
        )
    held = np.array([], dtype=np.intp)
    if test_fraction > 0.0:
        labels = y_arr[candidates]
        _, counts = np.unique(labels, return_counts=True)
        stratify = labels if counts.min() >= 2 else None
        kept, held = train_test_split(
            candidates, test_size=test_fraction, random_state=seed, stratify=stratify
        )
        candidates = np.sort(kept)
    test = np.sort(np.concatenate([np.asarray(held, dtype=np.intp), np.flatnonzero(~in_train)]))
    return candidates.astype(np.intp), test.astype(np.intp)


def scenario_table(
    models: Mapping[str, Any],
    X: ArrayLike,
    y: ArrayLike,
    scenarios: ArrayLike,
    *,
    trained_on: Sequence[str] = TRAIN_SCENARIOS,
) -> dict[str, Any]:
    """The paper's Table 4: each fitted model's accuracy on each scenario's rows.

    Scenarios a–d always appear (``None`` where there are no rows); others that occur are
    appended; rows without a scenario are scored under ``""`` only in ``overall``.
    """
    X_arr = np.asarray(X)
    y_arr = np.asarray(y)
    scen = np.asarray(scenarios).astype(str)
    names = list(SCENARIOS) + sorted(set(scen.tolist()) - set(SCENARIOS) - {""})
    table: dict[str, Any] = {
        "scenarios": names,
        "trained_on": list(trained_on),
        "unseen": [s for s in names if s not in trained_on],
        "n": {s: int(np.sum(scen == s)) for s in names},
        "accuracy": {},
        "overall": {},
        "confusion": {},
    }
    for model_name, model in models.items():
        predicted = np.asarray(model.predict(X_arr)) if len(y_arr) else y_arr
        correct = predicted == y_arr
        table["accuracy"][model_name] = {
            s: (float(np.mean(correct[scen == s])) if np.any(scen == s) else None) for s in names
        }
        table["overall"][model_name] = float(np.mean(correct)) if len(y_arr) else None
        table["confusion"][model_name] = confusion_json(confusion(y_arr, predicted))
    return table
