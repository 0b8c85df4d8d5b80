"""Train and score the decision makers: the plain functions behind ``giveway train/score``.

:func:`train` reads a decisions table, holds out decisions for the paper's Table 4
(training scenarios a, b, d by default, with 30 % of their rows held out and every row of
the other scenarios unseen), fits the requested learners on the rest, cross-validates
them, writes one model directory per learner and the report.  :func:`score` replays a
saved model on a decisions table, per scenario.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from learners.dataset import fingerprint, load_decisions
from learners.evaluation import (
    TRAIN_SCENARIOS,
    confusion_json,
    held_out_split,
    leave_one_participant_out,
    scenario_table,
    stratified_cv,
)
from learners.models import load_model, save_model
from learners.pipelines import (
    DEFAULT_IG_THRESHOLD,
    DEFAULT_VARIANCE,
    make_preprocessing,
    make_rf_pipeline,
    make_svm_pipeline,
)
from learners.report import (
    build_report,
    info_gain_section,
    neat_section,
    pca_section,
    rf_section,
    svm_section,
    write_report,
)
from sim.features import FEATURE_NAMES

if TYPE_CHECKING:
    from learners.neat_config import Regime

__all__ = ["LEARNERS", "REGIMES", "Progress", "score", "train"]

Progress = Callable[[float, str], None]  # (fraction done in [0, 1], what is happening)
LEARNERS = ("rf", "svm", "neat", "all")
REGIMES = ("complexification", "simplification", "blended")
CHOSEN_REGIME = "simplification"  # the paper's §5 picks simplification's champion
_NEAT_FULL_RUN = 500 * 150  # population × generations of Table 2, for progress weights


class _Stages:
    """Maps progress inside weighted stages onto one fraction for the caller."""

    def __init__(self, progress: Progress | None, weights: dict[str, float]) -> None:
        self.progress = progress
        self.weights = weights
        self.total = sum(weights.values())
        self.done = 0.0

    def report(self, stage: str, fraction: float, message: str) -> None:
        if self.progress is not None:
            share = self.weights[stage] * min(max(fraction, 0.0), 1.0)
            self.progress(min((self.done + share) / self.total, 1.0), message)

    def finish(self, stage: str, message: str) -> None:
        self.done += self.weights[stage]
        self.report(stage, 0.0, message)


def _learners(learner: str) -> tuple[str, ...]:
    if learner not in LEARNERS:
        raise ValueError(f"learner must be one of {', '.join(LEARNERS)}; got {learner!r}")
    return ("rf", "svm", "neat") if learner == "all" else (learner,)


def _regimes(regime: str) -> tuple[str, ...]:
    if regime == "all":
        return REGIMES
    if regime not in REGIMES:
        raise ValueError(f"regime must be one of {', '.join(REGIMES)} or all; got {regime!r}")
    return (regime,)


def _participants_ok(participants: NDArray[np.str_]) -> bool:
    return bool(np.all(participants != "")) and np.unique(participants).size >= 2


def train(
    data_csv: str | Path | pd.DataFrame,
    learner: str = "all",
    *,
    out_dir: str | Path,
    regime: str = "all",
    population: int = 500,
    generations: int = 150,
    seed: int = 0,
    n_jobs: int | None = None,
    train_scenarios: Sequence[str] = TRAIN_SCENARIOS,
    test_fraction: float = 0.3,
    cv_folds: int = 10,
    ig_threshold: float = DEFAULT_IG_THRESHOLD,
    variance: float = DEFAULT_VARIANCE,
    nested: bool = False,
    figures: bool = True,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Train ``learner`` (rf, svm, neat or all) on a decisions table; returns the report.

    Writes ``out_dir/<learner>/`` model directories (NEAT: ``neat/`` is the chosen
    regime's champion, ``neat-<regime>/`` each regime's when several are trained),
    ``out_dir/report.json`` and ``out_dir/figures/``.  RF and SVM are cross-validated
    with their selected hyper-parameters fixed, as in the paper (``nested=True`` repeats
    the selection inside every fold instead, ten times the cost).  One ``seed`` drives
    the split, the folds, the forests and NEAT.
    """
    chosen = _learners(learner)
    regimes = _regimes(regime) if "neat" in chosen else ()
    neat_weight = 20.0 * max(population * generations / _NEAT_FULL_RUN, 0.05)
    weights = {"load": 0.2, "report": 0.5}
    if "rf" in chosen:
        weights["rf"] = 1.0
    if "svm" in chosen:
        weights["svm"] = 30.0 if nested else 3.0
    weights |= {f"neat-{r}": neat_weight for r in regimes}
    stages = _Stages(progress, weights)
    stages.report("load", 0.0, "reading decisions")

    X_frame, y, meta = load_decisions(data_csv)
    X = X_frame.to_numpy(dtype=np.float64)
    scenarios = meta["scenario"].to_numpy(dtype=str)
    participants = meta["participant"].to_numpy(dtype=str)
    train_idx, test_idx = held_out_split(
        y, scenarios, train_scenarios=train_scenarios, test_fraction=test_fraction, seed=seed
    )
    X_train, y_train = X[train_idx], y[train_idx]
    digest = fingerprint(X_frame, y, meta)
    prep = make_preprocessing(ig_threshold=ig_threshold, variance=variance).fit(X_train, y_train)
    selected = [n for n, keep in zip(FEATURE_NAMES, prep["select"].support_, strict=True) if keep]
    sections: dict[str, Any] = {
        "info_gain": info_gain_section(prep["select"], FEATURE_NAMES),
        "pca": pca_section(prep["pca"], selected),
        "cv": {},
        "lopo": {},
        "confusion": {"cv": {}, "held_out": {}},
    }
    stages.finish("load", "preprocessing fitted")

    models: dict[str, Any] = {}
    common: dict[str, Any] = {
        "ig_threshold": ig_threshold,
        "variance": variance,
        "seed": seed,
        "n_jobs": n_jobs,
    }
    fixed: dict[str, Any] = {}
    if "rf" in chosen:
        stages.report("rf", 0.0, "random forest: OOB error by size")
        models["rf"] = make_rf_pipeline(**common).fit(X_train, y_train)
        sections["rf"] = rf_section(models["rf"]["classify"])
        best = sections["rf"]["best_n_estimators"]
        fixed["rf"] = models["rf"] if nested else make_rf_pipeline(sizes=(best,), **common)
        stages.finish("rf", f"random forest: {best} trees")
    if "svm" in chosen:
        stages.report("svm", 0.0, "SVM: grid of C × γ")
        models["svm"] = make_svm_pipeline(cv=cv_folds, **common).fit(X_train, y_train)
        svm = models["svm"]["classify"]
        sections["svm"] = svm_section(svm)
        fixed["svm"] = (
            models["svm"]
            if nested
            else make_svm_pipeline(C_grid=(svm.best_C_,), gamma_grid=(svm.best_gamma_,), **common)
        )
        stages.finish("svm", f"SVM: C=2^{np.log2(svm.best_C_):g}, γ=2^{np.log2(svm.best_gamma_):g}")
    for name, estimator in fixed.items():
        result = stratified_cv(estimator, X_train, y_train, n_splits=cv_folds, seed=seed)
        sections["cv"][name] = {**result.to_json(), "selection": "nested" if nested else "fixed"}
        sections["confusion"]["cv"][name] = confusion_json(result.confusion)
        if _participants_ok(participants[train_idx]):
            sections["lopo"][name] = leave_one_participant_out(
                estimator, X_train, y_train, participants[train_idx]
            )

    if regimes:
        neat_models = _train_neat(X_train, y_train, regimes, population, generations, seed, stages)
        pick = CHOSEN_REGIME if CHOSEN_REGIME in neat_models else regimes[0]
        models["neat"] = neat_models[pick]
        sections["neat"] = neat_section(neat_models, pick)
    else:
        neat_models = {}

    stages.report("report", 0.0, "scoring held-out decisions")
    table = scenario_table(
        models, X[test_idx], y[test_idx], scenarios[test_idx], trained_on=train_scenarios
    )
    sections["scenario_table"] = table
    sections["confusion"]["held_out"] = dict(table["confusion"])
    out = Path(out_dir)
    saved = {}
    to_save = dict(models)
    if len(neat_models) > 1:
        to_save |= {f"neat-{r}": m for r, m in neat_models.items()}
    for name, model in to_save.items():
        metrics = {
            "training_accuracy": float(np.mean(model.predict(X_train) == y_train)),
            "cv": sections["cv"].get(name),
            "held_out": {s: table["accuracy"].get(name, {}).get(s) for s in table["scenarios"]},
        }
        extra = {"trained_on": list(train_scenarios), "seed": seed}
        if name.startswith("neat"):
            extra["regime"] = model.regime
        saved[name] = str(
            save_model(
                model,
                out / name,
                learner=name.split("-")[0],
                metrics=metrics,
                dataset_fingerprint=digest,
                extra=extra,
            )
        )
    sections["models"] = saved
    report = build_report(
        dataset={
            "path": None if isinstance(data_csv, pd.DataFrame) else str(data_csv),
            "fingerprint": digest,
            "n_rows": int(len(y)),
            "n_train": int(len(train_idx)),
            "n_held_out": int(len(test_idx)),
            "class_counts": {str(c): int(np.sum(y == c)) for c in ("C", "D")},
            "scenarios": {s: int(np.sum(scenarios == s)) for s in sorted(set(scenarios))},
        },
        settings={
            "learners": list(chosen),
            "regimes": list(regimes),
            "population": population,
            "generations": generations,
            "train_scenarios": list(train_scenarios),
            "test_fraction": test_fraction,
            "cv_folds": cv_folds,
            "ig_threshold": ig_threshold,
            "variance": variance,
            "nested": nested,
            "n_jobs": n_jobs,
        },
        seeds={"seed": seed, "split": seed, "cv": seed, "rf": seed, "svm": seed, "neat": seed},
        sections=sections,
    )
    write_report(report, out, figures=figures)
    stages.finish("report", "done")
    return report


