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
from learners.parallel import compute_backend, resolve_jobs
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
from learners.svm_search import Round, SearchProgress, choose_search, halving_schedule
from sim.features import FEATURE_NAMES

if TYPE_CHECKING:
    from learners.neat_config import Regime

__all__ = ["LEARNERS", "REGIMES", "Progress", "score", "train"]

Progress = Callable[[float, str], None]  # (fraction done in [0, 1], what is happening)
LEARNERS = ("rf", "svm", "neat", "all")
REGIMES = ("complexification", "simplification", "blended")
CHOSEN_REGIME = "simplification"  # the paper's §5 picks simplification's champion

# Rough single-core seconds of each stage on n training rows, so that the progress
# fraction grows about evenly with time and the jobs page's estimate of the time left
# holds across stages (measured on the 2-core development machine).
_SVM_FIT_S = (2e-3, 2.5e-8)  # one libsvm fit: a constant plus rows²
_NEAT_GENOME_S = (2.5e-4, 1.2e-7)  # one genome in one generation: a constant plus rows


def _rf_seconds(n: int, cv_folds: int) -> float:
    return (1 + cv_folds) * (0.1 + 2.5e-4 * n)


def _svm_seconds(n: int, cv_folds: int, search: str, *, cv: bool = True) -> float:
    """The grid search (and, with ``cv``, the refit and the CV of the chosen cell)."""
    kind = choose_search(search, n)
    rounds = halving_schedule(n, 132) if kind == "halving" else [Round(n, 132)]
    fit_s = [_SVM_FIT_S[0] + _SVM_FIT_S[1] * r.rows**2 for r in rounds]
    grid = sum(r.cells * cv_folds * s for r, s in zip(rounds, fit_s, strict=True))
    return grid + ((1 + cv_folds) * fit_s[-1] if cv else 0.0)


