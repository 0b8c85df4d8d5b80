"""Same seed, same model: on one core, on two, and on a two-worker dask.distributed cluster."""

from __future__ import annotations

import random
from collections.abc import Iterator
from typing import Any

import neat
import numpy as np
import pytest
from distributed import LocalCluster, get_task_stream

from learners.dataset import load_decisions, synthetic_decisions
from learners.evaluation import stratified_cv
from learners.neat_classifier import NEATClassifier
from learners.neat_config import config_text, load_config
from learners.neat_network import evaluate_population
from learners.parallel import (
    CLUSTER_ENV,
    TRAIN_JOBS_ENV,
    available_cores,
    compute_backend,
    resolve_jobs,
)
from learners.pipelines import SVM_C_GRID, SVM_GAMMA_GRID, make_rf_pipeline, make_svm_pipeline
from learners.training import train

SCHEDULER_PORT = 18411  # issue 16's port range


@pytest.fixture(scope="module")
def decisions() -> tuple[np.ndarray, np.ndarray]:
    X, y, _ = load_decisions(synthetic_decisions(600, seed=1, flip=0.1))
    return X.to_numpy(), y


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    """A real local cluster: a scheduler and two worker processes of one thread each."""
    with LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        scheduler_port=SCHEDULER_PORT,
        dashboard_address=None,
        host="127.0.0.1",
    ) as local:
        yield local.scheduler_address


def _fit_all(X: np.ndarray, y: np.ndarray, n_jobs: int) -> dict[str, Any]:
    """RF by OOB, an SVM grid by successive halving, and a 5-fold CV of the chosen SVM."""
    rf = make_rf_pipeline(seed=7, n_jobs=n_jobs).fit(X, y)
    svm = make_svm_pipeline(
        C_grid=SVM_C_GRID[::2],
        gamma_grid=SVM_GAMMA_GRID[::2],
        cv=5,
        seed=7,
        n_jobs=n_jobs,
        search="halving",
    ).fit(X, y)
    grid = svm["classify"]
    fixed = make_svm_pipeline(C_grid=(grid.best_C_,), gamma_grid=(grid.best_gamma_,), seed=7)
    cv = stratified_cv(fixed, X, y, n_splits=5, seed=7, n_jobs=n_jobs)
    return {
        "oob": rf["classify"].oob_error_,
        "rf_proba": rf.predict_proba(X),
        "cells": grid.cv_accuracy_,
        "rows": grid.cv_rows_,
        "best": (grid.best_C_, grid.best_gamma_),
        "dual": grid.svc_.dual_coef_,
        "support": grid.svc_.support_,
        "cv": cv.predictions,
    }


def _assert_same(a: dict[str, Any], b: dict[str, Any]) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_one_core_two_cores_and_the_cluster_give_the_same_models(
    decisions: tuple[np.ndarray, np.ndarray], cluster: str
) -> None:
    X, y = decisions
    one = _fit_all(X, y, 1)
    _assert_same(one, _fit_all(X, y, 2))
    with compute_backend(cluster_url=cluster) as backend, get_task_stream() as stream:
        assert backend.kind == "dask" and backend.workers == 2 and backend.n_jobs == 2
        on_cluster = _fit_all(X, y, backend.n_jobs)
    _assert_same(one, on_cluster)
    workers = {task["worker"] for task in stream.data}
    assert len(stream.data) >= 36 and len(workers) == 2  # the cells ran on both workers


def test_a_training_run_on_the_cluster_writes_the_same_report(tmp_path: Any, cluster: str) -> None:
    frame = synthetic_decisions(240, seed=3, flip=0.05)
    common: dict[str, Any] = {"learner": "svm", "cv_folds": 3, "figures": False, "seed": 2}
    local = train(frame, out_dir=tmp_path / "local", n_jobs=1, cluster_url="", **common)
    remote = train(frame, out_dir=tmp_path / "cluster", cluster_url=cluster, **common)
    assert local["settings"]["backend"]["kind"] == "local"
    assert remote["settings"]["backend"] == {
        "kind": "dask",
        "n_jobs": 2,
        "address": cluster,
        "workers": 2,
    }
    for section in ("svm", "cv", "lopo", "scenario_table"):
        assert local[section] == remote[section], section
    assert local["svm"]["search"]["kind"] == "exhaustive"


