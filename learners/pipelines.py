"""The paper's random-forest and SVM decision makers (§4.2) as scikit-learn Pipelines.

Both are ``MinMaxScaler → InfoGainSelector → CorrelationPCA → classifier``; the classifier
does the paper's model selection inside ``fit``:

- :class:`OOBForestClassifier` grows forests of 10, 15, …, 40 trees (3 random features per
  split, clipped to the components available; unbounded depth) and keeps the size with the
  lowest out-of-bag error;
- :class:`GridSVMClassifier` scores each cell of the RBF grid C ∈ {2^-5, 2^-3, …, 2^17} ×
  γ ∈ {2^-15, 2^-13, …, 2^5} by stratified 10-fold CV accuracy and keeps the best (above
  1,000 rows by successive halving over the same cells, :mod:`learners.svm_search`).

Because the selection happens inside the final step, cross-validating a pipeline refits
normalisation, feature selection and PCA on each training fold.  The grid's own inner CV
runs on features preprocessed with the whole training set it was given; the outer CV that
reports accuracy is not affected by this.
"""

from __future__ import annotations

import copy
import math
import warnings
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from joblib import Parallel, delayed
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.ensemble import RandomForestClassifier
from sklearn.exceptions import ConvergenceWarning
from sklearn.pipeline import Pipeline
from sklearn.svm import SVC
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

from learners.preprocessing import CorrelationPCA, InfoGainSelector, MinMaxScaler
from learners.svm_search import (
    HALVING_ABOVE,
    HALVING_FACTOR,
    HALVING_MIN_ROWS,
    Round,
    SearchCallback,
    SearchProgress,
    choose_search,
    cost_order,
    halving_schedule,
    nested_order,
    round_folds,
    survivors,
)

__all__ = [
    "RF_SIZES",
    "SVM_C_GRID",
    "SVM_GAMMA_GRID",
    "GridSVMClassifier",
    "OOBForestClassifier",
    "make_preprocessing",
    "make_rf_pipeline",
    "make_svm_pipeline",
    "oob_error",
]

RF_SIZES: tuple[int, ...] = tuple(range(10, 41, 5))
SVM_C_GRID: tuple[float, ...] = tuple(2.0**e for e in range(-5, 18, 2))  # 12 values
SVM_GAMMA_GRID: tuple[float, ...] = tuple(2.0**e for e in range(-15, 6, 2))  # 11 values
DEFAULT_IG_THRESHOLD = 0.01  # bits; MDL gives exactly 0 to features it cannot split
DEFAULT_VARIANCE = 0.95


def oob_error(forest: RandomForestClassifier, y: ArrayLike) -> float:
    """Out-of-bag error of a forest fitted with ``oob_score=True``.

    Rows that every tree drew into its bootstrap have no out-of-bag vote; scikit-learn's
    ``oob_score_`` counts them as predictions of the first class, here they are left out.
    """
    votes = np.asarray(forest.oob_decision_function_)
    voted = votes.sum(axis=1) > 0
    if not voted.any():
        return float("nan")
    predicted = forest.classes_[np.argmax(votes[voted], axis=1)]
    return float(np.mean(predicted != np.asarray(y)[voted]))


