"""Benchmarks of the learners, ratios measured against baselines in the same run.

    python bench/learners.py [--quick] [--sizes 300,1000,3000,10000] [--jobs 2]

(a) Vectorised genome evaluation (``learners.neat_network.evaluate_population``) against
    neat-python's ``FeedForwardNetwork.create`` + per-row ``activate``, on a population of
    500 x 300 rows x 13 features, for three kinds of population; prints both times, the
    ratio and the largest output difference.
(b) A scaling table of the paper's configuration on synthetic decisions of 300, 1,000,
    3,000 and 10,000 rows (``--sizes``): random forests of 10, 15, ..., 40 trees chosen by
    OOB error, the SVM's 12 x 11 grid search (the search ``auto`` picks: the paper's
    exhaustive 10-fold grid up to 1,000 rows, successive halving above), the 10-fold CV
    of both chosen models, and NEAT 500 x 150 (simplification); seconds per learner, the
    growth exponent between sizes, the targets (RF sizes + SVM search + NEAT on 10,000
    rows in under 5 minutes; SVM time from 1,000 to 4,000 rows at most 4x, ``--svm-pair``).
(c) NEAT's evaluation of 500 mutated genomes on 10,000 rows: one pass per 100 genomes on
    one thread (the evaluation as it was) against row blocks on ``--jobs`` threads.

``--quick`` is a smoke run: 300 and 1,200 rows, NEAT 60 x 5, (a) and (c) on 100 genomes.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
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

FULL_CONFIGURATION_TARGET_S = 300.0  # issue 16: 10,000 rows in under 5 minutes
N_FEATURES = 13


def _timed(work: Callable[[], Any]) -> tuple[Any, float]:
    """The result and the wall seconds of ``work()``."""
    start = time.perf_counter()
    result = work()
    return result, time.perf_counter() - start


def _both_timed(work: Callable[[], Any]) -> tuple[Any, float, float]:
    """The result, the wall seconds and the CPU seconds (all threads) of ``work()``."""
    wall, cpu = time.perf_counter(), time.process_time()
    result = work()
    return result, time.perf_counter() - wall, time.process_time() - cpu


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


def _rf(X: np.ndarray, y: np.ndarray, seed: int, n_jobs: int) -> dict[str, Any]:
    from learners.evaluation import stratified_cv
    from learners.pipelines import make_rf_pipeline

    rf, rf_s, rf_cpu = _both_timed(lambda: make_rf_pipeline(seed=seed, n_jobs=n_jobs).fit(X, y))
    best_size = rf["classify"].best_n_estimators_
    fixed = make_rf_pipeline(sizes=(best_size,), seed=seed, n_jobs=1)
    cv, cv_s = _timed(lambda: stratified_cv(fixed, X, y, seed=seed, n_jobs=n_jobs))
    return {
        "rf_s": rf_s,
        "rf_cpu": rf_cpu,
        "rf_cv_s": cv_s,
        "rf_cv_accuracy": cv.accuracy,
        "rf_trees": best_size,
    }


def _svm(X: np.ndarray, y: np.ndarray, seed: int, n_jobs: int, search: str) -> dict[str, Any]:
    from learners.evaluation import stratified_cv
    from learners.pipelines import make_svm_pipeline

    svm, svm_s, svm_cpu = _both_timed(
        lambda: make_svm_pipeline(seed=seed, n_jobs=n_jobs, search=search).fit(X, y)
    )
    grid = svm["classify"]
    fixed = make_svm_pipeline(
        C_grid=(grid.best_C_,), gamma_grid=(grid.best_gamma_,), seed=seed, n_jobs=1
    )
    cv, cv_s = _timed(lambda: stratified_cv(fixed, X, y, seed=seed, n_jobs=n_jobs))
    best = grid.search_["best"]
    return {
        "svm_s": svm_s,
        "svm_cpu": svm_cpu,
        "svm_cv_s": cv_s,
        "svm_cv_accuracy": cv.accuracy,
        "search": grid.search_["kind"],
        "cell": f"2^{best['log2_C']:g}, 2^{best['log2_gamma']:g} ({best['cv_accuracy']:.3f})",
        "full_fits": grid.search_["full_fits"],
        "capped": int(grid.capped_.sum()),
    }


def _neat(
    X: np.ndarray, y: np.ndarray, seed: int, population: int, generations: int, n_jobs: int
) -> dict[str, Any]:
    model = NEATClassifier(
        regime="simplification",
        population_size=population,
        generations=generations,
        seed=seed,
        n_jobs=n_jobs,
    )
    with _neat_phase_timer() as phases:
        _, neat_s, neat_cpu = _both_timed(lambda: model.fit(X, y))
    return {
        "neat_s": neat_s,
        "neat_cpu": neat_cpu,
        "neat_phases": dict(phases),
        "neat_accuracy": float(np.mean(model.predict(X) == y)),
    }


def scaling_row(
    n_rows: int,
    *,
    seed: int,
    population: int,
    generations: int,
    n_jobs: int,
    search: str,
    learners: tuple[str, ...] = ("rf", "svm", "neat"),
) -> dict[str, Any]:
    """Seconds of each learner of the paper's configuration on ``n_rows`` synthetic rows."""
    X, y = _decisions(n_rows, seed)
    row: dict[str, Any] = {"rows": n_rows}
    if "rf" in learners:
        row |= _rf(X, y, seed, n_jobs)
    if "svm" in learners:
        row |= _svm(X, y, seed, n_jobs, search)
    if "neat" in learners:
        row |= _neat(X, y, seed, population, generations, n_jobs)
    if {"rf", "svm", "neat"} <= set(learners):
        row["total_s"] = row["rf_s"] + row["svm_s"] + row["neat_s"]
        row["total_cpu"] = row["rf_cpu"] + row["svm_cpu"] + row["neat_cpu"]
        row["total_cv_s"] = row["total_s"] + row["rf_cv_s"] + row["svm_cv_s"]
    print(f"  … {n_rows} rows done", flush=True)
    return row


