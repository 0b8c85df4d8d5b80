"""The SVM grid's searches: the schedule, the subsamples, halving against the exhaustive grid."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from learners.dataset import load_decisions, synthetic_decisions
from learners.pipelines import (
    SVM_C_GRID,
    SVM_GAMMA_GRID,
    GridSVMClassifier,
    auto_cache_mb,
    make_preprocessing,
)
from learners.reproduce import ReproduceConfig
from learners.svm_search import (
    HALVING_ABOVE,
    SearchProgress,
    choose_search,
    halving_schedule,
    nested_order,
)

# Every other value of the paper's axes: 6 × 6 cells over the same range.
C_GRID = SVM_C_GRID[::2]
GAMMA_GRID = SVM_GAMMA_GRID[::2]


@pytest.fixture(scope="module")
def noisy() -> tuple[np.ndarray, np.ndarray]:
    X, y, _ = load_decisions(synthetic_decisions(900, seed=5, flip=0.1))
    return make_preprocessing().fit_transform(X.to_numpy(), y), y


def test_auto_keeps_the_papers_grid_up_to_the_threshold() -> None:
    assert choose_search("auto", 303) == "exhaustive"
    assert choose_search("auto", HALVING_ABOVE) == "exhaustive"
    assert choose_search("auto", HALVING_ABOVE + 1) == "halving"
    assert choose_search("exhaustive", 50_000) == "exhaustive"
    with pytest.raises(ValueError, match="search must be one of"):
        choose_search("random", 10)


def test_the_full_protocol_trains_on_the_exhaustive_grid() -> None:
    config = ReproduceConfig.paper()
    assert config.train_decisions == 303 <= HALVING_ABOVE
    grid = GridSVMClassifier()  # what reproduce builds: the defaults
    assert grid.search == "auto" and grid.halving_above == HALVING_ABOVE


def test_halving_divides_the_cells_by_three_and_ends_on_all_rows() -> None:
    rounds = halving_schedule(9000, 132)
    assert [r.cells for r in rounds] == [132, 44, 15, 5, 2]
    rows = [r.rows for r in rounds]
    assert rows[0] == 250 and rows[-1] == 9000 and rows == sorted(rows)
    ratios = np.diff(np.log(rows))
    np.testing.assert_allclose(ratios, ratios[0], rtol=0.01)  # geometric growth (rounded)
    # Work (cells × rows²) is a small share of the exhaustive grid's.
    work = sum(r.cells * r.rows**2 for r in rounds) / (132 * 9000**2)
    assert work < 0.03
    assert [r.rows for r in halving_schedule(100, 9)] == [100, 100]  # fewer rows than min


def test_subsamples_are_nested_and_stratified() -> None:
    y = np.array(["C"] * 700 + ["D"] * 300)
    order = nested_order(y, seed=3)
    assert sorted(order.tolist()) == list(range(1000))
    for m in (10, 100, 333, 1000):
        share = np.mean(y[order[:m]] == "D")
        assert abs(share - 0.3) <= 1 / m + 1e-12
    np.testing.assert_array_equal(order, nested_order(y, seed=3))
    assert not np.array_equal(order, nested_order(y, seed=4))


def test_halving_reaches_the_exhaustive_grids_cell_within_cv_noise(
    noisy: tuple[np.ndarray, np.ndarray],
) -> None:
    Z, y = noisy
    common: dict[str, Any] = {
        "C_grid": C_GRID,
        "gamma_grid": GAMMA_GRID,
        "cv": 5,
        "random_state": 2,
    }
    full = GridSVMClassifier(search="exhaustive", **common).fit(Z, y)
    halving = GridSVMClassifier(search="halving", halving_min_rows=100, **common).fit(Z, y)
    assert halving.search_["kind"] == "halving" and full.search_["kind"] == "exhaustive"
    assert [r["cells"] for r in halving.search_["rounds"]] == [36, 12, 4, 2]
    cell = (
        int(np.flatnonzero(full.C_grid_ == halving.best_C_)[0]),
        int(np.flatnonzero(full.gamma_grid_ == halving.best_gamma_)[0]),
    )
    # The last round used all rows and the exhaustive grid's folds: the same score.
    assert halving.cv_rows_[cell] == len(y)
    assert halving.cv_accuracy_[cell] == full.cv_accuracy_[cell]
    best = float(np.max(full.cv_accuracy_))
    noise = math.sqrt(best * (1 - best) / len(y))  # standard error of a CV accuracy
    assert full.cv_accuracy_[cell] >= best - 2 * noise, (full.cv_accuracy_, cell)
    # More fits in all (54 cells × 5 folds against 36 × 5), but only 10 on all the rows.
    assert halving.search_["full_fits"] == 2 * 5 == full.search_["full_fits"] / 18
    assert halving.search_["work_vs_exhaustive"] < 0.15
    assert halving.search_["best"]["cv_accuracy"] == full.cv_accuracy_[cell]


def test_progress_counts_cells_and_folds_of_every_round(
    noisy: tuple[np.ndarray, np.ndarray],
) -> None:
    Z, y = noisy
    seen: list[SearchProgress] = []
    grid = GridSVMClassifier(
        C_grid=C_GRID,
        gamma_grid=GAMMA_GRID,
        cv=4,
        search="halving",
        halving_min_rows=120,
        progress=seen.append,
    ).fit(Z, y)
    rounds = grid.search_["rounds"]
    assert len(seen) == sum(r["cells"] for r in rounds)  # one report per cell
    assert [s.folds_done for s in seen] == list(range(4, 4 * len(seen) + 1, 4))
    assert seen[-1].folds == seen[-1].folds_done == grid.search_["fits"]
    for number, r in enumerate(rounds, start=1):
        mine = [s for s in seen if s.round == number]
        assert [s.cells_done for s in mine] == list(range(1, r["cells"] + 1))
        assert {s.rows for s in mine} == {r["rows"]} and {s.cells for s in mine} == {r["cells"]}
    work = [s.work_done for s in seen]
    assert work == sorted(work) and work[-1] == pytest.approx(1.0)
    assert (
        seen[0].message()
        == f"SVM halving: round 1/4 on 120 rows, cells 1/36 · folds 4/{seen[0].folds}"
    )


def test_exhaustive_progress_is_one_round(noisy: tuple[np.ndarray, np.ndarray]) -> None:
    Z, y = noisy
    seen: list[SearchProgress] = []
    GridSVMClassifier(
        C_grid=(1.0, 8.0), gamma_grid=(0.5, 2.0, 8.0), cv=3, progress=seen.append
    ).fit(Z[:300], y[:300])
    assert [s.cells_done for s in seen] == [1, 2, 3, 4, 5, 6]
    assert seen[-1].message() == "SVM exhaustive: cells 6/6 · folds 18/18"


def test_the_kernel_cache_grows_with_the_rows_within_bounds() -> None:
    assert auto_cache_mb(300) == 200.0  # libsvm's usual size for the paper's data
    assert auto_cache_mb(9000) == pytest.approx(4 * 9000**2 / 2**20 + 8, abs=1)
    assert auto_cache_mb(50_000) == 1024.0
