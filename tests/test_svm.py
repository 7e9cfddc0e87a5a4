"""The SMO C-SVC against scikit-learn (libsvm): decision values, predictions, support
vectors; masks as subsets; a vmapped C grid equal to a loop; compile once."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from sklearn.datasets import make_classification
from sklearn.svm import SVC

from kernels.svm import rbf_kernel, scale_gamma, smo_svc, svc_decision

DECISION_RTOL = 1e-3  # |f - f_ref| <= 1e-3 max|f_ref|, the bound
SOLVER_TOL = 1e-5  # ours; the reference runs libsvm at tol 1e-6 in double precision


def _data(n, d, seed, scale=30.0):
    if d == 1:
        rng = np.random.default_rng(seed)
        X = rng.normal(size=(n, 1))
        y = np.where(X[:, 0] + 0.5 * rng.normal(size=n) > 0, 1.0, -1.0)
        return X, y
    X, y = make_classification(
        n,
        d,
        n_informative=2,
        n_redundant=0,
        n_clusters_per_class=1,
        flip_y=0.1,
        random_state=seed,
    )
    X = X * np.r_[1.0, np.full(d - 1, scale)]  # unscaled features
    return X, np.where(y > 0, 1.0, -1.0)


def _fit(X, y, C, gamma, mask=None):
    Xj = jnp.asarray(X, jnp.float32)
    K = rbf_kernel(Xj, Xj, gamma)
    sol = smo_svc(K, jnp.asarray(y), C, mask=mask, tol=SOLVER_TOL, max_iter=400000)
    return K, sol


@pytest.mark.parametrize(
    "n,d,C,seed", [(20, 2, 1.0, 0), (300, 10, 10.0, 1), (1000, 5, 0.5, 2), (200, 1, 100.0, 3)]
)
def test_binary_svc_matches_libsvm(n, d, C, seed):
    X, y = _data(n, d, seed)
    gamma = float(scale_gamma(jnp.asarray(X, jnp.float32)))
    K, sol = _fit(X, y, C, gamma)
    f = np.asarray(svc_decision(K, jnp.asarray(y), sol))
    ref = SVC(C=C, kernel="rbf", gamma=gamma, tol=1e-6, shrinking=False).fit(X, y)
    f_ref = ref.decision_function(X)
    assert np.abs(f - f_ref).max() <= DECISION_RTOL * np.abs(f_ref).max()
    assert (np.sign(f) == np.sign(f_ref)).mean() >= 0.995
    ours = set(np.flatnonzero(np.asarray(sol.alpha) > 0))
    assert len(ours & set(ref.support_)) >= 0.95 * max(len(ours), len(ref.support_))
    np.testing.assert_allclose(-float(sol.rho), ref.intercept_[0], atol=DECISION_RTOL * 10)


def test_gamma_scale_is_sklearns():
    X = np.random.default_rng(0).normal(size=(40, 3)) * 5
    assert float(scale_gamma(jnp.asarray(X))) == pytest.approx(1.0 / (3 * X.var()), rel=1e-5)


def test_a_mask_solves_the_subset():
    X, y = _data(120, 4, 5)
    gamma = 0.001
    keep = np.arange(120) % 3 != 0
    _, masked = _fit(X, y, 2.0, gamma, mask=jnp.asarray(keep))
    _, sub = _fit(X[keep], y[keep], 2.0, gamma)
    assert (np.asarray(masked.alpha)[~keep] == 0).all()
    np.testing.assert_allclose(np.asarray(masked.alpha)[keep], np.asarray(sub.alpha), atol=1e-4)
    assert float(masked.rho) == pytest.approx(float(sub.rho), abs=1e-4)


def test_vmapped_c_grid_equals_a_loop_and_compiles_once():
    X, y = _data(80, 3, 7)
    Xj = jnp.asarray(X, jnp.float32)
    K = rbf_kernel(Xj, Xj, 0.01)
    grid = jnp.array([0.1, 1.0, 10.0])
    batched = jax.vmap(lambda c: smo_svc(K, jnp.asarray(y), c, tol=SOLVER_TOL))(grid)
    before = smo_svc._cache_size()
    for i, c in enumerate(grid):
        one = smo_svc(K, jnp.asarray(y), c, tol=SOLVER_TOL)
        np.testing.assert_allclose(np.asarray(batched.alpha[i]), np.asarray(one.alpha), atol=1e-5)
    assert smo_svc._cache_size() <= before + 1  # one compile for every C


@pytest.mark.parametrize("n,d,C,eps,seed", [(50, 2, 1.0, 0.1, 0), (300, 5, 10.0, 0.2, 1)])
def test_epsilon_svr_matches_libsvm(n, d, C, eps, seed):
    from sklearn.svm import SVR

    from kernels.svm import smo_svr, svr_predict

    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, d)) * np.r_[1.0, np.full(d - 1, 20.0)]
    z = np.sin(2 * X[:, 0]) + 0.1 * rng.normal(size=n)
    gamma = float(scale_gamma(jnp.asarray(X, jnp.float32)))
    Xj = jnp.asarray(X, jnp.float32)
    K = rbf_kernel(Xj, Xj, gamma)
    sol = smo_svr(K, jnp.asarray(z), C, eps, tol=SOLVER_TOL, max_iter=400000)
    f = np.asarray(svr_predict(K, sol))
    ref = SVR(C=C, epsilon=eps, gamma=gamma, tol=1e-6, shrinking=False).fit(X, z)
    f_ref = ref.predict(X)
    assert np.abs(f - f_ref).max() <= DECISION_RTOL * np.abs(f_ref).max()
    ours = set(np.flatnonzero(np.abs(np.asarray(sol.coef)) > 0))
    assert len(ours & set(ref.support_)) >= 0.95 * max(len(ours), len(ref.support_))


def test_one_vs_one_multiclass_predicts_as_libsvm():
    from sklearn.datasets import make_blobs

    from kernels.svm import ovo_predict, smo_svc_ovo

    X, labels = make_blobs(240, 4, centers=4, cluster_std=3.0, random_state=3)
    gamma = float(scale_gamma(jnp.asarray(X, jnp.float32)))
    Xj = jnp.asarray(X, jnp.float32)
    K = rbf_kernel(Xj, Xj, gamma)
    sol = smo_svc_ovo(K, jnp.asarray(labels), 1.0, 4, tol=SOLVER_TOL)
    ours = np.asarray(ovo_predict(K, jnp.asarray(labels), sol, 4))
    ref = SVC(C=1.0, gamma=gamma, tol=1e-6, shrinking=False).fit(X, labels).predict(X)
    assert (ours == ref).mean() >= 0.995


def test_sample_weights_scale_the_box_as_in_libsvm():
    X, y = _data(150, 3, 11)
    w = np.random.default_rng(0).uniform(0.2, 3.0, size=150)
    gamma = float(scale_gamma(jnp.asarray(X, jnp.float32)))
    Xj = jnp.asarray(X, jnp.float32)
    K = rbf_kernel(Xj, Xj, gamma)
    sol = smo_svc(K, jnp.asarray(y), jnp.asarray(2.0 * w), tol=SOLVER_TOL)
    f = np.asarray(svc_decision(K, jnp.asarray(y), sol))
    ref = SVC(C=2.0, gamma=gamma, tol=1e-6, shrinking=False).fit(X, y, sample_weight=w)
    f_ref = ref.decision_function(X)
    assert np.abs(f - f_ref).max() <= DECISION_RTOL * np.abs(f_ref).max()


@pytest.mark.parametrize("max_iter", [100000, 37])
def test_several_steps_per_loop_iteration_take_the_same_steps(max_iter):
    """The GPU's unrolled loop (kernels/svm.py) is the same sequence of SMO steps: the same
    multipliers, iteration count and rho, also when the cap stops it mid-unroll."""
    X, y = _data(300, 10, 1)
    Xj = jnp.asarray(X, jnp.float32)
    K = rbf_kernel(Xj, Xj, 0.01)
    one, eight = (
        smo_svc(K, jnp.asarray(y), 10.0, max_iter=max_iter, steps_per_loop=s) for s in (1, 8)
    )
    np.testing.assert_array_equal(np.asarray(one.alpha), np.asarray(eight.alpha))
    assert int(one.n_iter) == int(eight.n_iter) <= max_iter
    assert float(one.rho) == float(eight.rho)
    with pytest.raises(ValueError, match="steps_per_loop"):
        smo_svc(K, jnp.asarray(y), 10.0, steps_per_loop=0)
