"""Figures of a training report, drawn from ``report.json``'s sections alone.

Each ``*_figure`` function takes a report section and returns a matplotlib ``Figure``
(no pyplot, so no global figure state); :func:`write_figures` saves every figure the
report has data for as SVG and PNG with the Agg renderer.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = [
    "confusion_figure",
    "info_gain_figure",
    "neat_complexity_figure",
    "neat_fitness_figure",
    "pca_scree_figure",
    "rf_oob_figure",
    "svm_grid_figure",
    "write_figures",
]

FORMATS = ("svg", "png")
_SVG_STABLE: Any = {"svg.hashsalt": "giveway", "svg.fonttype": "none"}  # same bytes for same data


def _figure(width: float = 6.4, height: float = 4.0) -> Figure:
    figure = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def info_gain_figure(section: Mapping[str, Any]) -> Figure:
    """Horizontal bars of each feature's information gain; dropped features in grey."""
    rows = list(reversed(section["features"]))  # highest gain on top
    figure = _figure(6.4, 0.3 * len(rows) + 1.2)
    ax = figure.add_subplot()
    colours = ["tab:blue" if r["selected"] else "tab:gray" for r in rows]
    ax.barh([r["feature"] for r in rows], [r["info_gain"] for r in rows], color=colours)
    ax.axvline(
        section["threshold"], color="tab:red", linestyle="--", linewidth=1, label="threshold"
    )
    ax.set_xlabel("information gain (bits)")
    ax.set_title("Information gain of each feature (MDL-discretised)")
    ax.legend(loc="lower right")
    return figure


def pca_scree_figure(section: Mapping[str, Any]) -> Figure:
    """Explained variance ratio per component, its cumulative sum and the threshold."""
    ratios = np.asarray(section["explained_variance_ratio"], dtype=float)
    index = np.arange(1, ratios.size + 1)
    kept = int(section["n_components"])
    figure = _figure()
    ax = figure.add_subplot()
    colours = ["tab:blue" if i <= kept else "tab:gray" for i in index]
    ax.bar(index, ratios, color=colours, label="component")
    ax.plot(index, np.cumsum(ratios), marker="o", color="tab:orange", label="cumulative")
    ax.axhline(section["variance_threshold"], color="tab:red", linestyle="--", linewidth=1)
    ax.set_xticks(index)
    ax.set_xlabel("principal component")
    ax.set_ylabel("explained variance ratio")
    ax.set_ylim(0, 1.05)
    ax.set_title(f"PCA on the correlation matrix: {kept} component(s) kept")
    ax.legend(loc="center right")
    return figure


def rf_oob_figure(section: Mapping[str, Any]) -> Figure:
    """Out-of-bag error against forest size, the chosen size marked."""
    sizes = [row["n_estimators"] for row in section["oob_error"]]
    errors = [row["oob_error"] for row in section["oob_error"]]
    figure = _figure()
    ax = figure.add_subplot()
    ax.plot(sizes, errors, marker="o")
    best = section["best_n_estimators"]
    ax.plot([best], [errors[sizes.index(best)]], marker="*", markersize=14, color="tab:red")
    ax.set_xticks(sizes)
    ax.set_xlabel("trees in the forest")
    ax.set_ylabel("out-of-bag error")
    ax.set_title(f"Random forest: OOB error by size (best {best} trees)")
    return figure


def svm_grid_figure(section: Mapping[str, Any]) -> Figure:
    """Heat map of CV accuracy over log2 C × log2 γ; ★ the chosen cell, × capped cells."""
    accuracy = np.asarray(section["cv_accuracy"], dtype=float)
    log_c = np.log2(np.asarray(section["C"], dtype=float))
    log_g = np.log2(np.asarray(section["gamma"], dtype=float))
    figure = _figure(7.0, 5.0)
    ax = figure.add_subplot()
    image = ax.imshow(accuracy, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(log_g.size), [f"{v:g}" for v in log_g])
    ax.set_yticks(range(log_c.size), [f"{v:g}" for v in log_c])
    ax.set_xlabel("log2 γ")
    ax.set_ylabel("log2 C")
    best = section["best"]
    i = int(np.argmin(np.abs(log_c - np.log2(best["C"]))))
    j = int(np.argmin(np.abs(log_g - np.log2(best["gamma"]))))
    ax.plot([j], [i], marker="*", markersize=14, color="tab:red")
    capped_rows, capped_columns = np.nonzero(
        np.asarray(section.get("capped") or [[False]], dtype=bool)
    )
    if capped_rows.size:  # cells where libsvm stopped at max_iter
        ax.plot(capped_columns, capped_rows, "x", color="white", markersize=5, linestyle="none")
    figure.colorbar(image, ax=ax, label="CV accuracy")
    ax.set_title(f"SVM (RBF): {section['n_splits']}-fold CV accuracy per (C, γ)")
    return figure