class OOBForestClassifier(ClassifierMixin, BaseEstimator):
    """Random forest whose size is chosen by out-of-bag error.

    Forests of each size in ``sizes`` are grown incrementally from one seed (warm start),
    so the forest of 15 trees is the forest of 10 plus five; ties go to the smaller forest.
    The OOB error is taken over the rows that have out-of-bag votes (see :func:`oob_error`).

    Attributes
    ----------
    sizes_ : ndarray of int, ascending
    oob_error_ : ndarray of float, the OOB error of each size in ``sizes_``
    best_n_estimators_ : int
    forest_ : RandomForestClassifier, the chosen forest
    classes_ : ndarray
    """

    def __init__(
        self,
        sizes: Sequence[int] = RF_SIZES,
        max_features: int = 3,
        random_state: int | None = 0,
        n_jobs: int | None = None,
    ) -> None:
        self.sizes = sizes
        self.max_features = max_features
        self.random_state = random_state
        self.n_jobs = n_jobs

    def fit(self, X: ArrayLike, y: ArrayLike) -> OOBForestClassifier:
        X_checked, y_checked = validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(y_checked)
        sizes = np.array(sorted({int(s) for s in self.sizes}), dtype=int)
        if sizes.size == 0 or sizes[0] < 1:
            raise ValueError(f"sizes must be positive tree counts, got {self.sizes!r}")
        if int(self.max_features) < 1:
            raise ValueError(f"max_features must be >= 1, got {self.max_features!r}")
        forest = RandomForestClassifier(
            n_estimators=int(sizes[0]),
            max_features=min(int(self.max_features), X_checked.shape[1]),
            max_depth=None,
            bootstrap=True,
            oob_score=True,
            warm_start=True,
            random_state=self.random_state,
            n_jobs=self.n_jobs,
        )
        errors: list[float] = []
        best: RandomForestClassifier | None = None
        best_error = np.inf
        for size in sizes:
            forest.set_params(n_estimators=int(size))
            with warnings.catch_warnings():
                # Rows in-bag for every tree; oob_error() leaves them out instead.
                warnings.filterwarnings("ignore", "Some inputs do not have OOB scores")
                forest.fit(X_checked, y_checked)
            errors.append(oob_error(forest, y_checked))
            if best is None or errors[-1] < best_error:  # NaN (no OOB rows) never wins
                best = copy.deepcopy(forest)
                best_error = errors[-1] if np.isfinite(errors[-1]) else np.inf
        assert best is not None
        best.set_params(warm_start=False)
        self.sizes_ = sizes
        self.oob_error_ = np.array(errors)
        self.best_n_estimators_ = int(best.n_estimators)
        self.forest_ = best
        self.classes_ = best.classes_
        return self

    def predict(self, X: ArrayLike) -> NDArray[Any]:
        check_is_fitted(self)
        return np.asarray(self.forest_.predict(validate_data(self, X, reset=False)))

    def predict_proba(self, X: ArrayLike) -> NDArray[np.float64]:
        check_is_fitted(self)
        return np.asarray(self.forest_.predict_proba(validate_data(self, X, reset=False)))


def auto_cache_mb(n_rows: int) -> float:
    """libsvm's kernel cache for ``n_rows`` training rows: the whole kernel matrix
    (float32) when it fits in 1 GB, never less than libsvm's usual 200 MB.

    The cache only saves recomputing kernel values, so its size never changes a result.
    """
    return float(min(max(math.ceil(4.0 * n_rows * n_rows / 2**20) + 8, 200), 1024))


def _fit_svc(
    X: NDArray[np.float64],
    y: NDArray[Any],
    C: float,
    gamma: float,
    cache_size: float | None,
    max_iter: int,
) -> tuple[SVC, bool]:
    """An RBF SVC fitted on (X, y), and whether libsvm stopped at ``max_iter``."""
    cache = auto_cache_mb(len(y)) if cache_size is None else cache_size
    svc = SVC(kernel="rbf", C=C, gamma=gamma, cache_size=cache, max_iter=max_iter)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)  # reported as ``capped_``
        svc.fit(X, y)
    return svc, bool(max_iter > 0 and np.any(svc.n_iter_ >= max_iter))


def _cell_accuracy(
    X: NDArray[np.float64],
    y: NDArray[Any],
    folds: list[tuple[NDArray[np.intp], NDArray[np.intp]]],
    C: float,
    gamma: float,
    cache_size: float | None,
    max_iter: int,
) -> tuple[float, bool]:
    """Pooled accuracy of the out-of-fold predictions of one (C, γ) cell; any fold capped."""
    correct = 0
    tested = 0
    capped = False
    for train, test in folds:
        svc, hit_cap = _fit_svc(X[train], y[train], C, gamma, cache_size, max_iter)
        correct += int(np.sum(svc.predict(X[test]) == y[test]))
        tested += len(test)
        capped |= hit_cap
    return correct / tested, capped


