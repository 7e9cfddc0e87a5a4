"""SVC and SVR follow the scikit-learn API: they pass every check scikit-learn's own SVC and
SVR pass, take their parameters with the same meanings and give libsvm's fitted attributes."""

import warnings

import numpy as np
import pytest
import sklearn.svm
from sklearn.base import clone
from sklearn.datasets import make_blobs, make_classification
from sklearn.utils.estimator_checks import check_estimator

from kernels.sklearn import SVC, SVR

# Checks our estimators fail, with the reason; scikit-learn's SVC and SVR fail them too
# (asserted below).
EXPECTED_FAILURES = {
    "check_sample_weight_equivalence_on_dense_data": (
        "SMO stops at tol: weight 2 on a sample and the sample repeated twice are the same "
        "problem but give different paths to different tol-accurate solutions (libsvm too)"
    ),
    "check_sample_weight_equivalence_on_sparse_data": "as on dense data",
}
DECISION_RTOL = 1e-3  # |f - f_ref| <= 1e-3 max|f_ref|, the bound


def _results(estimator):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {r["check_name"]: r["status"] for r in check_estimator(estimator, on_fail=None)}


@pytest.mark.parametrize("ours,theirs", [(SVC(), sklearn.svm.SVC()), (SVR(), sklearn.svm.SVR())])
def test_check_estimator_passes_what_sklearn_passes(ours, theirs):
    mine, ref = _results(ours), _results(theirs)
    failed = {name for name, status in mine.items() if status == "failed"}
    assert failed <= set(EXPECTED_FAILURES), failed - set(EXPECTED_FAILURES)
    for name in failed:
        assert ref.get(name) == "failed", name
    passes = {name for name, status in ref.items() if status == "passed"}
    assert not {n for n in passes if mine.get(n) != "passed"}


def _unscaled(n, d, seed, classes=2):
    X, y = make_classification(
        n, d, n_informative=2, n_redundant=0, n_classes=classes, n_clusters_per_class=1,
        flip_y=0.05, random_state=seed,
    )  # fmt: skip
    return X * np.r_[1.0, np.full(d - 1, 25.0)], y


@pytest.mark.parametrize("kernel", ["rbf", "linear"])
def test_binary_attributes_match_sklearn(kernel):
    X, y = _unscaled(200, 4, 0)
    kw = dict(C=2.0, kernel=kernel, gamma="scale")
    ours = SVC(tol=1e-5, **kw).fit(X, y)
    ref = sklearn.svm.SVC(tol=1e-6, shrinking=False, **kw).fit(X, y)
    f, f_ref = ours.decision_function(X), ref.decision_function(X)
    assert np.abs(f - f_ref).max() <= DECISION_RTOL * np.abs(f_ref).max()
    assert (ours.predict(X) == ref.predict(X)).mean() >= 0.995
    common = np.intersect1d(ours.support_, ref.support_)
    assert len(common) >= 0.95 * max(len(ours.support_), len(ref.support_))
    assert ours.dual_coef_.shape == (1, len(ours.support_))
    np.testing.assert_allclose(ours.intercept_, ref.intercept_, atol=1e-2)
    if kernel == "linear":
        np.testing.assert_allclose(ours.coef_, ref.coef_, rtol=2e-2, atol=1e-3)
    else:
        with pytest.raises(AttributeError, match="linear kernel"):
            _ = ours.coef_


def test_multiclass_layout_decisions_and_votes_match_sklearn():
    X, y = make_blobs(300, 3, centers=4, cluster_std=2.5, random_state=2)
    labels = np.array(["a", "b", "c", "d"])[y]  # string classes
    ours = SVC(C=1.0, tol=1e-5).fit(X, labels)
    ref = sklearn.svm.SVC(C=1.0, tol=1e-6, shrinking=False).fit(X, labels)
    assert list(ours.classes_) == list(ref.classes_)
    assert ours.dual_coef_.shape == (3, len(ours.support_))
    np.testing.assert_array_equal(ours.n_support_.sum(), len(ours.support_))
    # Same support vectors in the same (class-grouped) order: the layouts are comparable.
    if np.array_equal(ours.support_, ref.support_):
        np.testing.assert_allclose(ours.dual_coef_, ref.dual_coef_, atol=5e-3)
    for shape in ("ovo", "ovr"):
        ours.set_params(decision_function_shape=shape)
        ref.set_params(decision_function_shape=shape)
        f, f_ref = ours.decision_function(X), ref.decision_function(X)
        assert f.shape == f_ref.shape
        assert np.abs(f - f_ref).max() <= DECISION_RTOL * np.abs(f_ref).max() + 1e-3
    assert (ours.predict(X) == ref.predict(X)).mean() >= 0.995
    np.testing.assert_allclose(ours.intercept_, ref.intercept_, atol=1e-2)


def test_class_weight_balanced_matches_sklearn():
    X, y = make_classification(
        240, 3, n_informative=2, n_redundant=0, weights=[0.85], flip_y=0.05, random_state=4
    )
    ours = SVC(class_weight="balanced", tol=1e-5).fit(X, y)
    ref = sklearn.svm.SVC(class_weight="balanced", tol=1e-6, shrinking=False).fit(X, y)
    f, f_ref = ours.decision_function(X), ref.decision_function(X)
    assert np.abs(f - f_ref).max() <= DECISION_RTOL * np.abs(f_ref).max()