def _neat_curves(section: Mapping[str, Any], key: str, ylabel: str, title: str) -> Figure:
    figure = _figure()
    ax = figure.add_subplot()
    for regime, data in section["regimes"].items():
        history = data["history"]
        ax.plot([h["generation"] for h in history], [h[key] for h in history], label=regime)
    ax.set_xlabel("generation")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend()
    return figure


def neat_fitness_figure(section: Mapping[str, Any]) -> Figure:
    """The champion's fitness per generation for each regime (the paper's Figure 4)."""
    return _neat_curves(section, "champion_fitness", "champion fitness", "NEAT: champion fitness")


def neat_complexity_figure(section: Mapping[str, Any]) -> Figure:
    """The population's mean genome size per generation (the paper's Figure 3)."""
    return _neat_curves(
        section, "mean_genome_size", "mean genome size", "NEAT: mean complexity of the population"
    )


def confusion_figure(matrices: Mapping[str, Mapping[str, Any]]) -> Figure:
    """One C/D confusion matrix per entry (rows true, columns predicted), counts written in."""
    figure = _figure(3.2 * max(len(matrices), 1), 3.4)
    axes = figure.subplots(1, max(len(matrices), 1), squeeze=False)[0]
    for ax, (title, entry) in zip(axes, matrices.items(), strict=False):
        matrix = np.asarray(entry["matrix"], dtype=int)
        ax.imshow(matrix, cmap="Blues")
        for (r, c), count in np.ndenumerate(matrix):
            colour = "white" if count > matrix.max() / 2 else "black"
            ax.text(c, r, str(count), ha="center", va="center", color=colour)
        ax.set_xticks([0, 1], [f"{label} predicted" for label in entry["labels"]])
        ax.set_yticks([0, 1], [f"{label} true" for label in entry["labels"]])
        ax.set_title(title)
    return figure


def _confusions(report: Mapping[str, Any]) -> dict[str, Mapping[str, Any]]:
    found: dict[str, Mapping[str, Any]] = {}
    for source, models in report.get("confusion", {}).items():
        for model, entry in models.items():
            found[f"{model} ({source.replace('_', '-')})"] = entry
    return found


def _grid_searched(section: Mapping[str, Any] | None) -> Mapping[str, Any] | None:
    """The SVM section if it has CV accuracies (a one-cell grid is not searched)."""
    if not section or not section.get("n_splits"):
        return None
    return section


def write_figures(report: Mapping[str, Any], directory: str | Path) -> list[str]:
    """Save the figures the report has data for as SVG and PNG; returns the file names."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    makers: list[tuple[str, Callable[[Any], Figure], Any]] = [
        ("info_gain", info_gain_figure, report.get("info_gain")),
        ("pca_scree", pca_scree_figure, report.get("pca")),
        ("rf_oob", rf_oob_figure, report.get("rf")),
        ("svm_grid", svm_grid_figure, _grid_searched(report.get("svm"))),
        ("neat_fitness", neat_fitness_figure, report.get("neat")),
        ("neat_complexity", neat_complexity_figure, report.get("neat")),
        ("confusion", confusion_figure, _confusions(report) or None),
    ]
    written = []
    with matplotlib.rc_context(_SVG_STABLE):
        for name, make, section in makers:
            if not section:
                continue
            figure = make(section)
            for fmt in FORMATS:
                path = out / f"{name}.{fmt}"
                figure.savefig(
                    path, format=fmt, dpi=120, metadata={"Date": None} if fmt == "svg" else None
                )
                written.append(path.name)
    return written
