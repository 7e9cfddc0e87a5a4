"""Stage II's learners: the jitted and the scikit-learn backends fit the same problems to
the same predictions (the SVM kernel's parity bounds), the kept models predict what the
fits predicted, one-class and too-small training sets give constant models, bad input is an
error."""

import dataclasses

import numpy as np
import pytest

from devjax.stages import MLConfig
from devjax.stages.learners import fit_curve_point, fit_models, grouped_folds
from devjax.stages.predictors import svm_output

AGREE = 0.995  # share of equal class predictions (tests/test_svm.py's parity bound)
DECISION_RTOL = 1e-3  # |f - f_ref| <= 1e-3 max |f_ref| (the same bound, for SVR outputs)
ML = MLConfig(Cs=(1.0, 10.0), gammas=(0.02, 0.1), epsilons=(0.1,), folds=3)


@pytest.fixture(scope="module")
def objects_data():
    """12 objects x 6 executions: a label that depends on the object's features (and a
    little noise), two regression targets, object-grouped splits."""
    rng = np.random.default_rng(0)
    n_obj, per = 12, 6
    groups = np.repeat(np.arange(n_obj), per)
    centre = rng.normal(size=(n_obj, 5))
    X = centre[groups] + 0.2 * rng.normal(size=(len(groups), 5))
    y = (X[:, 0] + 0.5 * X[:, 1] > 0).astype(int)
    Y = np.stack([0.1 * X[:, 0] - 0.05 * X[:, 2], np.sin(X[:, 1])])
    orders = np.stack([rng.permutation(n_obj) for _ in range(4)])
    train = np.stack([np.isin(groups, o[3:]) for o in orders])
    folds = np.stack([grouped_folds(groups, o[3:], ML.folds) for o in orders])
    return X, y, Y, groups, train, folds


@pytest.fixture(scope="module")
def svc_fits(objects_data):
    X, y, _, _, train, folds = objects_data
    return {b: fit_curve_point("svc", X, y[None], train[:, None], folds, ML, b)
            for b in ("jax", "sklearn")}  # fmt: skip


def test_grouped_folds_keep_objects_together():
    groups = np.array([0, 0, 1, 1, 2, 2, 3])
    f = grouped_folds(groups, np.array([2, 0, 3]), 2)
    np.testing.assert_array_equal(f, [1, 1, -1, -1, 0, 0, 0])


def test_backends_agree_on_classification(objects_data, svc_fits):
    X, y, _, _, train, _ = objects_data
    j, s = svc_fits["jax"], svc_fits["sklearn"]
    assert j.pred.shape == (4, 1, len(y))
    assert (j.pred == s.pred).mean() >= AGREE
    np.testing.assert_array_equal(j.best, s.best)
    fit = ((j.pred[:, 0] == y) & train).sum() / train.sum()
    assert fit > 0.9  # the label follows the features: the fit is not a coin


def test_backends_agree_on_regression(objects_data):
    X, _, Y, _, train, folds = objects_data
    masks = np.repeat(train[:, None], 2, 1)
    j = fit_curve_point("svr", X, Y, masks, folds, ML, "jax")
    s = fit_curve_point("svr", X, Y, masks, folds, ML, "sklearn")
    scale = np.abs(s.pred).max(-1, keepdims=True)
    assert (np.abs(j.pred - s.pred) <= 10 * DECISION_RTOL * scale).mean() >= AGREE
    np.testing.assert_array_equal(j.best, s.best)


