"""The paper's random-forest and SVM decision makers (§4.2) as scikit-learn Pipelines.

Both are ``MinMaxScaler → InfoGainSelector → CorrelationPCA → classifier``; the classifier
does the paper's model selection inside ``fit``:

- :class:`OOBForestClassifier` grows forests of 10, 15, …, 40 trees (3 random features per
  split, clipped to the components available; unbounded depth) and keeps the size with the
  lowest out-of-bag error;
- :class:`GridSVMClassifier` scores each cell of the RBF grid C ∈ {2^-5, 2^-3, …, 2^17} ×
  γ ∈ {2^-15, 2^-13, …, 2^5} by stratified 10-fold CV accuracy and keeps the best.

Because the selection happens inside the final step, cross-validating a pipeline refits
normalisation, feature selection and PCA on each training fold.  The grid's own inner CV
runs on features preprocessed with the whole training set it was given; the outer CV that
reports accuracy is not affected by this.
"""

from __future__ import annotations

import copy
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np
from joblib import Parallel, delayed
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.ensemble import RandomForestClassifier
from sklearn.exceptions import ConvergenceWarning
from sklearn.model_selection import StratifiedKFold
from sklearn.pipeline import Pipeline
from sklearn.svm import SVC
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

from learners.preprocessing import CorrelationPCA, InfoGainSelector, MinMaxScaler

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


def _fit_svc(
    X: NDArray[np.float64],
    y: NDArray[Any],
    C: float,
    gamma: float,
    cache_size: float,
    max_iter: int,
) -> tuple[SVC, bool]:
    """An RBF SVC fitted on (X, y), and whether libsvm stopped at ``max_iter``."""
    svc = SVC(kernel="rbf", C=C, gamma=gamma, cache_size=cache_size, max_iter=max_iter)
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
    cache_size: float,
    max_iter: int,
) -> tuple[float, bool]:
    """Pooled accuracy of the out-of-fold predictions of one (C, γ) cell; any fold capped."""
    correct = 0
    capped = False
    for train, test in folds:
        svc, hit_cap = _fit_svc(X[train], y[train], C, gamma, cache_size, max_iter)
        correct += int(np.sum(svc.predict(X[test]) == y[test]))
        capped |= hit_cap
    return correct / len(y), capped


class GridSVMClassifier(ClassifierMixin, BaseEstimator):
    """RBF support vector machine with (C, γ) chosen on a grid by stratified k-fold CV.

    Each cell's score is the accuracy of its pooled out-of-fold predictions; every cell
    uses the same folds (shuffled with ``random_state``).  Ties go to the smaller C, then
    the smaller γ.  With a single cell no CV is run.  ``cv`` is lowered to the size of
    the smallest class when that is smaller.

    ``max_iter`` caps libsvm's iterations per fit (LibSVM itself stops at 10^7).  On
    noisy labels the cells with a large C and a small γ otherwise run for millions of
    iterations — tens of seconds each on 300 rows — and are rarely the best; a capped
    cell scores the model libsvm had at the cap, and ``capped_`` marks it.  ``-1``: no cap.

    Attributes
    ----------
    C_grid_, gamma_grid_ : ndarray
    cv_accuracy_ : ndarray of shape (len(C_grid_), len(gamma_grid_)), NaN without CV
    capped_ : ndarray of bool, same shape: some fold of the cell stopped at ``max_iter``
    best_C_, best_gamma_ : float
    n_splits_ : int, folds used (0 without CV)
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
        cache_size: float = 200.0,
        max_iter: int = 100_000,
    ) -> None:
        self.C_grid = C_grid
        self.gamma_grid = gamma_grid
        self.cv = cv
        self.random_state = random_state
        self.n_jobs = n_jobs
        self.cache_size = cache_size
        self.max_iter = max_iter

    def fit(self, X: ArrayLike, y: ArrayLike) -> GridSVMClassifier:
        X_checked, y_checked = validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(y_checked)
        C_grid = np.asarray(self.C_grid, dtype=np.float64).reshape(-1)
        gamma_grid = np.asarray(self.gamma_grid, dtype=np.float64).reshape(-1)
        if min(C_grid.size, gamma_grid.size) == 0 or min(C_grid.min(), gamma_grid.min()) <= 0:
            raise ValueError("C_grid and gamma_grid must be non-empty and positive")
        classes, counts = np.unique(y_checked, return_counts=True)
        if classes.size < 2:
            raise ValueError(f"GridSVMClassifier needs 2 or more classes; got {classes.size} class")
        scores = np.full((C_grid.size, gamma_grid.size), np.nan)
        capped = np.zeros(scores.shape, dtype=bool)
        max_iter = int(self.max_iter)
        n_splits = 0
        if C_grid.size * gamma_grid.size > 1:
            n_splits = min(int(self.cv), int(counts.min()))
            if n_splits < 2:
                raise ValueError(
                    "grid search needs at least 2 samples of every class for cross-validation"
                )
            splitter = StratifiedKFold(n_splits, shuffle=True, random_state=self.random_state)
            folds = list(splitter.split(X_checked, y_checked))
            # libsvm releases the GIL, so threads parallelise without copying the data; the
            # slow large-C cells go first so that the workers finish together.
            order = [
                (i, j) for i in np.argsort(-C_grid, kind="stable") for j in range(gamma_grid.size)
            ]
            cells = Parallel(n_jobs=self.n_jobs, prefer="threads")(
                delayed(_cell_accuracy)(
                    X_checked, y_checked, folds, C_grid[i], gamma_grid[j], self.cache_size, max_iter
                )
                for i, j in order
            )
            for (i, j), (accuracy, hit_cap) in zip(order, cells, strict=True):
                scores[i, j] = accuracy
                capped[i, j] = hit_cap
            best_c, best_g = (
                int(i) for i in np.unravel_index(int(np.argmax(scores)), scores.shape)
            )
        else:
            best_c, best_g = 0, 0
        self.C_grid_ = C_grid
        self.gamma_grid_ = gamma_grid
        self.cv_accuracy_ = scores
        self.capped_ = capped
        self.n_splits_ = n_splits
        self.best_C_ = float(C_grid[best_c])
        self.best_gamma_ = float(gamma_grid[best_g])
        self.svc_, _ = _fit_svc(
            X_checked, y_checked, self.best_C_, self.best_gamma_, self.cache_size, max_iter
        )
        self.classes_ = self.svc_.classes_
        self.n_iter_ = self.svc_.n_iter_
        return self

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
    cache_size: float = 200.0,
    max_iter: int = 100_000,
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
    )
    return Pipeline([*_preprocessing_steps(ig_threshold, variance), ("classify", svm)])
