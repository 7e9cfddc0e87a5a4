"""XMeans follows the scikit-learn estimator API: it passes every check KMeans passes."""

import warnings

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.cluster import KMeans
from sklearn.utils.estimator_checks import check_estimator

from kernels.sklearn import XMeans

# Checks XMeans fails, with the reason; KMeans fails each of these too (asserted below).
EXPECTED_FAILURES = {
    "check_sample_weight_equivalence_on_dense_data": (
        "k-means++ seeding draws points by weight: weight 2 on a point and the point repeated "
        "twice give different random draws, so different (equally valid) clusterings"
    ),
}


def _results(estimator):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {r["check_name"]: r["status"] for r in check_estimator(estimator, on_fail=None)}


@pytest.mark.slow  # as below: 45-90 s on 2 cores (CI's 20-minute budget, issue 50)
def test_check_estimator_passes_what_kmeans_passes():
    ours = _results(XMeans(random_state=0))
    theirs = _results(KMeans(n_init=1, random_state=0))
    failed = {name for name, status in ours.items() if status == "failed"}
    assert failed <= set(EXPECTED_FAILURES), failed - set(EXPECTED_FAILURES)
    for name in EXPECTED_FAILURES:
        assert theirs.get(name) == "failed", name
    kmeans_passes = {name for name, status in theirs.items() if status == "passed"}
    assert not {n for n in kmeans_passes if ours.get(n) != "passed"}


@pytest.mark.slow  # check_estimator fits new shapes: each a compilation (a minute on 2 cores)
def test_check_estimator_passes_with_wekas_criterion():
    results = _results(XMeans(criterion="weka", random_state=0))
    assert not [name for name, status in results.items() if status == "failed"]


def test_fit_predict_attributes_and_clone():
    rng = np.random.default_rng(0)
    X = np.r_[rng.normal(size=(50, 3)), rng.normal(size=(50, 3)) + 15]
    est = XMeans(kmax=6, random_state=1).fit(X)
    assert est.n_clusters_ == 2 and est.cluster_centers_.shape == (2, 3)
    assert set(est.labels_) == {0, 1}
    np.testing.assert_array_equal(est.predict(X), est.labels_)
    np.testing.assert_array_equal(XMeans(kmax=6, random_state=1).fit_predict(X), est.labels_)
    assert clone(est).get_params() == est.get_params()


@pytest.mark.parametrize(
    "params,match",
    [
        ({"kmax": 0}, "kmax"),
        ({"kmin": 5, "kmax": 3}, "kmin"),
        ({"criterion": "aic"}, "criterion"),
        ({"tol": -1.0}, "tol"),
    ],
)
def test_bad_parameters_are_clear_errors(params, match):
    with pytest.raises(ValueError, match=match):
        XMeans(**params).fit(np.zeros((10, 2)))


def test_nan_or_inf_is_a_value_error():
    X = np.zeros((10, 2))
    for bad in (np.nan, np.inf):
        X[3, 1] = bad
        with pytest.raises(ValueError):
            XMeans().fit(X)
