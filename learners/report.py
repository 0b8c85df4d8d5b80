"""The report of a training run: ``report.json`` and its figures.

Section builders turn fitted estimators into JSON-ready dicts; :func:`write_report`
writes ``report.json`` (NaN becomes ``null``) and, from it alone, the figures under
``figures/``.  The layout is described in docs/learners.md.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from learners.models import library_versions
from learners.pipelines import GridSVMClassifier, OOBForestClassifier
from learners.preprocessing import CorrelationPCA, InfoGainSelector

__all__ = [
    "REPORT_FILE",
    "build_report",
    "info_gain_section",
    "json_ready",
    "neat_section",
    "pca_section",
    "rf_section",
    "svm_section",
    "write_report",
]

REPORT_FILE = "report.json"
FIGURES_DIR = "figures"
REPORT_VERSION = 1


def json_ready(value: Any) -> Any:
    """Plain JSON types: numpy scalars and arrays converted, NaN and infinities to None."""
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [json_ready(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def info_gain_section(selector: InfoGainSelector, feature_names: Sequence[str]) -> dict[str, Any]:
    """The IG table (highest first) with each feature's MDL cut points and whether it is kept."""
    return {
        "threshold": float(selector.threshold),
        "better_encoding": bool(selector.better_encoding),
        "features": selector.info_gain_table(feature_names),
    }


def pca_section(pca: CorrelationPCA, input_features: Sequence[str]) -> dict[str, Any]:
    """Every component's explained variance ratio, how many are kept and their loadings."""
    return {
        "variance_threshold": float(pca.variance),
        "n_components": int(pca.n_components_),
        "input_features": list(input_features),
        "explained_variance_ratio": pca.explained_variance_ratio_all_.tolist(),
        "loadings": pca.components_.tolist(),
    }


def rf_section(forest: OOBForestClassifier) -> dict[str, Any]:
    """OOB error of each forest size and the chosen size."""
    return {
        "max_features": int(forest.forest_.max_features),
        "oob_error": [
            {"n_estimators": int(n), "oob_error": float(e)}
            for n, e in zip(forest.sizes_, forest.oob_error_, strict=True)
        ],
        "best_n_estimators": forest.best_n_estimators_,
        "best_oob_error": float(forest.oob_error_[forest.sizes_ == forest.best_n_estimators_][0]),
    }


def svm_section(svm: GridSVMClassifier, *, search: bool | None = None) -> dict[str, Any]:
    """The grid of CV accuracies (rows C, columns γ), the chosen cell and the search run.

    ``search``: include ``search`` (which search ran, its rounds, fits and winning cell)
    and ``cv_rows`` (the rows each cell was last scored on); ``None`` includes them only
    when the search was not the paper's exhaustive one, so that a report of the paper's
    protocol reads as it did before the search could change.
    """
    i = int(np.flatnonzero(svm.C_grid_ == svm.best_C_)[0])
    j = int(np.flatnonzero(svm.gamma_grid_ == svm.best_gamma_)[0])
    details = getattr(svm, "search_", {"kind": "exhaustive"})
    if search is None:
        search = details["kind"] != "exhaustive"
    extra = {"search": details, "cv_rows": svm.cv_rows_.tolist()} if search else {}
    return {
        "C": svm.C_grid_.tolist(),
        "gamma": svm.gamma_grid_.tolist(),
        "cv_accuracy": svm.cv_accuracy_.tolist(),
        "n_splits": int(svm.n_splits_),
        "max_iter": int(svm.max_iter),
        "capped": svm.capped_.tolist(),
        "best": {
            "C": svm.best_C_,
            "gamma": svm.best_gamma_,
            "log2_C": math.log2(svm.best_C_),
            "log2_gamma": math.log2(svm.best_gamma_),
            "cv_accuracy": float(svm.cv_accuracy_[i, j]),
        },
        **extra,
    }


def neat_section(models: Mapping[str, Any], chosen_regime: str) -> dict[str, Any]:
    """Per regime, the per-generation curves of a fitted ``NEATClassifier`` (its ``history_``)."""
    regimes = {}
    for regime, model in models.items():
        history = [dict(h) for h in model.history_]
        regimes[regime] = {
            "history": history,
            "champion_fitness": history[-1]["champion_fitness"] if history else None,
            "generations": len(history),
            "population_size": int(model.population_size),
            "cancelled": bool(getattr(model, "cancelled_", False)),
        }
    return {"chosen_regime": chosen_regime, "regimes": regimes}


def build_report(
    *,
    dataset: Mapping[str, Any],
    settings: Mapping[str, Any],
    seeds: Mapping[str, Any],
    sections: Mapping[str, Any],
) -> dict[str, Any]:
    """Assemble a report: dataset facts, settings, seeds, library versions and sections.

    ``sections`` holds any of ``info_gain``, ``pca``, ``rf``, ``svm``, ``neat``, ``cv``,
    ``lopo``, ``confusion``, ``scenario_table`` and ``models``.
    """
    return json_ready(
        {
            "report_version": REPORT_VERSION,
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
            "dataset": dict(dataset),
            "settings": dict(settings),
            "seeds": dict(seeds),
            "versions": library_versions(),
            **sections,
        }
    )


def write_report(report: dict[str, Any], directory: str | Path, *, figures: bool = True) -> Path:
    """Write ``report.json`` and the figures (listed in ``report["figures"]``); returns the path."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    if figures:
        from learners.figures import write_figures  # matplotlib only when drawing

        names = write_figures(report, out / FIGURES_DIR)
        report["figures"] = [f"{FIGURES_DIR}/{name}" for name in names]
    path = out / REPORT_FILE
    path.write_text(json.dumps(json_ready(report), indent=2, allow_nan=False) + "\n")
    return path
