"""Benchmarks of the learners, ratios measured against baselines in the same run.

    python bench/learners.py [--quick] [--rows 300] [--population 500] [--generations 150]

(a) Vectorised genome evaluation (``learners.neat_network.evaluate_population``) against
    neat-python's ``FeedForwardNetwork.create`` + per-row ``activate``, on a population of
    500 x 300 rows x 13 features, for three kinds of population; prints both times, the
    ratio and the largest output difference.
(b) The paper's full configuration on a 300-row synthetic decisions table: random forests
    of 10, 15, ..., 40 trees chosen by OOB error, the 12 x 11 SVM grid with stratified
    10-fold CV per cell, the 10-fold CV confusion matrices of both, and NEAT 500 x 150 for
    one regime, with NEAT's time split into evaluation, reproduction and speciation.
    The RF/SVM rows need ``learners.pipelines``; without it they print "skipped".

``--quick`` shrinks (a) to 100 genomes and NEAT to 100 x 20 for a smoke run.
"""

from __future__ import annotations

import argparse
import contextlib
import random
import sys
import time
from collections.abc import Callable, Iterator
from functools import partial
from pathlib import Path
from typing import Any

# This file is named like the package it measures: keep bench/ off the import path.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent.resolve()]

import neat  # noqa: E402
import numpy as np  # noqa: E402
from threadpoolctl import threadpool_limits  # noqa: E402

import learners.neat_classifier as neat_classifier  # noqa: E402
from learners.neat_classifier import NEATClassifier  # noqa: E402
from learners.neat_config import config_text, load_config  # noqa: E402
from learners.neat_network import evaluate_population  # noqa: E402
from learners.neat_species import VectorisedSpeciesSet  # noqa: E402

FULL_CONFIGURATION_TARGET_S = 120.0
N_FEATURES = 13


def _timed(work: Callable[[], Any]) -> tuple[Any, float]:
    """The result and the wall seconds of ``work()``."""
    start = time.perf_counter()
    result = work()
    return result, time.perf_counter() - start


def _cpu_timed(work: Callable[[], Any]) -> tuple[Any, float]:
    """The result and the CPU seconds of ``work()`` (steadier than wall time on a shared box)."""
    start = time.process_time()
    result = work()
    return result, time.process_time() - start


# --- (a) vectorised evaluation ---------------------------------------------------------


def _population(kind: str, size: int, seed: int) -> tuple[list[Any], Any]:
    """Genomes of a starting population, or mutated ones with hidden nodes and disabled links."""
    regime = {"mutated": "blended"}.get(kind, kind)
    text = config_text(
        num_inputs=N_FEATURES,
        population_size=size,
        regime=regime,  # type: ignore[arg-type]
        hidden_start=5,
    )
    config = load_config(text)
    state = random.getstate()
    try:
        population = neat.Population(config, seed=seed)
        genomes = list(population.population.values())
        if kind == "mutated":
            gc = config.genome_config
            gc.node_add_prob, gc.conn_add_prob, gc.conn_delete_prob = 0.3, 0.5, 0.2
            gc.enabled_mutate_rate = 0.05
            for genome in genomes:
                for _ in range(20):
                    genome.mutate(gc)
    finally:
        random.setstate(state)
    return genomes, config


def _per_row(genomes: list[Any], config: Any, X: np.ndarray) -> np.ndarray:
    out = np.empty((len(genomes), X.shape[0]))
    rows = X.tolist()
    for i, genome in enumerate(genomes):
        net = neat.nn.FeedForwardNetwork.create(genome, config)
        out[i] = [net.activate(row)[0] for row in rows]
    return out