def test_svr_attributes_match_sklearn():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(150, 3)) * np.r_[1.0, 10.0, 10.0]
    z = np.sin(X[:, 0]) + 0.05 * rng.normal(size=150)
    ours = SVR(C=3.0, epsilon=0.05, tol=1e-5).fit(X, z)
    ref = sklearn.svm.SVR(C=3.0, epsilon=0.05, tol=1e-6, shrinking=False).fit(X, z)
    p, p_ref = ours.predict(X), ref.predict(X)
    assert np.abs(p - p_ref).max() <= DECISION_RTOL * np.abs(p_ref).max()
    common = np.intersect1d(ours.support_, ref.support_)
    assert len(common) >= 0.95 * max(len(ours.support_), len(ref.support_))
    np.testing.assert_allclose(ours.intercept_, ref.intercept_, atol=1e-2)
    assert ours.score(X, z) == pytest.approx(ref.score(X, z), abs=1e-3)


def test_bad_input_and_degenerate_data():
    X, y = _unscaled(40, 3, 5)
    with pytest.raises(ValueError, match="greater than one; got 1 class"):
        SVC().fit(X, np.zeros(40))
    Xn = X.copy()
    Xn[3, 1] = np.nan
    for est in (SVC(), SVR()):
        with pytest.raises(ValueError, match="NaN"):
            est.fit(Xn, y)
        Xi = X.copy()
        Xi[0, 0] = np.inf
        with pytest.raises(ValueError, match="infinity"):
            clone(est).fit(Xi, y)
    with pytest.raises(ValueError, match="kernel must be one of"):
        SVC(kernel="poly").fit(X, y)
    with pytest.raises(ValueError, match="gamma"):
        SVR(gamma=-1.0).fit(X, y)
    with pytest.raises(ValueError, match="same class"):
        SVC().fit(X, y, sample_weight=(y == 1).astype(float))
    # Duplicates, N = 2 and constant features: finite results.
    Xd = np.r_[X, X]
    yd = np.r_[y, y]
    Xd[:, 2] = 7.0
    for est in (SVC(), SVR()):
        assert np.isfinite(est.fit(Xd, yd).predict(Xd).astype(float)).all()
        assert np.isfinite(clone(est).fit(X[:2], [0, 1]).predict(X[:2]).astype(float)).all()
    const = np.ones((10, 2))
    assert np.isfinite(SVC().fit(const, [0, 1] * 5).decision_function(const)).all()


def test_same_data_same_result_and_no_recompile_for_a_nearby_size():
    from kernels.svm import smo_svc_ovo

    X, y = _unscaled(100, 3, 6)
    a = SVC().fit(X, y)
    b = SVC().fit(X, y)
    np.testing.assert_array_equal(a.dual_coef_, b.dual_coef_)
    before = smo_svc_ovo._cache_size()
    SVC().fit(X[:97], y[:97])  # same padded size (the bucket of 100 holds 97..104)
    SVC(C=5.0).fit(X, y)  # C is traced
    assert smo_svc_ovo._cache_size() == before


def test_max_iter_warns_on_early_stop():
    from sklearn.exceptions import ConvergenceWarning

    X, y = _unscaled(100, 3, 7)
    with pytest.warns(ConvergenceWarning):
        SVC(max_iter=3).fit(X, y)


@pytest.mark.parametrize(
    "n,d,task",
    [
        (20, 1, "svc"),
        (500, 50, "svc"),
        (2000, 20, "svc"),
        (800, 50, "svr"),
        (20, 3, "svr"),
        (5000, 50, "svc"),
        pytest.param(5000, 10, "svr", marks=pytest.mark.slow),
    ],
)
def test_parity_across_sizes_and_dimensions(n, d, task):
    """The issue's bounds against libsvm at tol 1e-6 without shrinking, on unscaled features:
    decisions within 1e-3 max|f|, >= 99.5 % equal predictions, >= 95 % common SVs."""
    rng = np.random.default_rng(n + d)
    X = rng.normal(size=(n, d)) * rng.uniform(0.1, 50.0, size=d)  # unscaled
    if task == "svc":
        y = (X[:, 0] / X[:, 0].std() + 0.5 * rng.normal(size=n) > 0).astype(int)
        ours, ref = SVC(tol=1e-5).fit(X, y), sklearn.svm.SVC(tol=1e-6, shrinking=False).fit(X, y)
        f, f_ref = ours.decision_function(X), ref.decision_function(X)
    else:
        y = np.sin(X[:, 0] / X[:, 0].std()) + 0.1 * rng.normal(size=n)
        ours, ref = SVR(tol=1e-5).fit(X, y), sklearn.svm.SVR(tol=1e-6, shrinking=False).fit(X, y)
        f, f_ref = ours.predict(X), ref.predict(X)
    assert np.abs(f - f_ref).max() <= DECISION_RTOL * np.abs(f_ref).max()
    if task == "svc":
        assert (ours.predict(X) == ref.predict(X)).mean() >= 0.995
    common = np.intersect1d(ours.support_, ref.support_)
    assert len(common) >= 0.95 * max(len(ours.support_), len(ref.support_))
