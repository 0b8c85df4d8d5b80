"""scikit-learn's own estimator test suite on every estimator and transformer of learners/.

The forest is checked with the paper's sizes; the SVM with a 2×2 grid and 3-fold CV, as
the paper's 12×11 grid with 10-fold CV makes the ~50 checks take minutes (4 on this
machine) without exercising other code.  The paper's pipelines are checked too.
NEATClassifier is checked in its own module's tests.

Every check of our own estimators passes.  Two checks are expected to fail for the
Pipelines only, for scikit-learn's own reason (it marks them xfail for ``Pipeline`` in its
test suite): fitting a Pipeline fits the step objects held in its ``steps`` parameter in
place.  scikit-learn itself skips its array-API checks unless ``SCIPY_ARRAY_API=1`` is set;
none of our estimators claims array-API support.  docs/learners.md lists the same.
"""

from __future__ import annotations

from typing import Any

import pytest
from sklearn.utils.estimator_checks import parametrize_with_checks

from learners.pipelines import (
    GridSVMClassifier,
    OOBForestClassifier,
    make_rf_pipeline,
    make_svm_pipeline,
)
from learners.preprocessing import CorrelationPCA, InfoGainSelector

SMALL_GRID: dict[str, Any] = {"C_grid": (1.0, 16.0), "gamma_grid": (0.1, 1.0), "cv": 3}

ESTIMATORS = [
    InfoGainSelector(),
    InfoGainSelector(threshold=0.0, better_encoding=False),
    CorrelationPCA(),
    CorrelationPCA(variance=1.0),
    OOBForestClassifier(),  # the paper's sizes 10, 15, …, 40
    GridSVMClassifier(**SMALL_GRID),
    make_rf_pipeline(sizes=(5, 10)),
    make_svm_pipeline(**SMALL_GRID),
]

_PIPELINE_MUTATES_STEPS = "Pipeline fits its steps in place (scikit-learn xfails this too)"
EXPECTED_FAILURES: dict[str, dict[str, str]] = {
    "Pipeline": {
        "check_dont_overwrite_parameters": _PIPELINE_MUTATES_STEPS,
        "check_estimators_overwrite_params": _PIPELINE_MUTATES_STEPS,
    }
}


def expected_failures(estimator: Any) -> dict[str, str]:
    return EXPECTED_FAILURES.get(type(estimator).__name__, {})


@pytest.mark.filterwarnings("ignore:Some inputs do not have OOB scores:UserWarning")
@parametrize_with_checks(ESTIMATORS, expected_failed_checks=expected_failures, xfail_strict=True)
def test_sklearn_compatible(estimator: Any, check: Any) -> None:
    check(estimator)
