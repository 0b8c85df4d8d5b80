"""Preprocessing of the paper's §4.1 as scikit-learn transformers.

Min–max normalisation is scikit-learn's :class:`~sklearn.preprocessing.MinMaxScaler`
(re-exported here so that the pipelines read as the paper does).  This module adds the two
steps scikit-learn lacks:

- :class:`InfoGainSelector` — information gain of each feature for the class, on values
  discretised by Fayyad & Irani's MDL method (what Weka's ``InfoGainAttributeEval`` does),
  keeping the features whose gain reaches a threshold;
- :class:`CorrelationPCA` — PCA on the correlation matrix (standardise, then PCA), keeping
  the leading components up to a fraction of the variance.

Entropies and gains are in bits.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from sklearn.base import BaseEstimator, ClassNamePrefixFeaturesOutMixin, TransformerMixin
from sklearn.feature_selection import SelectorMixin
from sklearn.preprocessing import MinMaxScaler, StandardScaler
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

__all__ = [
    "CorrelationPCA",
    "InfoGainSelector",
    "MinMaxScaler",
    "entropy",
    "info_gain",
    "mdl_cut_points",
]

FloatArray = NDArray[np.float64]


def entropy(counts: ArrayLike) -> FloatArray:
    """Shannon entropy in bits of class counts along the last axis (0 for empty rows)."""
    c = np.asarray(counts, dtype=np.float64)
    total = c.sum(axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        p = np.where(total > 0, c / total, 0.0)
        terms = np.where(p > 0, p * np.log2(p), 0.0)
    return np.asarray(-terms.sum(axis=-1), dtype=np.float64)


def _class_codes(y: ArrayLike) -> tuple[NDArray[np.intp], int]:
    classes, codes = np.unique(np.asarray(y), return_inverse=True)
    return codes.reshape(-1).astype(np.intp), len(classes)


def mdl_cut_points(x: ArrayLike, y: ArrayLike, *, better_encoding: bool = True) -> FloatArray:
    """Fayyad & Irani's recursive MDL cut points of one numeric feature, ascending.

    Each subset is split at the boundary between distinct values that minimises the class
    entropy of the split; the split is kept when its gain exceeds
    ``(log2(M) + log2(3**k - 2) - k*H(S) + k1*H(S1) + k2*H(S2)) / N``.  ``M`` is the number
    of candidate boundaries in the subset with ``better_encoding`` (Weka's
    ``InfoGainAttributeEval`` setting) and ``N - 1`` in the original paper.  Cut points
    are the midpoints between the neighbouring values.
    """
    xs_all = np.asarray(x, dtype=np.float64).reshape(-1)
    codes, n_classes = _class_codes(y)
    if codes.shape[0] != xs_all.shape[0]:
        raise ValueError(f"x has {xs_all.shape[0]} values but y has {codes.shape[0]}")
    order = np.argsort(xs_all, kind="stable")
    xs = xs_all[order]
    cum = np.zeros((xs.shape[0] + 1, max(n_classes, 1)))
    if xs.shape[0]:
        cum[1:] = np.cumsum(np.eye(n_classes)[codes[order]], axis=0)
    cuts: list[float] = []
    _split_subset(xs, cum, 0, xs.shape[0], better_encoding, cuts)
    return np.array(sorted(cuts), dtype=np.float64)


def _split_subset(
    xs: FloatArray, cum: FloatArray, lo: int, hi: int, better_encoding: bool, cuts: list[float]
) -> None:
    """Recursively split the sorted slice ``[lo, hi)``; accepted cut points go to ``cuts``."""
    n = hi - lo
    if n < 2:
        return
    # A candidate boundary i puts [lo, i) left and [i, hi) right; only between distinct values.
    candidates = lo + 1 + np.flatnonzero(xs[lo + 1 : hi] > xs[lo : hi - 1])
    if candidates.size == 0:
        return
    prior = cum[hi] - cum[lo]
    left = cum[candidates] - cum[lo]
    right = prior - left
    n_left = (candidates - lo).astype(np.float64)
    conditional = (n_left * entropy(left) + (n - n_left) * entropy(right)) / n
    best = int(np.argmin(conditional))  # first minimum, as Weka's strict "<" scan
    prior_entropy = float(entropy(prior))
    gain = prior_entropy - float(conditional[best])
    if gain <= 0.0:
        return
    k = int(np.count_nonzero(prior))
    k1 = int(np.count_nonzero(left[best]))
    k2 = int(np.count_nonzero(right[best]))
    delta = math.log2(3.0**k - 2.0) - (
        k * prior_entropy - k1 * float(entropy(left[best])) - k2 * float(entropy(right[best]))
    )
    n_cut_candidates = candidates.size if better_encoding else n - 1
    if gain <= (math.log2(n_cut_candidates) + delta) / n:
        return
    cut_index = int(candidates[best])
    _split_subset(xs, cum, lo, cut_index, better_encoding, cuts)
    cuts.append(float((xs[cut_index - 1] + xs[cut_index]) / 2.0))
    _split_subset(xs, cum, cut_index, hi, better_encoding, cuts)


def info_gain(x: ArrayLike, y: ArrayLike, cut_points: ArrayLike) -> float:
    """Information gain in bits of ``x`` binned at ``cut_points`` (value <= cut goes left)."""
    xs = np.asarray(x, dtype=np.float64).reshape(-1)
    codes, n_classes = _class_codes(y)
    cuts = np.asarray(cut_points, dtype=np.float64).reshape(-1)
    if xs.shape[0] == 0 or cuts.size == 0:
        return 0.0
    bins = np.searchsorted(cuts, xs, side="left")
    table = np.zeros((cuts.size + 1, n_classes))
    np.add.at(table, (bins, codes), 1.0)
    totals = table.sum(axis=1)
    conditional = float(np.dot(totals, entropy(table)) / xs.shape[0])
    return max(float(entropy(table.sum(axis=0))) - conditional, 0.0)


class InfoGainSelector(SelectorMixin, BaseEstimator):
    """Keep the features whose MDL-discretised information gain is at least ``threshold``.

    Parameters
    ----------
    threshold : float, default=0.01
        Minimum information gain in bits.  At least the best feature is always kept.
    better_encoding : bool, default=True
        Weka's MDL encoding of the cut point (see :func:`mdl_cut_points`).

    Attributes
    ----------
    info_gain_ : ndarray of shape (n_features_in_,)
        Information gain of each input feature, in bits.
    cut_points_ : list of ndarray
        The MDL cut points of each input feature (empty: no split accepted, gain 0).
    support_ : ndarray of bool
        Which features are kept.
    """

    def __init__(self, threshold: float = 0.01, better_encoding: bool = True) -> None:
        self.threshold = threshold
        self.better_encoding = better_encoding

    def fit(self, X: ArrayLike, y: ArrayLike) -> InfoGainSelector:
        X_checked, y_checked = validate_data(self, X, y, dtype=np.float64)
        check_classification_targets(y_checked)
        threshold = float(self.threshold)
        if not threshold >= 0.0:
            raise ValueError(f"threshold must be a number >= 0, got {self.threshold!r}")
        self.classes_ = np.unique(y_checked)
        self.cut_points_ = [
            mdl_cut_points(column, y_checked, better_encoding=self.better_encoding)
            for column in X_checked.T
        ]
        self.info_gain_ = np.array(
            [
                info_gain(column, y_checked, cuts)
                for column, cuts in zip(X_checked.T, self.cut_points_, strict=True)
            ]
        )
        support = self.info_gain_ >= threshold
        if not support.any():
            support[int(np.argmax(self.info_gain_))] = True
        self.support_ = support
        return self

    def _get_support_mask(self) -> NDArray[np.bool_]:
        check_is_fitted(self)
        return np.asarray(self.support_, dtype=bool)

    def info_gain_table(self, feature_names: Sequence[str] | None = None) -> list[dict[str, Any]]:
        """Rows ``{feature, info_gain, cut_points, selected}``, highest gain first."""
        check_is_fitted(self)
        if feature_names is None:
            feature_names = [str(n) for n in getattr(self, "feature_names_in_", [])] or [
                f"x{i}" for i in range(self.n_features_in_)
            ]
        if len(feature_names) != self.n_features_in_:
            raise ValueError(f"expected {self.n_features_in_} feature names")
        order = np.argsort(-self.info_gain_, kind="stable")
        return [
            {
                "feature": str(feature_names[i]),
                "info_gain": float(self.info_gain_[i]),
                "cut_points": [float(c) for c in self.cut_points_[i]],
                "selected": bool(self.support_[i]),
            }
            for i in order
        ]

    def __sklearn_tags__(self) -> Any:
        tags = super().__sklearn_tags__()
        tags.target_tags.required = True
        return tags


class CorrelationPCA(ClassNamePrefixFeaturesOutMixin, TransformerMixin, BaseEstimator):
    """PCA on the correlation matrix: standardise each feature, then project.

    Keeps the fewest leading components whose explained variance reaches ``variance``
    (Weka's ``PrincipalComponents`` default of 0.95).  Component signs are fixed so that
    each component's largest loading is positive, which makes fits reproducible.

    Attributes
    ----------
    scaler_ : StandardScaler
    components_ : ndarray of shape (n_components_, n_features_in_)
    n_components_ : int
    explained_variance_ratio_ : ndarray of shape (n_components_,)
        Variance ratios of the kept components.
    explained_variance_ratio_all_ : ndarray
        Variance ratios of every component (the scree plot).
    """

    def __init__(self, variance: float = 0.95) -> None:
        self.variance = variance

    def fit(self, X: ArrayLike, y: ArrayLike | None = None) -> CorrelationPCA:
        X_checked = validate_data(self, X, dtype=np.float64, ensure_min_samples=2)
        variance = float(self.variance)
        if not 0.0 < variance <= 1.0:
            raise ValueError(f"variance must be in (0, 1], got {self.variance!r}")
        self.scaler_ = StandardScaler().fit(X_checked)
        z = self.scaler_.transform(X_checked)
        _, singular, vt = np.linalg.svd(z - z.mean(axis=0), full_matrices=False)
        signs = np.sign(vt[np.arange(vt.shape[0]), np.argmax(np.abs(vt), axis=1)])
        vt = vt * np.where(signs == 0, 1.0, signs)[:, None]
        explained = singular**2 / (X_checked.shape[0] - 1)
        total = float(explained.sum())
        ratios = explained / total if total > 0 else np.zeros_like(explained)
        # Tolerance so that variance=1.0 is reached despite rounding in the cumulative sum.
        reached = np.flatnonzero(np.cumsum(ratios) >= variance - 1e-12)
        n_components = int(reached[0]) + 1 if reached.size else len(ratios)
        self.n_components_ = n_components
        self.components_ = vt[:n_components]
        self.explained_variance_ratio_ = ratios[:n_components]
        self.explained_variance_ratio_all_ = ratios
        self._n_features_out = n_components
        return self

    def transform(self, X: ArrayLike) -> FloatArray:
        check_is_fitted(self)
        X_checked = validate_data(self, X, dtype=np.float64, reset=False)
        z = self.scaler_.transform(X_checked)
        return np.asarray(z @ self.components_.T, dtype=np.float64)