def _neat_seconds(n: int, population: int, generations: int) -> float:
    return population * generations * (_NEAT_GENOME_S[0] + _NEAT_GENOME_S[1] * n)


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
    cluster_url: str | None = None,
    svm_search: str = "auto",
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

    ``n_jobs`` threads (default ``GIVEWAY_TRAIN_JOBS``, else every core) fit the forests,
    score the SVM grid's cells, run the CV folds and evaluate NEAT's populations;
    ``cluster_url`` (default ``GIVEWAY_CLUSTER_URL``) sends the forests, cells and folds
    to a dask.distributed cluster instead (:mod:`learners.parallel`).  ``svm_search`` is
    ``auto`` (the paper's exhaustive grid up to 1,000 rows, successive halving above),
    ``exhaustive`` or ``halving`` (:mod:`learners.svm_search`).  The models and the report
    are the same for a seed whatever the parallelism.
    """
    chosen = _learners(learner)
    regimes = _regimes(regime) if "neat" in chosen else ()
    choose_search(svm_search, 0)  # a bad name fails before any work
    stages = _Stages(progress, {"load": 1.0})
    stages.report("load", 0.0, "reading decisions")

    X_frame, y, meta = load_decisions(data_csv)
    X = X_frame.to_numpy(dtype=np.float64)
    scenarios = meta["scenario"].to_numpy(dtype=str)
    participants = meta["participant"].to_numpy(dtype=str)
    train_idx, test_idx = held_out_split(
        y, scenarios, train_scenarios=train_scenarios, test_fraction=test_fraction, seed=seed
    )
    X_train, y_train = X[train_idx], y[train_idx]
    n = len(train_idx)
    weights = {"load": 1.0, "report": 1.0 + n * 1e-4}
    if "rf" in chosen:
        weights["rf"] = _rf_seconds(n, cv_folds) * (cv_folds if nested else 1)
    if "svm" in chosen:
        weights["svm"] = _svm_seconds(n, cv_folds, svm_search) * (cv_folds if nested else 1)
    weights |= {f"neat-{r}": _neat_seconds(n, population, generations) for r in regimes}
    stages = _Stages(progress, weights)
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

    lopo = participants[train_idx] if _participants_ok(participants[train_idx]) else None
    with compute_backend(n_jobs, cluster_url=cluster_url) as backend:
        fit = _Fit(X_train, y_train, lopo, stages, sections, cv_folds, nested, backend.n_jobs, seed)
        common: dict[str, Any] = {"ig_threshold": ig_threshold, "variance": variance, "seed": seed}
        models: dict[str, Any] = {}
        if "rf" in chosen:
            models["rf"] = fit.rf(common)
        if "svm" in chosen:
            models["svm"] = fit.svm(common, svm_search)
        # NEAT evaluates its populations on local threads: per generation there is too
        # little work (~0.1-1 s) to pay for shipping 500 genomes to a cluster and back.
        neat_jobs = resolve_jobs(n_jobs) if backend.kind == "dask" else backend.n_jobs
    if regimes:
        neat_models = _train_neat(
            X_train, y_train, regimes, population, generations, seed, stages, neat_jobs
        )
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
            "svm_search": svm_search,
            "backend": backend.describe(),
        },
        seeds={"seed": seed, "split": seed, "cv": seed, "rf": seed, "svm": seed, "neat": seed},
        sections=sections,
    )
    write_report(report, out, figures=figures)
    stages.finish("report", "done")
    return report


class _Fit:
    """Model selection and cross-validation of RF and SVM inside one training run."""

    def __init__(
        self,
        X: NDArray[np.float64],
        y: NDArray[np.str_],
        participants: NDArray[np.str_] | None,
        stages: _Stages,
        sections: dict[str, Any],
        cv_folds: int,
        nested: bool,
        n_jobs: int,
        seed: int,
    ) -> None:
        self.X, self.y, self.participants = X, y, participants
        self.stages, self.sections = stages, sections
        self.cv_folds, self.nested, self.n_jobs, self.seed = cv_folds, nested, n_jobs, seed

    def rf(self, common: dict[str, Any]) -> Any:
        self.stages.report("rf", 0.0, "random forest: OOB error by size")
        model = make_rf_pipeline(n_jobs=self.n_jobs, **common).fit(self.X, self.y)
        self.sections["rf"] = rf_section(model["classify"])
        best = self.sections["rf"]["best_n_estimators"]
        share = 1.0 / (1 + self.cv_folds)
        self.stages.report("rf", share, f"random forest: {best} trees; {self.cv_folds}-fold CV")
        fixed = model if self.nested else make_rf_pipeline(sizes=(best,), n_jobs=1, **common)
        self._cross_validate("rf", fixed)
        self.stages.finish("rf", f"random forest: {best} trees")
        return model

    def svm(self, common: dict[str, Any], search: str) -> Any:
        n = len(self.y)
        grid_s = _svm_seconds(n, self.cv_folds, search, cv=False)
        share = grid_s / _svm_seconds(n, self.cv_folds, search)
        if self.nested:
            share /= 1 + self.cv_folds

        def searched(step: SearchProgress) -> None:
            self.stages.report("svm", share * step.work_done, step.message())

        self.stages.report("svm", 0.0, f"SVM: grid of C × γ ({choose_search(search, n)})")
        model = make_svm_pipeline(
            cv=self.cv_folds, search=search, progress=searched, n_jobs=self.n_jobs, **common
        ).fit(self.X, self.y)
        model.set_params(classify__progress=None)  # callbacks do not pickle
        svm = model["classify"]
        self.sections["svm"] = svm_section(svm, search=True)
        cell = f"C=2^{np.log2(svm.best_C_):g}, γ=2^{np.log2(svm.best_gamma_):g}"
        self.stages.report("svm", share, f"SVM: {cell}; {self.cv_folds}-fold CV")
        fixed = (
            model
            if self.nested
            else make_svm_pipeline(
                C_grid=(svm.best_C_,), gamma_grid=(svm.best_gamma_,), n_jobs=1, **common
            )
        )
        self._cross_validate("svm", fixed)
        self.stages.finish("svm", f"SVM: {cell}")
        return model

    def _cross_validate(self, name: str, estimator: Any) -> None:
        """10-fold CV (folds in parallel unless nested) and leave-one-participant-out."""
        jobs = None if self.nested else self.n_jobs
        result = stratified_cv(
            estimator, self.X, self.y, n_splits=self.cv_folds, seed=self.seed, n_jobs=jobs
        )
        selection = "nested" if self.nested else "fixed"
        self.sections["cv"][name] = {**result.to_json(), "selection": selection}
        self.sections["confusion"]["cv"][name] = confusion_json(result.confusion)
        if self.participants is not None:
            self.sections["lopo"][name] = leave_one_participant_out(
                estimator, self.X, self.y, self.participants, n_jobs=jobs
            )


def _train_neat(
    X: NDArray[np.float64],
    y: NDArray[np.str_],
    regimes: Sequence[str],
    population: int,
    generations: int,
    seed: int,
    stages: _Stages,
    n_jobs: int = 1,
) -> dict[str, Any]:
    from learners.neat_classifier import NEATClassifier  # neat-python only when needed

    fitted = {}
    for regime in regimes:
        stage = f"neat-{regime}"

        def step(done: int, total: int, best: float, stage: str = stage) -> None:
            message = f"NEAT {stage[5:]}: generation {done}/{total} · best {best:.3f}"
            stages.report(stage, done / total, message)

        model = NEATClassifier(
            regime=cast("Regime", regime),
            population_size=population,
            generations=generations,
            seed=seed,
            progress=step,
            n_jobs=n_jobs,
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