def _train_neat(
    X: NDArray[np.float64],
    y: NDArray[np.str_],
    regimes: Sequence[str],
    population: int,
    generations: int,
    seed: int,
    stages: _Stages,
) -> dict[str, Any]:
    from learners.neat_classifier import NEATClassifier  # neat-python only when needed

    fitted = {}
    for regime in regimes:
        stage = f"neat-{regime}"

        def step(done: int, total: int, best: float, stage: str = stage) -> None:
            stages.report(
                stage, done / total, f"NEAT {stage[5:]}: {done}/{total} · best {best:.3f}"
            )

        model = NEATClassifier(
            regime=cast("Regime", regime),
            population_size=population,
            generations=generations,
            seed=seed,
            progress=step,
        ).fit(X, y)
        fitted[regime] = model.set_params(progress=None)  # callbacks do not pickle
        stages.finish(stage, f"NEAT {regime}: done")
    return fitted


def score(model_dir: str | Path, data_csv: str | Path | pd.DataFrame) -> dict[str, Any]:
    """A saved model's accuracy on each scenario of a decisions table (Table 4 layout).

    Returns :func:`learners.evaluation.scenario_table` for the one model (keyed by its
    learner) plus ``model`` (its directory), ``learner``, ``n_rows`` and the fingerprint
    of the scored data.
    """
    saved = load_model(model_dir)
    X_frame, y, meta = load_decisions(data_csv)
    trained_on = saved.metadata.get("trained_on", list(TRAIN_SCENARIOS))
    name = str(saved.metadata.get("learner", "model"))
    scenarios = meta["scenario"].to_numpy(dtype=str)
    X = X_frame.to_numpy(dtype=np.float64)
    table = scenario_table({name: saved.estimator}, X, y, scenarios, trained_on=trained_on)
    table |= {
        "model": str(saved.path),
        "learner": name,
        "n_rows": int(len(y)),
        "dataset_fingerprint": fingerprint(X_frame, y, meta),
    }
    return table
