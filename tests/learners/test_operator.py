"""Saved models and the ModelOperator that lets them drive the simulated robot."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from learners.dataset import load_decisions, synthetic_decisions
from learners.models import load_model, save_model
from learners.operator import ModelOperator
from learners.pipelines import make_rf_pipeline
from sim.features import FEATURE_NAMES, DecisionRequest
from sim.operators import Operator
from tests.requests import decision_request


def request(**features: float) -> DecisionRequest:
    return decision_request(1.0, **features)


@pytest.fixture(scope="module")
def model_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    X, y, _ = load_decisions(synthetic_decisions(200, seed=0))
    pipeline = make_rf_pipeline(seed=0, n_jobs=2).fit(X.to_numpy(), y)
    out = tmp_path_factory.mktemp("run") / "rf"
    return save_model(
        pipeline,
        out,
        learner="rf",
        metrics={"training_accuracy": 1.0},
        dataset_fingerprint="abc",
        extra={"trained_on": ["a", "b", "d"]},
    )


def test_saved_model_has_its_metadata(model_dir: Path) -> None:
    meta = json.loads((model_dir / "model.json").read_text())
    assert meta["learner"] == "rf" and meta["features"] == list(FEATURE_NAMES)
    assert meta["classes"] == ["C", "D"] and meta["dataset_fingerprint"] == "abc"
    assert meta["trained_on"] == ["a", "b", "d"]
    assert {"python", "numpy", "scikit-learn"} <= set(meta["versions"])
    saved = load_model(model_dir)
    # Saved for one-row decisions: no worker pools inside.
    assert saved.estimator["classify"].n_jobs is None
    assert saved.estimator["classify"].forest_.n_jobs is None


def test_model_operator_follows_the_learned_rule(model_dir: Path) -> None:
    operator = ModelOperator.load(model_dir)
    assert isinstance(operator, Operator)
    assert operator.name == "model:rf:rf"
    # The synthetic rule: D when td >= 6 or ODC <= 4, else C.
    assert operator.decide(request(td=9.0, ODC=10.0)) == "D"
    assert operator.decide(request(td=1.0, ODC=1.0)) == "D"
    assert operator.decide(request(td=1.0, ODC=10.0)) == "C"


def test_model_operator_uses_feature_names_order(model_dir: Path) -> None:
    saved = load_model(model_dir)
    operator = ModelOperator(saved.estimator, name="rf")
    rng = np.random.default_rng(1)
    rows = pd.DataFrame(rng.uniform(0, 12, (20, 13)), columns=list(FEATURE_NAMES))
    expected = saved.estimator.predict(rows.to_numpy())
    moves = [operator.decide(request(**row)) for row in rows.to_dict("records")]
    assert moves == list(expected)


def test_loading_errors_are_explicit(model_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="is a training run, not a model; pick one of: .*rf"):
        ModelOperator.load(model_dir.parent)
    with pytest.raises(FileNotFoundError):
        ModelOperator.load(tmp_path)
    meta = json.loads((model_dir / "model.json").read_text())
    other = tmp_path / "other"
    other.mkdir()
    (other / "model.json").write_text(json.dumps(meta | {"features": ["td"]}))
    with pytest.raises(ValueError, match="expects features"):
        load_model(other)


def test_a_model_must_predict_moves() -> None:
    class Numbers:
        def predict(self, X: np.ndarray) -> np.ndarray:
            return np.array([1])

    with pytest.raises(ValueError, match="a move is C or D"):
        ModelOperator(Numbers(), name="numbers").decide(request())


@pytest.mark.slow
def test_a_trained_model_drives_the_simulated_robot(tmp_path: Path) -> None:
    from sim import run_episode, scenario_config
    from sim.operators import bot_operator

    rows = []
    for seed in (1, 2, 3):
        _, episode = run_episode(scenario_config("a"), seed, bot_operator("noisy-threshold", seed))
        rows += episode
    X, y, _ = load_decisions(pd.DataFrame(rows))
    pipeline = make_rf_pipeline(sizes=(10,), seed=0).fit(X.to_numpy(), y)
    path = save_model(pipeline, tmp_path / "rf", learner="rf", metrics={}, dataset_fingerprint="")
    operator = ModelOperator.load(path)
    metrics, decided = run_episode(scenario_config("a"), 4, operator)
    assert metrics["decisions"] == len(decided) > 0
    assert {row["label"] for row in decided} <= {"C", "D"}
