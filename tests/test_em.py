"""kernels.em (Weka's EM) against scikit-learn's GaussianMixture, k by cross-validation,
and the estimator API."""

import warnings

import jax
import numpy as np
import pytest
from sklearn.datasets import make_blobs
from sklearn.metrics import adjusted_rand_score
from sklearn.mixture import GaussianMixture
from sklearn.utils.estimator_checks import check_estimator

from kernels import em
from kernels.sklearn import EM

MEAN_ATOL = 1e-3  # the same fixed point: means within this (data in units of ~1)
LOGLIK_RTOL = 1e-5  # mean log-likelihood per point, relative


@pytest.fixture(scope="module")
def blobs():
    X, y = make_blobs(300, n_features=3, centers=3, cluster_std=0.6, random_state=2)
    return X, y


def test_fixed_k_matches_sklearn_diagonal_mixture(blobs):
    X, y = blobs
    r = em(X, jax.random.key(0), n_clusters=3, kmax=6)
    gm = GaussianMixture(3, covariance_type="diag", tol=1e-10, reg_covar=1e-12,
                         max_iter=500, random_state=0).fit(X)  # fmt: skip
    ours = np.asarray(r.means)[np.asarray(r.active)]
    order = [int(np.argmin(((gm.means_ - m) ** 2).sum(1))) for m in ours]
    assert sorted(order) == [0, 1, 2]
    np.testing.assert_allclose(ours, gm.means_[order], atol=MEAN_ATOL)
    np.testing.assert_allclose(float(r.loglik), gm.score(X), rtol=LOGLIK_RTOL)
    assert adjusted_rand_score(y, np.asarray(r.labels)) == 1.0


def test_k_by_cross_validation(blobs):
    X, _ = blobs
    r = em(X, jax.random.key(1), kmax=8)
    assert int(r.n_clusters) == 3
    cv = np.asarray(r.cv_loglik)
    assert cv[1] > cv[0] and cv[2] > cv[1] and not cv[3] > cv[2]  # Weka's stopping rule
    assert np.isnan(cv[4:]).all()


def test_identical_values_do_not_collapse():
    X = np.zeros((40, 2))
    X[20:, 0] = 5.0  # attribute 1 is constant: its deviation is floored, not 0
    r = em(X, jax.random.key(0), n_clusters=2, kmax=4)
    assert np.isfinite(float(r.loglik))
    assert (np.asarray(r.stds)[np.asarray(r.active)] >= 1e-6).all()
    assert adjusted_rand_score(X[:, 0], np.asarray(r.labels)) == 1.0


def test_estimator_api(blobs):
    X, _ = blobs
    model = EM(random_state=0, kmax=6).fit(X)
    assert model.n_clusters_ == 3
    p = model.predict_proba(X)
    np.testing.assert_allclose(p.sum(1), 1.0)
    np.testing.assert_array_equal(model.predict(X), model.labels_)
    assert model.score(X) == pytest.approx(model.score_samples(X).mean())


@pytest.mark.slow  # every check fits new shapes: each a float64 compilation (minutes on 2 cores)
def test_check_estimator():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        results = check_estimator(EM(random_state=0, kmax=4), on_fail=None)
    failed = {r["check_name"] for r in results if r["status"] == "failed"}
    # As XMeans and KMeans (tests/test_sklearn_xmeans.py): seeds drawn by weight differ
    # from repeated points.
    assert failed <= {"check_sample_weight_equivalence_on_dense_data"}, failed


def test_bad_inputs():
    with pytest.raises(ValueError, match="NaN"):
        em(np.array([[np.nan, 1.0], [0.0, 1.0]]), jax.random.key(0))
    with pytest.raises(ValueError, match="n_clusters"):
        em(np.zeros((5, 2)), jax.random.key(0), n_clusters=9, kmax=4)
    with pytest.raises(ValueError, match="n_clusters"):
        EM(n_clusters=0).fit(np.zeros((5, 2)))