class GridSVMClassifier(ClassifierMixin, BaseEstimator):
    """RBF support vector machine with (C, γ) chosen on a grid by stratified k-fold CV.

    Each cell's score is the accuracy of its pooled out-of-fold predictions; every cell
    uses the same folds (shuffled with ``random_state``).  Ties go to the smaller C, then
    the smaller γ.  With a single cell no CV is run.  ``cv`` is lowered to the size of
    the smallest class when that is smaller.

    ``search`` picks how the grid is searched (:mod:`learners.svm_search`): ``exhaustive``
    scores every cell on all rows (the paper); ``halving`` runs successive halving over
    the same cells; ``auto`` (default) is exhaustive up to ``halving_above`` rows.

    ``max_iter`` caps libsvm's iterations per fit (LibSVM itself stops at 10^7).  On
    noisy labels the cells with a large C and a small γ otherwise run for millions of
    iterations — tens of seconds each on 300 rows — and are rarely the best; a capped
    cell scores the model libsvm had at the cap, and ``capped_`` marks it.  ``-1``: no cap.
    ``cache_size`` (MB per fit) defaults to :func:`auto_cache_mb`; it changes speed only.
    ``n_jobs`` cells are scored at once (threads, or the Dask workers under joblib's Dask
    backend); ``progress`` is called after every cell with a
    :class:`~learners.svm_search.SearchProgress`.

    Attributes
    ----------
    C_grid_, gamma_grid_ : ndarray
    cv_accuracy_ : ndarray of shape (len(C_grid_), len(gamma_grid_)), NaN without CV; with
        halving, each cell's score in the last round it took part in
    cv_rows_ : ndarray of int, same shape: the rows each cell was last scored on
    capped_ : ndarray of bool, same shape: some fold of the cell stopped at ``max_iter``
    best_C_, best_gamma_ : float
    n_splits_ : int, folds used on all rows (0 without CV)
    search_ : dict, which search ran: its rounds, fits and the cell that won
    svc_ : SVC fitted on all the data with the best cell
    n_iter_ : libsvm iterations of ``svc_``
    classes_ : ndarray
    """

    def __init__(
        self,
        C_grid: Sequence[float] = SVM_C_GRID,
        gamma_grid: Sequence[float] = SVM_GAMMA_GRID,
        cv: int = 10,
        random_state: int | None = 0,
        n_jobs: int | None = None,
        cache_size: float | None = None,
        max_iter: int = 100_000,
        search: str = "auto",
        halving_above: int = HALVING_ABOVE,
        halving_factor: int = HALVING_FACTOR,
        halving_min_rows: int = HALVING_MIN_ROWS,
        progress: SearchCallback | None = None,
    ) -> None:
        self.C_grid = C_grid
        self.gamma_grid = gamma_grid
        self.cv = cv
        self.random_state = random_state
        self.n_jobs = n_jobs
        self.cache_size = cache_size
        self.max_iter = max_iter
        self.search = search
        self.halving_above = halving_above
        self.halving_factor = halving_factor
        self.halving_min_rows = halving_min_rows
        self.progress = progress

    def fit(self, X: ArrayLike, y: ArrayLike) -> GridSVMClassifier:
        X_checked, y_checked = validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(y_checked)
        C_grid = np.asarray(self.C_grid, dtype=np.float64).reshape(-1)
        gamma_grid = np.asarray(self.gamma_grid, dtype=np.float64).reshape(-1)
        if min(C_grid.size, gamma_grid.size) == 0 or min(C_grid.min(), gamma_grid.min()) <= 0:
            raise ValueError("C_grid and gamma_grid must be non-empty and positive")
        classes = np.unique(y_checked)
        if classes.size < 2:
            raise ValueError(f"GridSVMClassifier needs 2 or more classes; got {classes.size} class")
        kind = choose_search(self.search, len(y_checked), above=int(self.halving_above))
        self.C_grid_ = C_grid
        self.gamma_grid_ = gamma_grid
        self.cv_accuracy_ = np.full((C_grid.size, gamma_grid.size), np.nan)
        self.cv_rows_ = np.zeros(self.cv_accuracy_.shape, dtype=int)
        self.capped_ = np.zeros(self.cv_accuracy_.shape, dtype=bool)
        self.n_splits_ = 0
        best_c, best_g = 0, 0
        if C_grid.size * gamma_grid.size > 1:
            best_c, best_g = self._search(X_checked, y_checked, kind)
        else:
            self.search_: dict[str, Any] = {"kind": "fixed", "requested": self.search, "fits": 0}
        self.best_C_ = float(C_grid[best_c])
        self.best_gamma_ = float(gamma_grid[best_g])
        self.svc_, _ = _fit_svc(
            X_checked,
            y_checked,
            self.best_C_,
            self.best_gamma_,
            self.cache_size,
            int(self.max_iter),
        )
        self.classes_ = self.svc_.classes_
        self.n_iter_ = self.svc_.n_iter_
        return self

    def _schedule(self, n_rows: int, kind: str) -> list[Round]:
        n_cells = self.C_grid_.size * self.gamma_grid_.size
        if kind == "exhaustive":
            return [Round(n_rows, n_cells)]
        return halving_schedule(
            n_rows, n_cells, factor=int(self.halving_factor), min_rows=int(self.halving_min_rows)
        )

    def _search(self, X: NDArray[np.float64], y: NDArray[Any], kind: str) -> tuple[int, int]:
        """Run the rounds; fills the score matrices and ``search_``; the winning cell."""
        schedule = self._schedule(len(y), kind)
        order = nested_order(y, self.random_state) if len(schedule) > 1 else None
        planned = [
            round_folds(y, self._round_rows(order, r.rows, len(y)), int(self.cv), self.random_state)
            for r in schedule
        ]
        total_fits = sum(r.cells * k for r, (k, _) in zip(schedule, planned, strict=True))
        work = [r.cells * k * r.rows**2 for r, (k, _) in zip(schedule, planned, strict=True)]
        cells = [(i, j) for i in range(self.C_grid_.size) for j in range(self.gamma_grid_.size)]
        fits_done, work_done = 0, 0.0
        rounds = []
        for number, (plan, (n_splits, folds)) in enumerate(zip(schedule, planned, strict=True)):
            scores: dict[tuple[int, int], float] = {}
            for done, (cell, (accuracy, hit_cap)) in enumerate(
                self._score_cells(X, y, folds, cells), start=1
            ):
                scores[cell] = accuracy
                self.cv_accuracy_[cell] = accuracy
                self.cv_rows_[cell] = plan.rows
                self.capped_[cell] = hit_cap
                fits_done += n_splits
                work_done += work[number] / plan.cells
                if self.progress is not None:
                    self.progress(
                        SearchProgress(
                            kind,
                            number + 1,
                            len(schedule),
                            plan.rows,
                            done,
                            plan.cells,
                            fits_done,
                            total_fits,
                            work_done / sum(work),
                        )
                    )
            rounds.append(
                {
                    "round": number + 1,
                    "rows": plan.rows,
                    "cells": len(cells),
                    "n_splits": n_splits,
                    "fits": len(cells) * n_splits,
                }
            )
            is_last = number == len(schedule) - 1
            keep = 1 if is_last else schedule[number + 1].cells
            cells = survivors(cells, scores, keep)
        self.n_splits_ = planned[-1][0]
        best_c, best_g = cells[0]
        exhaustive_fits = self.C_grid_.size * self.gamma_grid_.size * self.n_splits_
        self.search_ = {
            "kind": kind,
            "requested": self.search,
            "halving_above": int(self.halving_above),
            "factor": int(self.halving_factor) if kind == "halving" else None,
            "rounds": rounds,
            "fits": fits_done,
            "full_fits": rounds[-1]["fits"],
            "exhaustive_fits": exhaustive_fits,
            "work_vs_exhaustive": sum(work) / (exhaustive_fits * len(y) ** 2),
            "best": {
                "C": float(self.C_grid_[best_c]),
                "gamma": float(self.gamma_grid_[best_g]),
                "log2_C": math.log2(self.C_grid_[best_c]),
                "log2_gamma": math.log2(self.gamma_grid_[best_g]),
                "cv_accuracy": float(self.cv_accuracy_[best_c, best_g]),
                "rows": int(self.cv_rows_[best_c, best_g]),
            },
        }
        return best_c, best_g

    @staticmethod
    def _round_rows(order: NDArray[np.intp] | None, rows: int, n_rows: int) -> NDArray[np.intp]:
        if order is None or rows >= n_rows:
            return np.arange(n_rows, dtype=np.intp)
        return np.sort(order[:rows])

    def _score_cells(
        self,
        X: NDArray[np.float64],
        y: NDArray[Any],
        folds: list[tuple[NDArray[np.intp], NDArray[np.intp]]],
        cells: Sequence[tuple[int, int]],
    ) -> Iterator[tuple[tuple[int, int], tuple[float, bool]]]:
        """Each cell's (accuracy, capped), in the order they finish being collected."""
        # libsvm releases the GIL, so threads parallelise without copying the data; the
        # slow large-C cells go first so that the workers finish together.
        order = list(cost_order(cells, self.C_grid_))
        results = Parallel(n_jobs=self.n_jobs, prefer="threads", return_as="generator")(
            delayed(_cell_accuracy)(
                X,
                y,
                folds,
                self.C_grid_[i],
                self.gamma_grid_[j],
                self.cache_size,
                int(self.max_iter),
            )
            for i, j in order
        )
        yield from zip(order, results, strict=True)

    def predict(self, X: ArrayLike) -> NDArray[Any]:
        check_is_fitted(self)
        return np.asarray(self.svc_.predict(validate_data(self, X, reset=False)))

    def decision_function(self, X: ArrayLike) -> NDArray[np.float64]:
        check_is_fitted(self)
        return np.asarray(self.svc_.decision_function(validate_data(self, X, reset=False)))


