"""Information gain on MDL-discretised features, and PCA on the correlation matrix."""

from __future__ import annotations

import math

import numpy as np
import pytest

from learners.dataset import load_decisions, synthetic_decisions
from learners.preprocessing import (
    CorrelationPCA,
    InfoGainSelector,
    entropy,
    info_gain,
    mdl_cut_points,
)
from sim.features import FEATURE_NAMES

LOG2_7 = math.log2(7)  # log2(3^k - 2) for k = 2 classes


def labels(text: str) -> np.ndarray:
    return np.array(list(text))


def test_entropy_in_bits() -> None:
    assert entropy([4, 4]) == pytest.approx(1.0)
    assert entropy([8, 0]) == 0.0
    assert entropy([0, 0]) == 0.0
    # H(1/3, 2/3) = 1/3·log2 3 + 2/3·log2(3/2) = 0.918296
    assert entropy([6, 12]) == pytest.approx(0.9182958, abs=1e-7)
    assert entropy([[1, 4], [2, 2]]) == pytest.approx([0.7219281, 1.0], abs=1e-7)


def test_pure_split_is_accepted() -> None:
    # x = 1..8, y = CCCCDDDD.  H(S) = 1 bit.  Candidates: the 7 gaps between distinct values.
    # Best gap 4|5: both halves pure, E = 0, gain = 1.
    # delta = log2(3^2 - 2) - (2·H(S) - 1·0 - 1·0) = 2.807 - 2 = 0.807
    # threshold = (log2 7 + delta) / 8 = (2.807 + 0.807) / 8 = 0.452 < 1  → cut at 4.5.
    # Both halves are pure (gain 0), so the recursion stops; IG = 1 - 0 = 1 bit.
    x, y = np.arange(1.0, 9.0), labels("CCCCDDDD")
    np.testing.assert_array_equal(mdl_cut_points(x, y), [4.5])
    assert info_gain(x, y, [4.5]) == pytest.approx(1.0)


def test_mdl_rejects_a_split_with_positive_gain() -> None:
    # x = 1..8, y = CCCDCDDD.  H(S) = 1 bit.
    # Gap 3|4: left CCC (H 0), right DCDDD (1 C, 4 D; H(1/5) = 0.7219):
    #   E = 5/8 · 0.7219 = 0.4512; gap 5|6 is its mirror image (same E); 4|5 gives 0.8113.
    # First minimum: 3|4, gain = 1 - 0.4512 = 0.5488.
    # delta = log2 7 - (2·1 - 1·0 - 2·0.7219) = 2.807 - 0.5561 = 2.2513
    # threshold = (log2 7 + 2.2513) / 8 = (2.807 + 2.2513) / 8 = 0.6323 > 0.5488 → rejected.
    x, y = np.arange(1.0, 9.0), labels("CCCDCDDD")
    delta = LOG2_7 - (2 * 1.0 - 2 * entropy([1, 4]))
    assert 1 - 5 / 8 * entropy([1, 4]) == pytest.approx(0.5488, abs=1e-4)
    assert (LOG2_7 + delta) / 8 == pytest.approx(0.6323, abs=1e-4)
    assert mdl_cut_points(x, y).size == 0
    assert info_gain(x, y, mdl_cut_points(x, y)) == 0.0


def test_recursive_split_and_the_encoding_of_cut_points() -> None:
    # x = six 1s, six 2s, six 3s; y = C on 1 and 3, D on 2 (N = 18, 12 C and 6 D).
    # H(S) = H(1/3) = 0.9183.  Candidates: the 2 gaps 1|2 and 2|3, mirror images (E = 2/3).
    # First: 1|2, left six C (H 0), right 6 D + 6 C (H 1): E = 12/18 · 1 = 0.6667,
    #   gain = 0.9183 - 0.6667 = 0.2516,
    #   delta = log2 7 - (2·0.9183 - 1·0 - 2·1) = 2.807 + 0.1634 = 2.9708.
    # Weka's encoding (M = 2 candidates): (log2 2 + 2.9708) / 18 = 0.2206 < 0.2516 → cut 1.5.
    # Original encoding (N - 1 = 17): (log2 17 + 2.9708) / 18 = 0.3921 > 0.2516 → no cut.
    # Right subset 2|3: pure halves, gain 1, delta = log2 7 - 2 = 0.807, one candidate:
    #   (log2 1 + 0.807) / 12 = 0.067 < 1 → cut 2.5.  Bins {1}, {2}, {3} are pure: IG = H(S).
    x = np.repeat([1.0, 2.0, 3.0], 6)
    y = labels("C" * 6 + "D" * 6 + "C" * 6)
    h = entropy([12, 6])
    delta = LOG2_7 - (2 * h - 2 * 1.0)
    assert h - 2 / 3 == pytest.approx(0.2516, abs=1e-4)
    assert (1.0 + delta) / 18 == pytest.approx(0.2206, abs=1e-4)
    assert (math.log2(17) + delta) / 18 == pytest.approx(0.3921, abs=1e-4)
    cuts = mdl_cut_points(x, y)
    np.testing.assert_array_equal(cuts, [1.5, 2.5])
    assert info_gain(x, y, cuts) == pytest.approx(0.9182958, abs=1e-7)
    assert mdl_cut_points(x, y, better_encoding=False).size == 0