def _exponent(a: dict[str, Any], b: dict[str, Any], key: str) -> str:
    if key not in a or key not in b:
        return ""
    return f"n^{math.log(b[key] / a[key]) / math.log(b['rows'] / a['rows']):.2f}"


def print_scaling(
    rows: list[dict[str, Any]], svm_pair: tuple[dict[str, Any], dict[str, Any]], label: str
) -> None:
    print(f"(b) scaling: the paper's configuration on synthetic decisions (wall seconds; {label})")
    head = (
        f"  {'rows':>6} {'RF sizes':>9} {'RF CV':>7} {'SVM search':>11} {'SVM CV':>7} "
        f"{'NEAT':>7} {'total':>7} {'+CVs':>7}  search · cell (CV acc) · full fits · capped"
    )
    print(head)
    for r in rows:
        print(
            f"  {r['rows']:>6} {r['rf_s']:8.1f}s {r['rf_cv_s']:6.1f}s {r['svm_s']:10.1f}s "
            f"{r['svm_cv_s']:6.1f}s {r['neat_s']:6.1f}s {r['total_s']:6.1f}s "
            f"{r['total_cv_s']:6.1f}s  {r['search']} · {r['cell']} · {r['full_fits']} · "
            f"{r['capped']}"
        )
    print("  CPU seconds (all threads; ÷ 2 cores ≈ the wall time on an idle machine)")
    for r in rows:
        print(
            f"  {r['rows']:>6} {r['rf_cpu']:8.1f}s {'':>7} {r['svm_cpu']:10.1f}s {'':>7} "
            f"{r['neat_cpu']:6.1f}s {r['total_cpu']:6.1f}s"
        )
    print("  growth exponent between sizes (wall time ∝ rows^k; CPU in brackets)")
    for a, b in zip(rows, rows[1:], strict=False):
        cells = [
            f"{name} {_exponent(a, b, f'{key}_s')} ({_exponent(a, b, f'{key}_cpu')})"
            for name, key in (("RF", "rf"), ("SVM", "svm"), ("NEAT", "neat"), ("total", "total"))
        ]
        print(f"  {a['rows']:>6} → {b['rows']:<6} " + " · ".join(cells))
    last = rows[-1]
    print(
        f"  target: RF sizes + SVM search + NEAT on {last['rows']} rows < "
        f"{FULL_CONFIGURATION_TARGET_S:.0f} s: {last['total_s']:.1f} s = "
        f"{last['total_s'] / FULL_CONFIGURATION_TARGET_S:.2f} × the target "
        f"({last['total_cv_s']:.1f} s with both 10-fold CVs)"
    )
    small, large = svm_pair
    ratio = large["svm_s"] / small["svm_s"]
    print(
        f"  target: SVM {small['rows']} → {large['rows']} rows at most "
        f"{large['rows'] / small['rows']:.0f}×: {small['svm_s']:.1f} s ({small['search']}) → "
        f"{large['svm_s']:.1f} s ({large['search']}) = {ratio:.2f}× "
        f"(CPU {small['svm_cpu']:.1f} s → {large['svm_cpu']:.1f} s = "
        f"{large['svm_cpu'] / small['svm_cpu']:.2f}×)"
    )
    for r in rows:
        phases = ", ".join(f"{k} {v:.1f} s" for k, v in r["neat_phases"].items())
        print(f"  NEAT on {r['rows']} rows: {phases}; training accuracy {r['neat_accuracy']:.3f}")