def vectorised_evaluation(population: int, n_rows: int, seed: int = 0) -> list[dict[str, Any]]:
    X = np.random.default_rng(seed).random((n_rows, N_FEATURES))
    results = []
    for kind in ("complexification", "simplification", "mutated"):
        genomes, config = _population(kind, population, seed)
        reference, per_row_s = _cpu_timed(partial(_per_row, genomes, config, X))
        vectorised = partial(evaluate_population, genomes, config.genome_config, X)
        with threadpool_limits(limits=1, user_api="blas"):  # as NEATClassifier.fit does
            timings = [_cpu_timed(vectorised) for _ in range(3)]
        got, vectorised_s = min(timings, key=lambda pair: pair[1])
        results.append(
            {
                "population": kind,
                "mean_connections": float(np.mean([len(g.connections) for g in genomes])),
                "per_row_s": per_row_s,
                "vectorised_s": vectorised_s,
                "ratio": per_row_s / vectorised_s,
                "max_abs_diff": float(np.abs(got - reference).max()),
            }
        )
    return results


def print_vectorised(results: list[dict[str, Any]], population: int, n_rows: int) -> None:
    print(
        f"(a) genome evaluation, {population} genomes x {n_rows} rows x {N_FEATURES} features "
        "(CPU seconds; vectorised: best of 3)"
    )
    header = f"{'population':<17} {'conns':>6} {'per-row':>9} {'vectorised':>11} {'ratio':>7}"
    print(f"  {header}  max |diff|")
    for r in results:
        print(
            f"  {r['population']:<17} {r['mean_connections']:6.1f} {r['per_row_s']:8.3f}s "
            f"{r['vectorised_s'] * 1000:9.1f}ms {r['ratio']:6.1f}x  {r['max_abs_diff']:.1e}"
        )


# --- (b) the paper's full configuration ------------------------------------------------


@contextlib.contextmanager
def _neat_phase_timer() -> Iterator[dict[str, float]]:
    """Accumulate seconds spent in NEAT's evaluation, reproduction and speciation."""
    spent = {"evaluate": 0.0, "reproduce": 0.0, "speciate": 0.0}
    patches = [
        (neat_classifier, "evaluate_population", "evaluate"),
        (neat.DefaultReproduction, "reproduce", "reproduce"),
        (VectorisedSpeciesSet, "speciate", "speciate"),
    ]
    originals = [(owner, name, getattr(owner, name)) for owner, name, _ in patches]

    def timed(function: Callable[..., Any], phase: str) -> Callable[..., Any]:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                spent[phase] += time.perf_counter() - start

        return wrapper

    for (owner, name, phase), (_, _, original) in zip(patches, originals, strict=True):
        setattr(owner, name, timed(original, phase))
    try:
        yield spent
    finally:
        for owner, name, original in originals:
            setattr(owner, name, original)


