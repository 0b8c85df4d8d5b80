"""The decisions table, cross-validation without leakage, and the Table 4 layout."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.model_selection import StratifiedKFold
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import MinMaxScaler

from learners.dataset import fingerprint, load_decisions, synthetic_decisions
from learners.evaluation import (
    confusion,
    held_out_split,
    leave_one_participant_out,
    scenario_table,
    stratified_cv,
)
from learners.pipelines import make_rf_pipeline
from sim.features import CONTEXT_COLUMNS, FEATURE_NAMES

# --- the decisions table -------------------------------------------------------------


def test_load_decisions_from_csv_and_frame(tmp_path: Path) -> None:
    frame = synthetic_decisions(40, seed=1)
    path = tmp_path / "decisions.csv"
    frame.to_csv(path, index=False)
    X, y, meta = load_decisions(path)
    assert list(X.columns) == list(FEATURE_NAMES) and X.dtypes.eq(np.float64).all()
    assert set(y) <= {"C", "D"} and len(y) == 40
    assert list(meta.columns) == list(CONTEXT_COLUMNS)
    X2, y2, _ = load_decisions(frame)
    pd.testing.assert_frame_equal(X, X2)
    np.testing.assert_array_equal(y, y2)


def test_context_columns_may_be_absent_or_empty(tmp_path: Path) -> None:
    frame = synthetic_decisions(10).loc[:, [*FEATURE_NAMES, "label", "scenario"]]
    frame.loc[0, "scenario"] = None
    path = tmp_path / "d.csv"
    frame.to_csv(path, index=False)
    _, _, meta = load_decisions(path)
    assert meta["scenario"].iloc[0] == "" and (meta["participant"] == "").all()
    assert meta["reaction_time_ms"].isna().all()


def test_numeric_ids_read_as_text_whatever_the_source(tmp_path: Path) -> None:
    # A frame built from database rows holds ids with gaps as floats (1.0, NaN).
    frame = synthetic_decisions(4).assign(participant=[1, 2, None, 4], study=3)
    _, _, meta = load_decisions(frame)
    assert meta["participant"].tolist() == ["1", "2", "", "4"]
    assert meta["study"].tolist() == ["3"] * 4
    path = tmp_path / "d.csv"
    frame.assign(participant=["1", "2", "", "4"]).to_csv(path, index=False)
    assert fingerprint(*load_decisions(path)) == fingerprint(*load_decisions(frame))


def test_missing_columns_are_named() -> None:
    frame = synthetic_decisions(5).drop(columns=["td", "ODC", "label"])
    with pytest.raises(ValueError, match="missing columns: ODC, td, label"):
        load_decisions(frame)


def test_bad_labels_and_values_are_reported_with_rows() -> None:
    frame = synthetic_decisions(8)
    frame.loc[3, "label"] = "cooperate"
    with pytest.raises(ValueError, match=r"values must be C or D; got 'cooperate' in rows 3"):
        load_decisions(frame)
    frame = synthetic_decisions(8)
    frame["RCC"] = frame["RCC"].astype(object)
    frame.loc[[1, 5], "RCC"] = ["x", None]
    with pytest.raises(ValueError, match=r"column RCC: missing or non-numeric values in rows 1, 5"):
        load_decisions(frame)
    with pytest.raises(ValueError, match="no rows"):
        load_decisions(synthetic_decisions(3).iloc[0:0])
    with pytest.raises(FileNotFoundError):
        load_decisions("/nonexistent/decisions.csv")


def test_fingerprint_names_the_canonical_rows(tmp_path: Path) -> None:
    frame = synthetic_decisions(20, seed=2)
    X, y, meta = load_decisions(frame)
    digest = fingerprint(X, y, meta)
    assert len(digest) == 64
    path = tmp_path / "d.csv"
    frame.to_csv(path, index=False)
    assert fingerprint(*load_decisions(path)) == digest  # CSV round trip keeps the floats
    extra = frame.assign(sim_time=0.0, decided_by="human")  # other context is not hashed
    assert fingerprint(*load_decisions(extra)) == digest
    changed = frame.copy()
    changed.loc[7, "td"] += 1e-9
    assert fingerprint(*load_decisions(changed)) != digest
    assert fingerprint(*load_decisions(frame.iloc[::-1])) != digest  # order matters (folds)


# --- cross-validation ----------------------------------------------------------------


class AboveHalf(ClassifierMixin, BaseEstimator):
    """Learns nothing: D when the first feature exceeds 0.5.  Its accuracy after min–max
    scaling depends only on which rows the scaler saw."""

    def fit(self, X: Any, y: Any) -> AboveHalf:
        self.classes_ = np.array(["C", "D"])
        return self

    def predict(self, X: Any) -> np.ndarray:
        return np.where(np.asarray(X)[:, 0] > 0.5, "D", "C")


def test_preprocessing_is_fitted_inside_each_fold() -> None:
    # x in [0, 10], D exactly when x > 5, plus one D outlier at x = 100.  Scaled on the
    # rows of a training fold without the outlier, 0.5 falls near x = 5 and the fold is
    # classified well; scaled on the full set (the outlier included), 0.5 falls at x = 50
    # and every ordinary D row of that fold becomes C.
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.uniform(0, 10, 39), [100.0]])
    y = np.where(x > 5, "D", "C")
    X = x.reshape(-1, 1)
    pipeline = Pipeline([("normalise", MinMaxScaler()), ("classify", AboveHalf())])
    folds = list(StratifiedKFold(10, shuffle=True, random_state=0).split(X, y))
    per_fold = np.empty(40, dtype=object)
    leaky = np.empty(40, dtype=object)
    full_scaler = MinMaxScaler().fit(X)
    for train, test in folds:
        per_fold[test] = clone(pipeline).fit(X[train], y[train]).predict(X[test])
        leaky[test] = AboveHalf().fit(None, None).predict(full_scaler.transform(X[test]))
    outlier_fold = next(test for _, test in folds if 39 in test)
    assert np.mean(per_fold[outlier_fold] == y[outlier_fold]) > np.mean(
        leaky[outlier_fold] == y[outlier_fold]
    )
    result = stratified_cv(pipeline, X, y, n_splits=10, seed=0)
    np.testing.assert_array_equal(result.predictions, per_fold)
    assert result.accuracy == pytest.approx(np.mean(per_fold == y))
    assert result.accuracy > np.mean(leaky == y)


def test_the_paper_pipeline_is_refitted_per_fold() -> None:
    X, y, _ = load_decisions(synthetic_decisions(120, seed=5))
    X_arr = X.to_numpy()
    pipeline = make_rf_pipeline(sizes=(10,), seed=1)
    folds = StratifiedKFold(5, shuffle=True, random_state=2).split(X_arr, y)
    expected = np.empty(len(y), dtype=object)
    for train, test in folds:
        expected[test] = clone(pipeline).fit(X_arr[train], y[train]).predict(X_arr[test])
    result = stratified_cv(pipeline, X_arr, y, n_splits=5, seed=2)
    np.testing.assert_array_equal(result.predictions, expected)
    assert len(result.fold_accuracies) == result.n_splits == 5
    assert result.confusion.sum() == len(y)


def test_cv_lowers_the_folds_to_the_smallest_class() -> None:
    X = np.arange(20.0).reshape(-1, 1)
    y = np.array(["C"] * 17 + ["D"] * 3)
    result = stratified_cv(AboveHalf(), X, y, n_splits=10)
    assert result.n_splits == 3
    with pytest.raises(ValueError, match="at least 2 rows"):
        stratified_cv(AboveHalf(), X, np.array(["C"] * 19 + ["D"]))


def test_confusion_rows_are_true_moves_columns_predicted() -> None:
    matrix = confusion(["C", "C", "C", "D", "D"], ["C", "D", "D", "D", "C"])
    np.testing.assert_array_equal(matrix, [[1, 2], [1, 1]])


def test_leave_one_participant_out() -> None:
    X, y, meta = load_decisions(synthetic_decisions(120, seed=6))
    result = leave_one_participant_out(
        make_rf_pipeline(sizes=(10,)), X.to_numpy(), y, meta["participant"]
    )
    participants = sorted(set(meta["participant"]))
    assert sorted(result["per_participant"]) == participants
    assert sum(p["n"] for p in result["per_participant"].values()) == 120
    assert result["accuracy"] >= 0.85
    with pytest.raises(ValueError, match="participant"):
        leave_one_participant_out(AboveHalf(), X.to_numpy(), y, [""] * 120)


# --- Table 4 -------------------------------------------------------------------------


def test_held_out_split_never_trains_on_unseen_scenarios() -> None:
    frame = synthetic_decisions(200, seed=7)
    _, y, meta = load_decisions(frame)
    scenarios = meta["scenario"].to_numpy(dtype=str)
    train, test = held_out_split(y, scenarios, test_fraction=0.25, seed=0)
    assert set(scenarios[train]) == {"a", "b", "d"}
    assert np.all(np.isin(np.flatnonzero(scenarios == "c"), test))
    assert not set(train) & set(test) and len(train) + len(test) == 200
    n_abd = int(np.sum(scenarios != "c"))
    assert len(train) == n_abd - int(np.ceil(0.25 * n_abd))
    only_c = held_out_split(y, scenarios, train_scenarios=("c",), test_fraction=0.0)
    assert set(scenarios[only_c[0]]) == {"c"}
    with pytest.raises(ValueError, match="no rows of scenarios e to train on"):
        held_out_split(y, scenarios, train_scenarios=("e",))
    # Without scenario values the whole table is one training scenario.
    blank = held_out_split(y, np.full(200, ""), test_fraction=0.5)
    assert len(blank[0]) == len(blank[1]) == 100


def test_scenario_table_layout() -> None:
    class Always:
        def __init__(self, move: str) -> None:
            self.move = move

        def predict(self, X: Any) -> np.ndarray:
            return np.full(len(X), self.move)

    X = np.zeros((6, 13))
    y = np.array(["C", "C", "D", "D", "D", "C"])
    scenarios = np.array(["a", "a", "b", "c", "c", "e"])
    table = scenario_table({"dove": Always("C"), "hawk": Always("D")}, X, y, scenarios)
    assert table["scenarios"] == ["a", "b", "c", "d", "e"]
    assert table["unseen"] == ["c", "e"] and table["trained_on"] == ["a", "b", "d"]
    assert table["n"] == {"a": 2, "b": 1, "c": 2, "d": 0, "e": 1}
    assert table["accuracy"]["dove"] == {"a": 1.0, "b": 0.0, "c": 0.0, "d": None, "e": 1.0}
    assert table["accuracy"]["hawk"]["c"] == 1.0
    assert table["overall"]["hawk"] == pytest.approx(0.5)
    assert table["confusion"]["dove"]["matrix"] == [[3, 0], [3, 0]]