# --- (c) NEAT evaluation on many rows, against the unblocked single-thread pass ---------


def blocked_evaluation(population: int, n_rows: int, n_jobs: int, seed: int = 0) -> dict[str, Any]:
    """Seconds for one population's outputs: one thread, one pass per 100 genomes (the
    evaluation before issue 16) against the default on many rows (row blocks, links summed
    by rank, ``n_jobs`` threads)."""
    import learners.neat_network as network

    X = np.random.default_rng(seed).random((n_rows, N_FEATURES))
    genomes, config = _population("mutated", population, seed)
    blocks_above = network.BLOCKS_ABOVE
    with threadpool_limits(limits=1, user_api="blas"):
        try:
            network.BLOCKS_ABOVE = 10**12
            base, base_s = min(
                (
                    _timed(lambda: evaluate_population(genomes, config.genome_config, X))
                    for _ in range(3)
                ),
                key=lambda pair: pair[1],
            )
        finally:
            network.BLOCKS_ABOVE = blocks_above
        got, new_s = min(
            (
                _timed(lambda: evaluate_population(genomes, config.genome_config, X, n_jobs=n_jobs))
                for _ in range(3)
            ),
            key=lambda pair: pair[1],
        )
    return {
        "base_s": base_s,
        "new_s": new_s,
        "max_diff": float(np.abs(base - got).max()),
        "rows": n_rows,
        "population": population,
        "n_jobs": n_jobs,
    }


def print_blocked(r: dict[str, Any]) -> None:
    print(
        f"(c) NEAT evaluation, {r['population']} mutated genomes × {r['rows']} rows (wall, best "
        f"of 3): one pass per 100 genomes on one thread {r['base_s'] * 1000:.0f} ms; in blocks "
        f"of 256 rows, links by rank, on {r['n_jobs']} threads {r['new_s'] * 1000:.0f} ms = "
        f"{r['base_s'] / r['new_s']:.2f}× faster; largest output difference {r['max_diff']:.1e}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help="a smoke run: small sizes, NEAT 60 x 5"
    )
    parser.add_argument("--sizes", default="300,1000,3000,10000", help="rows of the table")
    parser.add_argument("--svm-pair", default="1000,4000", help="the SVM growth target's sizes")
    parser.add_argument("--population", type=int, default=None)
    parser.add_argument("--generations", type=int, default=None)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--search", default="auto", choices=("auto", "exhaustive", "halving"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--skip-evaluation", action="store_true", help="leave out (a) and (c)")
    args = parser.parse_args()
    population = args.population or (60 if args.quick else 500)
    generations = args.generations or (5 if args.quick else 150)
    sizes = [int(s) for s in args.sizes.split(",")]
    pair = [int(s) for s in args.svm_pair.split(",")]
    if args.quick:
        sizes, pair = [300, 1200], [300, 1200]
    print(
        f"load average before: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} "
        f"{os.getloadavg()[2]:.2f} on {os.cpu_count()} cores; --jobs {args.jobs}"
    )
    if not args.skip_evaluation:
        results = vectorised_evaluation(100 if args.quick else 500, 300, args.seed)
        print_vectorised(results, 100 if args.quick else 500, 300)
        print()
    common = {
        "seed": args.seed,
        "population": population,
        "generations": generations,
        "n_jobs": args.jobs,
        "search": args.search,
    }
    rows = [scaling_row(n, **common) for n in sizes]
    by_rows = {r["rows"]: r for r in rows}
    svm_rows = [by_rows.get(n) or scaling_row(n, **common, learners=("svm",)) for n in pair]
    label = f"NEAT simplification {population} × {generations}, --jobs {args.jobs}"
    print_scaling(rows, (svm_rows[0], svm_rows[1]), label)
    if not args.skip_evaluation:
        print()
        print_blocked(blocked_evaluation(100 if args.quick else 500, 10_000, args.jobs, args.seed))
    print(
        f"load average after: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} "
        f"{os.getloadavg()[2]:.2f}"
    )


if __name__ == "__main__":
    main()
