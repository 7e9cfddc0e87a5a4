"""The batched grid search equals a loop over the same folds and grid; folds are stratified;
bad input is a clear error; one compile per shape."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from sklearn.datasets import make_classification

from kernels.svm import rbf_kernel, smo_svc, smo_svr, svc_decision, svr_predict
from kernels.svm_cv import (
    cv_predict,
    grid_search_cv,
    stratified_assignment,
)

CS = (0.5, 5.0)
GAMMAS = (0.05, 0.5)
# The batched and looped solves differ by float32 rounding (XLA fuses the batched kernel
# differently), and SMO amplifies an ulp into a different path to a tol-accurate solution:
# with tol 1e-6 both reach the same optimum, and R^2 agrees to 1e-5.
TIGHT = 1e-6
SCORE_TOL = 1e-5


@pytest.fixture(scope="module")
def affordance():
    """Three binary label sets (behaviours) on the same 90 objects."""
    X, y0 = make_classification(90, 5, n_informative=3, random_state=0)
    rng = np.random.default_rng(0)
    Y = np.stack([y0, (X[:, 0] > 0).astype(int), (rng.random(90) < 0.3).astype(int)])
    return X.astype(np.float32), Y


def _loop_svc(X, Y, folds, Cs, gammas, k_splits):
    """The same search, one problem at a time."""
    out = np.zeros((len(Y), len(Cs), len(gammas), 1, k_splits))
    for b, y in enumerate(Y):
        ys = jnp.where(jnp.asarray(y) == 0, 1.0, -1.0)  # pair (0, 1): class 0 is +1
        for gi, g in enumerate(gammas):
            K = rbf_kernel(jnp.asarray(X), jnp.asarray(X), g)
            for ci, c in enumerate(Cs):
                for k in range(k_splits):
                    train = jnp.asarray(folds[b] != k)
                    sol = smo_svc(K, ys, c, mask=train)
                    f = np.asarray(svc_decision(K, ys, sol))
                    pred = np.where(f > 0, 0, 1)
                    test = folds[b] == k
                    out[b, ci, gi, 0, k] = (pred[test] == y[test]).mean()
    return out


def test_batched_svc_search_equals_the_loop(affordance):
    X, Y = affordance
    res = grid_search_cv(X, Y, Cs=CS, gammas=GAMMAS, n_splits=3, key=jax.random.key(1))
    folds = np.asarray(stratified_assignment_batch(Y, 3, jax.random.key(1)))
    np.testing.assert_allclose(np.asarray(res.scores), _loop_svc(X, Y, folds, CS, GAMMAS, 3))
    mean = np.asarray(res.mean_scores)
    for b in range(len(Y)):
        flat = int(np.argmax(mean[b].ravel()))
        assert tuple(np.asarray(res.best_index[b])) == np.unravel_index(flat, mean[b].shape)
        assert float(res.best_C[b]) == CS[int(res.best_index[b, 0])]


def stratified_assignment_batch(Y, k, key):
    keys = jax.random.split(key, len(Y))
    return jax.vmap(stratified_assignment, (0, 0, None))(keys, jnp.asarray(Y), k)


def test_stratified_folds_balance_every_class():
    labels = jnp.asarray(np.r_[np.zeros(23), np.ones(7), np.full(11, 2)].astype(int))
    folds = np.asarray(stratified_assignment(jax.random.key(0), labels, 5))
    for c in range(3):
        counts = np.bincount(folds[np.asarray(labels) == c], minlength=5)
        assert counts.max() - counts.min() <= 1
    assert np.bincount(folds).max() - np.bincount(folds).min() <= 1


def test_svr_search_equals_the_loop_and_refit_predicts():
    rng = np.random.default_rng(2)
    X = rng.normal(size=(60, 2)).astype(np.float32)
    z = (np.sin(2 * X[:, 0]) + 0.1 * rng.normal(size=60)).astype(np.float32)
    folds = np.arange(60) % 4
    eps = (0.05, 0.3)
    res = grid_search_cv(X, z, task="svr", Cs=CS, gammas=GAMMAS, epsilons=eps, n_splits=4,
                         folds=folds, tol=TIGHT)  # fmt: skip
    assert res.scores.shape == (1, 2, 2, 2, 4)
    for ci, c in enumerate(CS):
        for gi, g in enumerate(GAMMAS):
            K = rbf_kernel(jnp.asarray(X), jnp.asarray(X), g)
            for ei, e in enumerate(eps):
                for k in range(4):
                    sol = smo_svr(K, jnp.asarray(z), c, e, mask=jnp.asarray(folds != k), tol=TIGHT)
                    p = np.asarray(svr_predict(K, sol))[folds == k]
                    t = z[folds == k]
                    r2 = 1 - ((p - t) ** 2).sum() / ((t - t.mean()) ** 2).sum()
                    assert float(res.scores[0, ci, gi, ei, k]) == pytest.approx(r2, abs=SCORE_TOL)
    pred = np.asarray(cv_predict(res, X, X, task="svr"))[0]
    assert 1 - ((pred - z) ** 2).sum() / ((z - z.mean()) ** 2).sum() > 0.8


def test_multiclass_search_and_prediction():
    X, y = make_classification(120, 4, n_informative=3, n_redundant=0, n_classes=3,
                               n_clusters_per_class=1, class_sep=2.0, random_state=3)  # fmt: skip
    res = grid_search_cv(X, y, Cs=CS, gammas=GAMMAS, n_classes=3, n_splits=3)
    assert res.dual_coef.shape == (1, 3, 120)
    assert float(res.mean_scores.max()) > 0.8
    pred = np.asarray(cv_predict(res, X, X, n_classes=3))[0]
    assert (pred == y).mean() > 0.85


def test_a_mask_is_the_subset_and_new_grid_values_do_not_recompile(affordance):
    X, Y = affordance
    keep = np.arange(90) < 70
    folds = np.arange(90) % 3
    masked = grid_search_cv(X, Y[0], Cs=CS, gammas=GAMMAS, n_splits=3, folds=folds, mask=keep)
    sub = grid_search_cv(X[keep], Y[0][keep], Cs=CS, gammas=GAMMAS, n_splits=3,
                         folds=folds[keep])  # fmt: skip
    np.testing.assert_allclose(np.asarray(masked.scores), np.asarray(sub.scores), atol=1e-6)
    from kernels.svm_cv import _grid_search

    before = _grid_search._cache_size()
    again = grid_search_cv(X, Y[0], Cs=(0.7, 3.0), gammas=(0.1, 1.0), n_splits=3, folds=folds,
                           mask=keep)  # fmt: skip
    assert _grid_search._cache_size() == before
    same = grid_search_cv(X, Y[0], Cs=CS, gammas=GAMMAS, n_splits=3, folds=folds, mask=keep)
    np.testing.assert_array_equal(np.asarray(same.scores), np.asarray(masked.scores))
    assert again.scores.shape == masked.scores.shape


def test_one_mask_per_label_set_is_each_subset_on_its_own(affordance):
    """A learning curve's training subsets as (B, N) masks in one call equal one call per
    subset: scores, chosen parameters and refitted predictions."""
    X, Y = affordance
    rng = np.random.default_rng(3)
    masks = np.stack([rng.random(90) < p for p in (0.4, 0.7, 1.0)])
    folds = np.arange(90) % 3
    labels = np.stack([Y[0], Y[1], Y[0]])
    both = grid_search_cv(X, labels, Cs=CS, gammas=GAMMAS, n_splits=3, folds=folds, mask=masks)
    pred = np.asarray(cv_predict(both, X, X))
    for b in range(3):
        one = grid_search_cv(X, labels[b], Cs=CS, gammas=GAMMAS, n_splits=3, folds=folds,
                             mask=masks[b])  # fmt: skip
        np.testing.assert_allclose(np.asarray(both.scores[b]), np.asarray(one.scores[0]),
                                   atol=SCORE_TOL)  # fmt: skip
        np.testing.assert_array_equal(np.asarray(both.best_index[b]), np.asarray(one.best_index[0]))
        assert (pred[b] == np.asarray(cv_predict(one, X, X))[0]).mean() >= 0.99
    with pytest.raises(ValueError, match="mask must have shape"):
        grid_search_cv(X, labels, n_splits=3, mask=masks[:2])
    with pytest.raises(ValueError, match="greater than one"):
        grid_search_cv(X, labels, n_splits=3, mask=masks & (labels == 1))


def test_gammas_together_or_one_at_a_time_give_the_same_search(affordance):
    X, Y = affordance
    runs = [
        grid_search_cv(X, Y, Cs=CS, gammas=GAMMAS, n_splits=3, gamma_batch=b, steps_per_loop=s)
        for b, s in ((1, 1), (len(GAMMAS), 8))
    ]
    # Accuracies are counts over the same folds: equal up to the division's rounding.
    np.testing.assert_allclose(np.asarray(runs[0].scores), np.asarray(runs[1].scores), atol=1e-6)
    np.testing.assert_array_equal(np.asarray(runs[0].best_index), np.asarray(runs[1].best_index))


def test_cs_together_or_one_at_a_time_give_the_same_search(affordance):
    X, Y = affordance
    cs = (*CS, 50.0)  # three Cs: batches of 2 leave a remainder
    runs = [
        grid_search_cv(X, Y, Cs=cs, gammas=GAMMAS, n_splits=3, c_batch=b, gamma_batch=1)
        for b in (1, 2, len(cs))
    ]
    mean = np.asarray(runs[0].mean_scores).reshape(len(Y), -1)
    for other in runs[1:]:
        np.testing.assert_allclose(np.asarray(runs[0].scores), np.asarray(other.scores), atol=1e-6)
        # Accuracies tie often, and a last-bit difference in a mean can pick another of the
        # tied points: the point picked must be one of the best.
        i, g, _ = np.asarray(other.best_index).T
        picked = mean[np.arange(len(Y)), i * len(GAMMAS) + g]
        np.testing.assert_allclose(picked, mean.max(1), atol=1e-6)


def test_bad_input_is_a_clear_error(affordance):
    X, Y = affordance
    with pytest.raises(ValueError, match="gamma_batch"):
        grid_search_cv(X, Y[0], gamma_batch=0)
    with pytest.raises(ValueError, match="c_batch"):
        grid_search_cv(X, Y[0], c_batch=True)
    with pytest.raises(ValueError, match="greater than one"):
        grid_search_cv(X, np.zeros(90, int))
    Xn = X.copy()
    Xn[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        grid_search_cv(Xn, Y[0])
    with pytest.raises(ValueError, match="n_classes"):
        grid_search_cv(X, Y[0] * 2)
    with pytest.raises(ValueError, match="task"):
        grid_search_cv(X, Y[0], task="nusvc")
    with pytest.raises(ValueError, match="folds"):
        grid_search_cv(X[:3], Y[0][:3], n_splits=5)
    with pytest.raises(ValueError, match="shape"):
        grid_search_cv(X, Y[0][:10])