def test_neat_evaluates_on_threads_to_the_same_champion() -> None:
    # 3,000 rows: evaluation runs on blocks of rows as well as in passes of genomes.
    X, y, _ = load_decisions(synthetic_decisions(3000, seed=4, flip=0.05))
    fits = [
        NEATClassifier(population_size=120, generations=3, seed=5, n_jobs=jobs).fit(X, y)
        for jobs in (1, 2)
    ]
    assert fits[0].history_ == fits[1].history_
    np.testing.assert_array_equal(fits[0].predict_proba(X), fits[1].predict_proba(X))


def test_the_evaluation_on_many_rows_equals_the_single_pass() -> None:
    import learners.neat_network as network

    config = load_config(
        config_text(num_inputs=13, population_size=150, regime="blended", hidden_start=3)
    )
    genomes = _mutated(config, 150)
    rng = np.random.default_rng(0)
    small, large = rng.random((network.BLOCKS_ABOVE, 13)), rng.random((5000, 13))
    single = {}
    blocks_above = network.BLOCKS_ABOVE
    try:
        network.BLOCKS_ABOVE = 10**9  # one pass per 100 genomes over all rows
        single = {
            len(X): evaluate_population(genomes, config.genome_config, X) for X in (small, large)
        }
    finally:
        network.BLOCKS_ABOVE = blocks_above
    # Up to the threshold (the paper's sizes) the same computation, bit for bit …
    np.testing.assert_array_equal(
        evaluate_population(genomes, config.genome_config, small), single[len(small)]
    )
    # … above it blocks of rows and links summed by rank: equal up to rounding, and the
    # same on one thread as on two.
    one = evaluate_population(genomes, config.genome_config, large)
    np.testing.assert_allclose(one, single[len(large)], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(
        one, evaluate_population(genomes, config.genome_config, large, n_jobs=2)
    )


def _mutated(config: Any, size: int) -> list[Any]:
    """A starting population mutated into hidden nodes, links between them, disabled links."""
    state = random.getstate()
    try:
        population = neat.Population(config, seed=11)
        genomes = list(population.population.values())
        gc = config.genome_config
        gc.node_add_prob, gc.conn_add_prob, gc.conn_delete_prob = 0.3, 0.5, 0.2
        for genome in genomes:
            for _ in range(15):
                genome.mutate(gc)
    finally:
        random.setstate(state)
    assert max(len(g.nodes) for g in genomes) > 3
    return genomes


def test_the_job_count_comes_from_the_argument_the_setting_or_the_cores(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv(TRAIN_JOBS_ENV, raising=False)
    cores = available_cores()
    assert resolve_jobs(3) == 3 and resolve_jobs(-1) == cores
    assert resolve_jobs() == cores
    assert resolve_jobs(reserve=1) == max(cores - 1, 1)
    assert resolve_jobs(reserve=cores + 5) == 1
    monkeypatch.setenv(TRAIN_JOBS_ENV, "5")
    assert resolve_jobs(reserve=1) == 5 and resolve_jobs(2) == 2
    monkeypatch.setenv(TRAIN_JOBS_ENV, "all")
    assert resolve_jobs(reserve=1) == cores
    for bad in ("0", "two"):
        monkeypatch.setenv(TRAIN_JOBS_ENV, bad)
        with pytest.raises(ValueError, match=TRAIN_JOBS_ENV):
            resolve_jobs()
    with pytest.raises(ValueError, match="n_jobs"):
        resolve_jobs(0)


def test_without_a_cluster_the_work_stays_here(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(CLUSTER_ENV, raising=False)
    with compute_backend(2) as backend:
        assert backend == type(backend)("local", 2)


def test_an_unreachable_scheduler_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(CLUSTER_ENV, "tcp://127.0.0.1:18419")  # nothing listens there
    monkeypatch.setattr("learners.parallel.CONNECT_TIMEOUT_S", 1.0)
    message = "cannot reach the dask scheduler at tcp://127.0.0.1:18419"
    with pytest.raises(OSError, match=message), compute_backend():
        pass