def _decisions(n_rows: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """13 features whose label depends only on td and ODC (learners.dataset's table if any)."""
    try:
        from learners.dataset import load_decisions, synthetic_decisions
    except ImportError:
        rng = np.random.default_rng(seed)
        X = rng.uniform(0.0, 12.0, size=(n_rows, N_FEATURES))
        X[:, 12] = rng.uniform(0.0, 10.0, n_rows)  # td; ODC is column 6
        return X, np.where((X[:, 12] >= 6.0) | (X[:, 6] <= 4.0), "D", "C")
    frame, y, _ = load_decisions(synthetic_decisions(n_rows, seed=seed, flip=0.05))
    return frame.to_numpy(), y


def _rf_svm(X: np.ndarray, y: np.ndarray, seed: int, n_jobs: int) -> dict[str, float] | None:
    try:
        from learners.evaluation import stratified_cv
        from learners.pipelines import make_rf_pipeline, make_svm_pipeline
    except ImportError:
        return None
    rf, rf_s = _timed(lambda: make_rf_pipeline(seed=seed, n_jobs=n_jobs).fit(X, y))
    best_size = rf["classify"].best_n_estimators_
    rf_cv, rf_cv_s = _timed(
        lambda: stratified_cv(make_rf_pipeline(sizes=(best_size,), seed=seed), X, y, seed=seed)
    )
    svm, svm_s = _timed(lambda: make_svm_pipeline(seed=seed, n_jobs=n_jobs).fit(X, y))
    grid = svm["classify"]
    fixed = make_svm_pipeline(C_grid=(grid.best_C_,), gamma_grid=(grid.best_gamma_,), seed=seed)
    svm_cv, svm_cv_s = _timed(lambda: stratified_cv(fixed, X, y, seed=seed))
    return {
        "rf_selection_s": rf_s,
        "rf_cv_s": rf_cv_s,
        "svm_grid_s": svm_s,
        "svm_cv_s": svm_cv_s,
        "rf_cv_accuracy": rf_cv.accuracy,
        "svm_cv_accuracy": svm_cv.accuracy,
    }


def full_configuration(
    n_rows: int = 300,
    *,
    seed: int = 0,
    population: int = 500,
    generations: int = 150,
    regime: str = "simplification",
    n_jobs: int = 2,
) -> dict[str, Any]:
    """Seconds for each stage of the paper's configuration on synthetic decisions."""
    X, y = _decisions(n_rows, seed)
    timings: dict[str, Any] = {"rf_svm": _rf_svm(X, y, seed, n_jobs)}
    model = NEATClassifier(
        regime=regime,  # type: ignore[arg-type]
        population_size=population,
        generations=generations,
        seed=seed,
    )
    with _neat_phase_timer() as phases:
        cpu_start = time.process_time()
        _, neat_s = _timed(lambda: model.fit(X, y))
        neat_cpu_s = time.process_time() - cpu_start
    timings.update(
        neat_s=neat_s,
        neat_cpu_s=neat_cpu_s,
        neat_phases=dict(phases),
        neat_training_accuracy=float(np.mean(model.predict(X) == y)),
        neat_species=model.history_[-1]["n_species"],
        neat_genome_size=model.history_[-1]["mean_genome_size"],
        neat_label=f"NEAT {regime} {population} x {generations}",
    )
    return timings


def print_full_configuration(t: dict[str, Any], n_rows: int) -> None:
    print(f"(b) the paper's full configuration on {n_rows} rows (wall seconds)")
    total = t["neat_s"]
    rf_svm = t["rf_svm"]
    if rf_svm is None:
        print("  RF + SVM        skipped: learners.pipelines not available")
    else:
        for key in ("rf_selection_s", "rf_cv_s", "svm_grid_s", "svm_cv_s"):
            print(f"  {key[:-2]:<15} {rf_svm[key]:8.2f} s")
            total += rf_svm[key]
    phases = ", ".join(f"{k} {v:.1f} s" for k, v in t["neat_phases"].items())
    detail = f"{t['neat_label']}: {phases}; CPU {t['neat_cpu_s']:.1f} s"
    print(f"  {'neat':<15} {t['neat_s']:8.2f} s   {detail}")
    ratio = total / FULL_CONFIGURATION_TARGET_S
    print(f"  {'total':<15} {total:8.2f} s   = {ratio:.2f} x the 120 s target")
    accuracies = f"NEAT training {t['neat_training_accuracy']:.3f}"
    if rf_svm is not None:
        accuracies = (
            f"RF CV {rf_svm['rf_cv_accuracy']:.3f} · SVM CV {rf_svm['svm_cv_accuracy']:.3f} · "
            + accuracies
        )
    print(f"  accuracy: {accuracies}")
    print(
        f"  NEAT at the end: {t['neat_species']} species, "
        f"mean genome size {t['neat_genome_size']:.1f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smoke run: smaller (a) and NEAT")
    parser.add_argument("--rows", type=int, default=300)
    parser.add_argument("--population", type=int, default=None)
    parser.add_argument("--generations", type=int, default=None)
    parser.add_argument("--regime", default="simplification")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    population = args.population or (100 if args.quick else 500)
    generations = args.generations or (20 if args.quick else 150)

    results = vectorised_evaluation(population, args.rows, args.seed)
    print_vectorised(results, population, args.rows)
    print()
    timings = full_configuration(
        args.rows,
        seed=args.seed,
        population=population,
        generations=generations,
        regime=args.regime,
        n_jobs=args.jobs,
    )
    print_full_configuration(timings, args.rows)


if __name__ == "__main__":
    main()