def test_selector_exposes_the_table_and_keeps_features_above_threshold() -> None:
    y = labels("C" * 6 + "D" * 6 + "C" * 6)
    X = np.column_stack(
        [
            np.repeat([1.0, 2.0, 3.0], 6),  # the worked example: IG = 0.9183, cuts 1.5, 2.5
            np.zeros(18),  # constant: nothing to cut, IG = 0
            np.tile([1.0, 2.0, 3.0], 6),  # each value has 4 C and 2 D: no cut, IG = 0
        ]
    )
    selector = InfoGainSelector(threshold=0.01).fit(X, y)
    np.testing.assert_allclose(selector.info_gain_, [0.9182958, 0.0, 0.0], atol=1e-7)
    np.testing.assert_array_equal(selector.cut_points_[0], [1.5, 2.5])
    assert [c.size for c in selector.cut_points_[1:]] == [0, 0]
    np.testing.assert_array_equal(selector.get_support(), [True, False, False])
    assert selector.transform(X).shape == (18, 1)
    table = selector.info_gain_table(["a", "b", "c"])
    assert [row["feature"] for row in table] == ["a", "b", "c"]
    assert table[0] == {
        "feature": "a",
        "info_gain": pytest.approx(0.9182958, abs=1e-7),
        "cut_points": [1.5, 2.5],
        "selected": True,
    }
    # Nothing reaches the threshold: the best feature is still kept.
    strict = InfoGainSelector(threshold=5.0).fit(X, y)
    np.testing.assert_array_equal(strict.get_support(), [True, False, False])
    # Threshold 0 keeps everything.
    assert InfoGainSelector(threshold=0.0).fit(X, y).get_support().all()
    with pytest.raises(ValueError, match="threshold"):
        InfoGainSelector(threshold=-1.0).fit(X, y)


def test_information_gain_ranks_td_and_odc_first_on_synthetic_data() -> None:
    X, y, _ = load_decisions(synthetic_decisions(300, seed=3))
    selector = InfoGainSelector().fit(X, y)
    table = selector.info_gain_table(FEATURE_NAMES)
    assert {row["feature"] for row in table[:2]} == {"td", "ODC"}
    assert min(row["info_gain"] for row in table[:2]) > 0.2
    assert max(row["info_gain"] for row in table[2:]) < 0.02  # noise: near zero
    assert [n for n, keep in zip(FEATURE_NAMES, selector.get_support(), strict=True) if keep] == [
        "ODC",
        "td",
    ]
    # The cut points sit near the rule's thresholds td = 6 and ODC = 4.
    by_name = {row["feature"]: row for row in table}
    assert any(abs(c - 6.0) < 0.3 for c in by_name["td"]["cut_points"])
    assert any(abs(c - 4.0) < 0.3 for c in by_name["ODC"]["cut_points"])


def test_selector_handles_more_than_two_classes() -> None:
    x = np.repeat([1.0, 2.0, 3.0], 10)
    y = np.repeat(["a", "b", "c"], 10)
    selector = InfoGainSelector().fit(x.reshape(-1, 1), y)
    assert selector.info_gain_[0] == pytest.approx(math.log2(3))
    np.testing.assert_array_equal(selector.cut_points_[0], [1.5, 2.5])


def test_correlation_pca_matches_the_eigenvalues_of_the_correlation_matrix() -> None:
    rng = np.random.default_rng(0)
    base = rng.normal(size=(200, 2))
    # Rank 3: the second column is a combination of the first and the third.
    X = np.column_stack(
        [base[:, 0], base[:, 0] + 0.1 * base[:, 1], base[:, 1], rng.normal(size=200)]
    )
    pca = CorrelationPCA(variance=1.0).fit(X)
    eigenvalues = np.sort(np.linalg.eigvalsh(np.corrcoef(X, rowvar=False)))[::-1]
    np.testing.assert_allclose(pca.explained_variance_ratio_all_, eigenvalues / 4, atol=1e-10)
    assert pca.n_components_ == 3  # the fourth explains nothing


def test_correlation_pca_keeps_components_up_to_the_variance_threshold() -> None:
    rng = np.random.default_rng(1)
    base = rng.normal(size=(300, 2))
    X = np.column_stack([base[:, 0], base[:, 0] * 2 + 0.01 * rng.normal(size=300), base[:, 1]])
    pca = CorrelationPCA(variance=0.6).fit(X)
    cumulative = np.cumsum(pca.explained_variance_ratio_all_)
    assert pca.n_components_ == int(np.argmax(cumulative >= 0.6)) + 1 == 1
    assert pca.transform(X).shape == (300, 1)
    assert CorrelationPCA(variance=0.95).fit(X).n_components_ == 2
    np.testing.assert_array_equal(pca.get_feature_names_out(), ["correlationpca0"])
    with pytest.raises(ValueError, match="variance"):
        CorrelationPCA(variance=1.5).fit(X)


def test_correlation_pca_ignores_the_units_of_the_features() -> None:
    # The correlation matrix is unit-free: rescaling a feature leaves the projection unchanged.
    rng = np.random.default_rng(2)
    X = rng.normal(size=(100, 3)) @ np.array([[1.0, 0.5, 0.0], [0.0, 1.0, 0.3], [0.0, 0.0, 1.0]])
    scaled = X * np.array([1000.0, 1.0, 0.001])
    a = CorrelationPCA(variance=1.0).fit_transform(X)
    b = CorrelationPCA(variance=1.0).fit_transform(scaled)
    np.testing.assert_allclose(a, b, atol=1e-9)
