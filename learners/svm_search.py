"""How :class:`~learners.pipelines.GridSVMClassifier` searches its (C, γ) grid.

Two searches over the same cells, the same scoring (pooled out-of-fold accuracy of
stratified k-fold CV) and the same tie rule (smaller C, then smaller γ):

- **exhaustive** (the paper's §4.2.2): every cell, k folds, on all the rows.
- **successive halving**: round 1 scores every cell on a stratified subsample of
  ``min_rows`` rows; each later round keeps the best third of the cells (``factor`` 3)
  and scores them on more rows, growing geometrically until the last round, which scores
  the last two or three cells on all the rows with exactly the exhaustive search's folds.
  A cell's score in that last round is therefore the exhaustive grid's score of that cell.
  The subsamples are nested (each round's rows contain the previous round's) and drawn
  with the search's seed.

``auto`` (the default) runs the exhaustive search up to :data:`HALVING_ABOVE` rows — the
paper's data (303 decisions) and anything of that size get the paper's method unchanged —
and successive halving above it.  A libsvm fit costs about rows² (its kernel cache and
iterations both grow with the rows), so on 9,000 rows halving does about a fortieth of
the exhaustive search's work.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from sklearn.model_selection import StratifiedKFold

__all__ = [
    "HALVING_ABOVE",
    "HALVING_FACTOR",
    "HALVING_MIN_ROWS",
    "SEARCHES",
    "Round",
    "SearchProgress",
    "choose_search",
    "halving_schedule",
    "nested_order",
    "round_folds",
]

SEARCHES = ("auto", "exhaustive", "halving")
HALVING_ABOVE = 1000  # rows given to the grid; up to this, the paper's exhaustive search
HALVING_FACTOR = 3
HALVING_MIN_ROWS = 250  # rows of the first round (25 a fold with 10 folds)

Folds = list[tuple[NDArray[np.intp], NDArray[np.intp]]]


@dataclass(frozen=True)
class Round:
    """One round of a search: how many cells it scores on how many rows."""

    rows: int
    cells: int


@dataclass(frozen=True)
class SearchProgress:
    """Where a search is: reported after every cell (a cell is ``n_splits`` fits)."""

    search: str
    round: int  # 1-based
    rounds: int
    rows: int  # rows of this round
    cells_done: int  # in this round
    cells: int  # in this round
    folds_done: int  # fits done over all rounds
    folds: int  # fits of the whole search
    work_done: float  # share of the search's estimated cost done, 0..1

    def message(self) -> str:
        where = f"round {self.round}/{self.rounds} on {self.rows} rows, " if self.rounds > 1 else ""
        return (
            f"SVM {self.search}: {where}cells {self.cells_done}/{self.cells} · "
            f"folds {self.folds_done}/{self.folds}"
        )


SearchCallback = Callable[[SearchProgress], None]


def choose_search(search: str, n_rows: int, *, above: int = HALVING_ABOVE) -> str:
    """``exhaustive`` or ``halving`` for ``search`` on ``n_rows`` rows."""
    if search not in SEARCHES:
        raise ValueError(f"search must be one of {', '.join(SEARCHES)}; got {search!r}")
    if search == "auto":
        return "halving" if n_rows > above else "exhaustive"
    return search


def halving_schedule(
    n_rows: int,
    n_cells: int,
    *,
    factor: int = HALVING_FACTOR,
    min_rows: int = HALVING_MIN_ROWS,
) -> list[Round]:
    """The rounds of successive halving: cells divided by ``factor``, rows grown to all.

    Rounds go on while more than ``factor`` cells are left (132 cells, factor 3: 132, 44,
    15, 5, 2); rows grow geometrically from ``min_rows`` to ``n_rows`` in the last round.
    """
    if factor < 2:
        raise ValueError(f"the halving factor must be at least 2; got {factor}")
    cells = [n_cells]
    while cells[-1] > factor:
        cells.append(math.ceil(cells[-1] / factor))
    first = min(max(min_rows, 2), n_rows)
    last = len(cells) - 1
    rows = [
        n_rows if k == last else round(first * (n_rows / first) ** (k / last)) if last else n_rows
        for k in range(len(cells))
    ]
    return [Round(r, c) for r, c in zip(rows, cells, strict=True)]


def nested_order(y: NDArray[Any], seed: int | None) -> NDArray[np.intp]:
    """Row indices in an order whose every prefix is a stratified random subsample.

    Each class's rows are shuffled and spread evenly over the order, so the first m rows
    hold each class in its share of the table (to one row).
    """
    rng = np.random.default_rng(seed)
    keys = np.empty(len(y))
    for label in np.unique(y):
        rows = np.flatnonzero(y == label)
        keys[rng.permutation(rows)] = (np.arange(rows.size) + 0.5) / rows.size
    return np.argsort(keys, kind="stable").astype(np.intp)


def round_folds(
    y: NDArray[Any], rows: NDArray[np.intp], cv: int, seed: int | None
) -> tuple[int, Folds]:
    """Stratified folds over ``rows`` (indices into the table), as indices into the table."""
    labels = y[rows]
    _, counts = np.unique(labels, return_counts=True)
    n_splits = min(int(cv), int(counts.min()))
    if counts.size < 2 or n_splits < 2:
        raise ValueError("grid search needs at least 2 samples of every class for cross-validation")
    splitter = StratifiedKFold(n_splits, shuffle=True, random_state=seed)
    folds = [(rows[tr], rows[te]) for tr, te in splitter.split(np.zeros((rows.size, 1)), labels)]
    return n_splits, folds


def survivors(
    cells: Sequence[tuple[int, int]], scores: dict[tuple[int, int], float], keep: int
) -> list[tuple[int, int]]:
    """The ``keep`` best cells: highest score, then smaller C, then smaller γ."""
    ranked = sorted(cells, key=lambda cell: (-scores[cell], cell[0], cell[1]))
    return sorted(ranked[:keep])


def cost_order(
    cells: Sequence[tuple[int, int]], C_grid: NDArray[np.float64]
) -> Iterator[tuple[int, int]]:
    """Large-C cells first (the slow ones), so that parallel workers finish together."""
    by_c = np.argsort(-C_grid, kind="stable")
    rank = {int(i): r for r, i in enumerate(by_c)}
    return iter(sorted(cells, key=lambda cell: (rank[cell[0]], cell[1])))