def make_preprocessing(
    *, ig_threshold: float = DEFAULT_IG_THRESHOLD, variance: float = DEFAULT_VARIANCE
) -> Pipeline:
    """The paper's §4.1: min–max normalisation → information-gain selection → correlation PCA."""
    return Pipeline(_preprocessing_steps(ig_threshold, variance))


def _preprocessing_steps(ig_threshold: float, variance: float) -> list[tuple[str, Any]]:
    return [
        ("normalise", MinMaxScaler()),
        ("select", InfoGainSelector(threshold=ig_threshold)),
        ("pca", CorrelationPCA(variance=variance)),
    ]


def make_rf_pipeline(
    *,
    sizes: Sequence[int] = RF_SIZES,
    max_features: int = 3,
    ig_threshold: float = DEFAULT_IG_THRESHOLD,
    variance: float = DEFAULT_VARIANCE,
    seed: int = 0,
    n_jobs: int | None = None,
) -> Pipeline:
    """Preprocessing → :class:`OOBForestClassifier` (pass one size to fix the forest)."""
    forest = OOBForestClassifier(
        sizes=tuple(sizes), max_features=max_features, random_state=seed, n_jobs=n_jobs
    )
    return Pipeline([*_preprocessing_steps(ig_threshold, variance), ("classify", forest)])


def make_svm_pipeline(
    *,
    C_grid: Sequence[float] = SVM_C_GRID,
    gamma_grid: Sequence[float] = SVM_GAMMA_GRID,
    cv: int = 10,
    ig_threshold: float = DEFAULT_IG_THRESHOLD,
    variance: float = DEFAULT_VARIANCE,
    seed: int = 0,
    n_jobs: int | None = None,
    cache_size: float | None = None,
    max_iter: int = 100_000,
    search: str = "auto",
    halving_above: int = HALVING_ABOVE,
    progress: SearchCallback | None = None,
) -> Pipeline:
    """Preprocessing → :class:`GridSVMClassifier` (pass one C and one γ to fix the SVM)."""
    svm = GridSVMClassifier(
        C_grid=tuple(C_grid),
        gamma_grid=tuple(gamma_grid),
        cv=cv,
        random_state=seed,
        n_jobs=n_jobs,
        cache_size=cache_size,
        max_iter=max_iter,
        search=search,
        halving_above=halving_above,
        progress=progress,
    )
    return Pipeline([*_preprocessing_steps(ig_threshold, variance), ("classify", svm)])