def test_the_pallas_smo_loop_fits_the_same_models(objects_data, svc_fits):
    """ml.solver=pallas (kernels/svm_pallas.py, interpreted on a CPU) takes the XLA loop's
    steps: the same predictions and grid points for the curves, the same kept models."""
    X, y, _, groups, train, folds = objects_data
    pallas = dataclasses.replace(ML, solver="pallas")
    p = fit_curve_point("svc", X, y[None], train[:, None], folds, pallas, "jax")
    np.testing.assert_array_equal(p.pred, svc_fits["jax"].pred)
    np.testing.assert_array_equal(p.best, svc_fits["jax"].best)
    everything = np.ones((1, len(y)), bool)
    all_folds = grouped_folds(groups, np.arange(12), ML.folds)
    kept = [fit_models("svc", X, y[None], everything, all_folds, ml, "jax")[0]
            for ml in (ML, pallas)]  # fmt: skip
    for a, b in zip(kept[0], kept[1], strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_kept_models_predict_what_the_fit_did(objects_data):
    X, y, Y, groups, _, _ = objects_data
    everything = np.ones((1, len(y)), bool)
    folds = grouped_folds(groups, np.arange(12), ML.folds)
    for backend in ("jax", "sklearn"):
        model, best, _ = fit_models("svc", X, y[None], everything, folds, ML, backend)
        curve = fit_curve_point("svc", X, y[None], everything[None], folds[None], ML, backend)
        yes = np.asarray(svm_output(model, X.astype(np.float32)))[:, 0] > 0
        assert (yes == curve.pred[0, 0].astype(bool)).mean() >= AGREE
        np.testing.assert_array_equal(best, curve.best[0])
        masks = np.ones((2, len(y)), bool)
        model, _, _ = fit_models("svr", X, Y, masks, folds, ML, backend)
        curve = fit_curve_point("svr", X, Y, masks[None], folds[None], ML, backend)
        out = np.asarray(svm_output(model, X.astype(np.float32))).T
        np.testing.assert_allclose(out, curve.pred[0], atol=2e-3 * np.abs(Y).max())


def test_one_class_training_set_is_a_constant_classifier(objects_data):
    X, _, _, groups, _, _ = objects_data
    y = np.ones(len(X), int)
    masks = np.ones((1, 1, len(X)), bool)
    folds = grouped_folds(groups, np.arange(12), ML.folds)[None]
    for backend in ("jax", "sklearn"):
        fit = fit_curve_point("svc", X, y[None], masks, folds, ML, backend)
        assert (fit.pred == 1).all() and (fit.best == -1).all()
    model, _, _ = fit_models("svc", X, y[None], masks[0], folds[0], ML)
    assert (np.asarray(svm_output(model, X.astype(np.float32))) > 0).all()


def test_fewer_rows_than_folds_give_a_constant_model(objects_data):
    """A problem of fewer training rows than folds cannot be cross-validated (a Stage II
    effect target measured on 2 successful executions): the majority class, or the mean
    target; the kept models (fit_models) too, on both backends."""
    X, y, Y, groups, _, _ = objects_data
    few = np.zeros(len(X), bool)
    few[[0, 1, 6]] = True  # three rows of two objects, fewer than the 4 folds
    ml = dataclasses.replace(ML, folds=4)
    folds = grouped_folds(groups, np.arange(12), ml.folds)
    labels = np.zeros(len(X), int)
    labels[[0, 1]] = 1  # two of the three rows are of class 1
    for backend in ("jax", "sklearn"):
        fit = fit_curve_point("svc", X, labels[None], few[None, None], folds[None], ml, backend)
        assert (fit.pred == 1).all() and (fit.best == -1).all()
        model, _, _ = fit_models("svc", X, labels[None], few[None], folds, ml, backend)
        assert (np.asarray(svm_output(model, X.astype(np.float32))) > 0).all()
        masks = np.stack([few, np.ones(len(X), bool)])  # a few rows, and all of them
        fit = fit_curve_point("svr", X, Y, masks[None], folds[None], ml, backend)
        np.testing.assert_allclose(fit.pred[0, 0], Y[0, few].mean(), rtol=1e-5)
        assert (fit.best[0, 0] == -1).all() and (fit.best[0, 1] >= 0).all()
        model, _, _ = fit_models("svr", X, Y, masks, folds, ml, backend)
        out = np.asarray(svm_output(model, X.astype(np.float32)))
        np.testing.assert_allclose(out[:, 0], Y[0, few].mean(), rtol=1e-5)
        np.testing.assert_allclose(out[:, 1], fit.pred[0, 1], atol=2e-3 * np.abs(Y).max())


def test_two_objects_of_two_classes_fit_at_the_first_grid_point(objects_data):
    """Every CV fold then trains on one class: nothing to cross-validate (scikit-learn's
    GridSearchCV would fail every fit); both backends take the first grid point."""
    X, _, _, groups, _, _ = objects_data
    two = np.isin(groups, [0, 1])
    y = (groups == 1).astype(int)
    folds = grouped_folds(groups, np.array([0, 1]), ML.folds)[None]
    for backend in ("jax", "sklearn"):
        fit = fit_curve_point("svc", X, y[None], two[None, None], folds, ML, backend)
        np.testing.assert_array_equal(fit.best[0, 0], [0, 0, 0])
        assert (fit.pred[0, 0][two] == y[two]).mean() >= 0.9


def test_bad_input_is_a_clear_error(objects_data):
    X, y, _, _, train, folds = objects_data
    with pytest.raises(ValueError, match="task"):
        fit_curve_point("nusvr", X, y[None], train[:, None], folds, ML)
    with pytest.raises(ValueError, match="shapes disagree"):
        fit_curve_point("svc", X[:-1], y[None], train[:, None], folds, ML)
    with pytest.raises(ValueError, match="at least one training row"):
        fit_curve_point("svc", X, y[None], np.zeros_like(train[:, None]), folds, ML)
    with pytest.raises(ValueError, match="backend"):
        fit_curve_point("svc", X, y[None], train[:, None], folds, ML, "torch")
