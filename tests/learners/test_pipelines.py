"""The paper's RF and SVM pipelines: their model selection and their accuracy."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from sklearn.ensemble import RandomForestClassifier
from sklearn.model_selection import StratifiedKFold
from sklearn.svm import SVC

from learners.dataset import load_decisions, synthetic_decisions
from learners.evaluation import stratified_cv
from learners.pipelines import (
    RF_SIZES,
    SVM_C_GRID,
    SVM_GAMMA_GRID,
    GridSVMClassifier,
    OOBForestClassifier,
    make_preprocessing,
    make_rf_pipeline,
    make_svm_pipeline,
    oob_error,
)


@pytest.fixture(scope="module")
def synthetic() -> tuple[np.ndarray, np.ndarray]:
    X, y, _ = load_decisions(synthetic_decisions(300, seed=0))
    return X.to_numpy(), y


def test_the_paper_grids() -> None:
    assert RF_SIZES == (10, 15, 20, 25, 30, 35, 40)
    np.testing.assert_array_equal(np.log2(SVM_C_GRID), np.arange(-5, 18, 2))
    np.testing.assert_array_equal(np.log2(SVM_GAMMA_GRID), np.arange(-15, 6, 2))
    assert len(SVM_C_GRID) * len(SVM_GAMMA_GRID) == 132


def test_pipelines_are_the_paper_steps() -> None:
    for pipeline in (make_rf_pipeline(), make_svm_pipeline()):
        assert [name for name, _ in pipeline.steps] == ["normalise", "select", "pca", "classify"]
    assert [name for name, _ in make_preprocessing().steps] == ["normalise", "select", "pca"]


def test_forest_size_is_chosen_by_oob_error(synthetic: tuple[np.ndarray, np.ndarray]) -> None:
    X, y = synthetic
    Z = make_preprocessing().fit_transform(X, y)
    model = OOBForestClassifier(random_state=4).fit(Z, y)
    np.testing.assert_array_equal(model.sizes_, RF_SIZES)
    assert model.oob_error_.shape == (7,)
    best = int(np.argmin(model.oob_error_))  # first minimum: ties go to the smaller forest
    assert model.best_n_estimators_ == RF_SIZES[best] == len(model.forest_.estimators_)
    # Unbounded depth, 3 features per split clipped to the (two) components available.
    assert Z.shape[1] == 2 and model.forest_.max_features == 2
    assert model.forest_.max_depth is None
    # The warm-started forest equals a forest of that size grown afresh from the same seed.
    fresh = RandomForestClassifier(
        n_estimators=model.best_n_estimators_, max_features=2, oob_score=True, random_state=4
    ).fit(Z, y)
    assert oob_error(fresh, y) == pytest.approx(model.oob_error_[best])
    np.testing.assert_array_equal(fresh.predict(Z), model.predict(Z))


def test_oob_error_leaves_out_rows_without_out_of_bag_votes() -> None:
    X = np.arange(12.0).reshape(-1, 1)
    y = np.array(["C"] * 6 + ["D"] * 6)
    with pytest.warns(UserWarning, match="OOB"):
        forest = RandomForestClassifier(n_estimators=2, oob_score=True, random_state=0).fit(X, y)
    voted = forest.oob_decision_function_.sum(axis=1) > 0
    assert not voted.all()
    expected = np.mean(forest.classes_[forest.oob_decision_function_[voted].argmax(1)] != y[voted])
    assert oob_error(forest, y) == pytest.approx(expected)


def test_svm_grid_scores_every_cell_by_stratified_cv(
    synthetic: tuple[np.ndarray, np.ndarray],
) -> None:
    X, y = synthetic
    Z = make_preprocessing().fit_transform(X, y)
    grid = GridSVMClassifier(C_grid=(0.5, 8.0, 128.0), gamma_grid=(0.125, 2.0), random_state=1)
    grid.fit(Z, y)
    assert grid.cv_accuracy_.shape == (3, 2) and grid.n_splits_ == 10
    i, j = np.unravel_index(np.argmax(grid.cv_accuracy_), grid.cv_accuracy_.shape)
    assert (grid.best_C_, grid.best_gamma_) == (grid.C_grid_[i], grid.gamma_grid_[j])
    # One cell by hand: pooled accuracy of the out-of-fold predictions on the same folds.
    folds = StratifiedKFold(10, shuffle=True, random_state=1).split(Z, y)
    correct = sum(
        int(np.sum(SVC(C=8.0, gamma=2.0).fit(Z[tr], y[tr]).predict(Z[te]) == y[te]))
        for tr, te in folds
    )
    assert grid.cv_accuracy_[1, 1] == pytest.approx(correct / len(y))
    np.testing.assert_array_equal(grid.predict(Z), grid.svc_.predict(Z))


def test_a_single_cell_grid_skips_cross_validation(
    synthetic: tuple[np.ndarray, np.ndarray],
) -> None:
    X, y = synthetic
    grid = GridSVMClassifier(C_grid=(8.0,), gamma_grid=(0.5,)).fit(X, y)
    assert grid.n_splits_ == 0 and np.isnan(grid.cv_accuracy_).all()
    assert (grid.best_C_, grid.best_gamma_) == (8.0, 0.5)


def test_model_selection_is_seeded(synthetic: tuple[np.ndarray, np.ndarray]) -> None:
    X, y = synthetic
    a = make_rf_pipeline(seed=3).fit(X, y)["classify"]
    b = make_rf_pipeline(seed=3).fit(X, y)["classify"]
    np.testing.assert_array_equal(a.oob_error_, b.oob_error_)
    small: dict[str, Any] = {"C_grid": (1.0, 32.0), "gamma_grid": (0.5, 8.0), "seed": 3}
    c = make_svm_pipeline(**small).fit(X, y)["classify"]
    d = make_svm_pipeline(**small, n_jobs=2).fit(X, y)["classify"]
    np.testing.assert_array_equal(c.cv_accuracy_, d.cv_accuracy_)


def test_rf_reaches_090_cv_accuracy_on_synthetic_data(
    synthetic: tuple[np.ndarray, np.ndarray],
) -> None:
    X, y = synthetic
    # Nested: the forest size is chosen again inside every training fold.
    result = stratified_cv(make_rf_pipeline(seed=0), X, y, n_splits=10, seed=0)
    assert result.accuracy >= 0.9


def test_svm_reaches_090_cv_accuracy_on_synthetic_data(
    synthetic: tuple[np.ndarray, np.ndarray],
) -> None:
    X, y = synthetic
    svm = make_svm_pipeline(seed=0, n_jobs=2).fit(X, y)["classify"]
    assert svm.cv_accuracy_.shape == (12, 11)
    assert np.max(svm.cv_accuracy_) >= 0.9
    # The selected cell, cross-validated with preprocessing refitted per fold.
    fixed = make_svm_pipeline(C_grid=(svm.best_C_,), gamma_grid=(svm.best_gamma_,))
    assert stratified_cv(fixed, X, y, n_splits=10, seed=0).accuracy >= 0.9


@pytest.mark.slow
def test_svm_reaches_090_with_the_grid_nested_in_every_fold(
    synthetic: tuple[np.ndarray, np.ndarray],
) -> None:
    X, y = synthetic
    result = stratified_cv(make_svm_pipeline(seed=0, n_jobs=2), X, y, n_splits=10, seed=0)
    assert result.accuracy >= 0.9
