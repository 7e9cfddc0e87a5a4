"""Stage II's learners: standardised RBF SVMs, hyper-parameters by cross-validation grouped
by object, fitted for many training sets at once, on two backends that solve the same
problems.

A *curve point* is S splits of the objects into training and test objects; each split
trains B models (one per label set: the affordance label, or the four effect targets) on
the rows of its training objects. For every (split, label set) the learner:

1. standardises the inputs with the mean and deviation of the split's training rows (a
   constant input gets deviation 1), and, for regression, the targets likewise;
2. deals the training objects to ``ml.folds`` folds (every row of an object in the same
   fold: the cross-validation estimates accuracy on unseen objects, which is what the
   curves measure) and picks (C, gamma[, epsilon]) by the best mean held-out score
   (accuracy; R^2 for regression), ties to the first grid point as scikit-learn does;
3. refits at that point on all the training rows and predicts every row.

Constant models, on both backends: a training set of one class is that class (libsvm
refuses such a problem); one of fewer rows than ``ml.folds`` cannot be cross-validated and
is its majority class (ties: 0) or, for regression, the mean of its targets.

Backends: ``jax`` runs all S x B problems of a curve point, every fold and grid point, as
one jitted call (``kernels.grid_search_cv`` under ``jax.vmap`` over the splits); ``sklearn``
runs scikit-learn's ``GridSearchCV`` over ``SVC`` / ``SVR`` with the same folds, one problem
at a time. Both return predictions in the original units.
"""

from __future__ import annotations

import contextlib
import time
import warnings
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import PartitionSpec

from devjax.stages.config import MLConfig
from devjax.stages.predictors import SVMModel
from kernels import sharding

TASKS = ("svc", "svr")


class CurveFit(NamedTuple):
    """What a curve point's fits predict (numpy).

    Fields:
      pred: (S, B, N) prediction for every row (class 0/1 or target value), whether or not
        it was a training row.
      best: (S, B, 3) int32 indices of the chosen (C, gamma, epsilon) in the grid (-1 for a
        constant classifier).
      seconds: wall time of the fits (after any compilation of an earlier call).
    """

    pred: np.ndarray
    best: np.ndarray
    seconds: float


def grouped_folds(groups: np.ndarray, train_objects: np.ndarray, n_folds: int) -> np.ndarray:
    """(N,) int32 fold of each row: training objects dealt round-robin to folds in the order
    given (a random order makes random folds); rows of other objects get -1."""
    train_objects = np.asarray(train_objects, np.int64)
    size = max(int(groups.max()), int(train_objects.max(initial=-1))) + 1
    fold_of = np.full(size, -1, np.int32)
    fold_of[np.asarray(train_objects)] = np.arange(len(train_objects)) % n_folds
    return fold_of[groups]


def _moments(A: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and deviation over the rows in ``rows`` (N,) of A (N, ...); deviation 1 where
    the rows are constant."""
    sel = A[rows]
    mean = sel.mean(0)
    std = sel.std(0)
    return mean, np.where(std > 1e-12, std, 1.0)


def constant_models(task: str, Y: np.ndarray, masks: np.ndarray, n_folds: int) -> np.ndarray:
    """(...) for problems Y, masks (..., N): the constant each problem's model is, or -1
    where it is fitted. A classifier of one class is that class; a problem of fewer
    training rows than folds is its majority class (ties: 0), or for regression 0 (the
    mean of its standardised targets)."""
    n = masks.sum(-1)
    small = n < n_folds
    if task == "svr":
        return np.where(small, 0, -1)
    ones = np.where(masks, Y == 1, False).sum(-1)
    only = np.where(ones == n, 1, np.where(ones == 0, 0, -1))
    return np.where(only >= 0, only, np.where(small, (2 * ones > n).astype(int), -1))


def fit_curve_point(
    task: str,
    X: np.ndarray,
    Y: np.ndarray,
    masks: np.ndarray,
    folds: np.ndarray,
    ml: MLConfig,
    backend: str | None = None,
    mesh=None,
) -> CurveFit:
    """Fit and predict S x B problems on one dataset.

    Args:
      task: ``svc`` (Y classes 0/1) or ``svr``.
      X: (N, D) float inputs (finite on every masked row).
      Y: (B, N) labels or targets.
      masks: (S, B, N) bool training rows of each problem.
      folds: (S, N) int32 cross-validation fold of each row (-1 outside the training
        objects), as ``grouped_folds`` gives.
      ml: grid, folds, tolerance; backend: ``jax`` or ``sklearn`` (None: ``ml.backend``).
      mesh: devices the S splits are split over (kernels/sharding.py; None: one device).
    """
    if task not in TASKS:
        raise ValueError(f"task must be one of {TASKS}, got {task!r}")
    backend = backend or ml.backend
    X = np.asarray(X, np.float64)
    Y = np.asarray(Y, np.float64)
    masks = np.asarray(masks, bool)
    S, B, N = masks.shape
    if X.shape[0] != N or Y.shape != (B, N) or folds.shape != (S, N):
        raise ValueError(
            f"shapes disagree: X {X.shape}, Y {Y.shape}, masks {masks.shape}, folds {folds.shape}"
        )
    if (masks.sum(-1) < 1).any():
        raise ValueError("every problem needs at least one training row")
    # Per split: input moments over the union of its problems' training rows.
    any_train = masks.any(1)
    Xs = np.empty((S, N, X.shape[1]))
    for s in range(S):
        mean, std = _moments(X, any_train[s])
        Xs[s] = (X - mean) / std
    Xs = np.nan_to_num(Xs)  # rows outside the masks may be NaN (not perceived); never used
    if task == "svr":
        y_mean = np.empty((S, B))
        y_std = np.empty((S, B))
        for s in range(S):
            for b in range(B):
                y_mean[s, b], y_std[s, b] = _moments(Y[b], masks[s, b])
        Ys = np.nan_to_num((Y[None] - y_mean[..., None]) / y_std[..., None])
    else:
        Ys = np.broadcast_to(np.nan_to_num(Y), (S, B, N))
    t0 = time.perf_counter()
    if backend == "jax":
        pred, best = _fit_jax(task, Xs, Ys, masks, folds, ml, mesh)
    elif backend == "sklearn":
        pred, best = _fit_sklearn(task, Xs, Ys, masks, folds, ml)
    else:
        raise ValueError(f"backend must be 'jax' or 'sklearn', got {backend!r}")
    seconds = time.perf_counter() - t0
    const = constant_models(task, Ys, masks, ml.folds)
    pred = np.where(const[..., None] >= 0, const[..., None], pred)
    best = np.where(const[..., None] >= 0, -1, best)
    if task == "svr":
        pred = pred * y_std[..., None] + y_mean[..., None]
    return CurveFit(pred.astype(np.float32), best.astype(np.int32), seconds)


def _grid(task: str, ml: MLConfig) -> dict:
    eps = ml.epsilons if task == "svr" else (0.1,)
    return {"Cs": ml.Cs, "gammas": ml.gammas, "epsilons": eps}


def _sklearn_grid(task: str, grid: dict) -> dict:
    """scikit-learn's param_grid of the grid."""
    out = {"C": list(grid["Cs"]), "gamma": list(grid["gammas"])}
    if task == "svr":
        out["epsilon"] = list(grid["epsilons"])
    return out


def _grid_index(task: str, grid: dict, params: dict) -> tuple[int, int, int]:
    """(C, gamma, epsilon) indices of scikit-learn's chosen params in the grid."""
    return (
        grid["Cs"].index(params["C"]),
        grid["gammas"].index(params["gamma"]),
        grid["epsilons"].index(params["epsilon"]) if task == "svr" else 0,
    )


@partial(jax.jit, static_argnames=("task", "n_folds", "solver", "mesh"))
def _jax_curve_point(Xs, Ys, masks, folds, Cs, gammas, epsilons, tol, *, task, n_folds, solver,
                     mesh=None):  # fmt: skip
    """Every split's grid search and predictions in one call: Xs (S, N, D), Ys and masks
    (S, B, N), folds (S, B, N) -> predictions (S, B, N), best indices (S, B, 3). With a
    mesh (S a multiple of its devices), each device searches its own splits."""
    from kernels import cv_predict, grid_search_cv

    def splits(Xs, Ys, masks, folds, Cs, gammas, epsilons, tol):
        def one_split(X, Y, m, fo):
            res = grid_search_cv(X, Y, task=task, mask=m, folds=fo, n_splits=n_folds, Cs=Cs,
                                 gammas=gammas, epsilons=epsilons, tol=tol,
                                 solver=solver)  # fmt: skip
            return cv_predict(res, X, X, task=task), res.best_index

        return jax.vmap(one_split)(Xs, Ys, masks, folds)

    args = (Xs, Ys, masks, folds, Cs, gammas, epsilons, tol)
    if mesh is None:
        return splits(*args)
    # Splits never talk to each other (check_vma off: the SMO loop's cond mixes per-problem
    # and constant values).
    row, whole = PartitionSpec(sharding.AXIS), PartitionSpec()
    return jax.shard_map(splits, mesh=mesh, in_specs=(row,) * 4 + (whole,) * 4, out_specs=row,
                         check_vma=False)(*args)  # fmt: skip


def _fit_jax(task, Xs, Ys, masks, folds, ml, mesh=None) -> tuple[np.ndarray, np.ndarray]:
    grid = _grid(task, ml)
    S, B, N = masks.shape
    # Rows outside the training objects (fold -1) are masked out of every problem, so the
    # fold they are given does not matter. A constant model's problem (one class, too few
    # rows) is solved as a degenerate problem and overwritten by the caller.
    f = np.broadcast_to(np.maximum(folds, 0)[:, None, :], (S, B, N))
    per_split = (
        np.asarray(Xs, np.float32),
        np.asarray(Ys, np.int32 if task == "svc" else np.float32),
        np.asarray(masks),
        np.asarray(f, np.int32),
    )
    mesh = mesh if sharding.split(mesh) else None
    if mesh is not None:  # padded with copies of split 0 to a multiple of the devices
        size = sharding.padded(S, mesh)
        per_split = sharding.rows_tree(tuple(sharding.pad_rows(a, size) for a in per_split),
                                       mesh)  # fmt: skip
    pred, best = _jax_curve_point(
        *per_split,
        jnp.asarray(grid["Cs"], jnp.float32),
        jnp.asarray(grid["gammas"], jnp.float32),
        jnp.asarray(grid["epsilons"], jnp.float32),
        jnp.float32(ml.tol),
        task=task,
        n_folds=ml.folds,
        solver=ml.solver,
        mesh=mesh,
    )
    return (sharding.gathered(pred)[:S].astype(np.float64), sharding.gathered(best)[:S])


def _fit_sklearn(task, Xs, Ys, masks, folds, ml) -> tuple[np.ndarray, np.ndarray]:
    grid = _grid(task, ml)
    param_grid = _sklearn_grid(task, grid)
    S, B, N = masks.shape
    pred = np.zeros((S, B, N))
    best = np.zeros((S, B, 3), np.int32)
    with _quiet_sklearn():
        _sklearn_loop(task, Xs, Ys, masks, folds, ml, grid, param_grid, pred, best)
    return pred, best


@contextlib.contextmanager
def _quiet_sklearn():
    """scikit-learn warns for every CV fold of one class (scored 0, as the jitted path
    scores it) and for R^2 on a one-row fold; both are expected on small training sets."""
    from sklearn.exceptions import FitFailedWarning, UndefinedMetricWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FitFailedWarning)
        warnings.simplefilter("ignore", UndefinedMetricWarning)
        warnings.filterwarnings("ignore", message="One or more of the test scores")
        yield


def _sklearn_search(est, param_grid: dict, X, y, folds):
    """(fitted estimator, chosen parameters): GridSearchCV over the predefined folds, or the
    first grid point when there is nothing to cross-validate: the training rows fill fewer
    than two folds (one object), or every fold's training part is of one class (two
    objects of different classes). The jitted path's CV ties every grid point there and
    so picks the first as well."""
    from sklearn.base import clone
    from sklearn.model_selection import GridSearchCV, PredefinedSplit
    from sklearn.svm import SVC

    ids = np.unique(folds)
    one_class = isinstance(est, SVC) and all(len(np.unique(y[folds != k])) < 2 for k in ids)
    if len(ids) < 2 or one_class:
        first = {k: v[0] for k, v in param_grid.items()}
        return clone(est).set_params(**first).fit(X, y), first
    search = GridSearchCV(est, param_grid, cv=PredefinedSplit(folds), error_score=0.0)
    search.fit(X, y)
    return search.best_estimator_, search.best_params_


def _sklearn_loop(task, Xs, Ys, masks, folds, ml, grid, param_grid, pred, best) -> None:
    from sklearn.svm import SVC, SVR

    S, B, _ = masks.shape
    for s in range(S):
        for b in range(B):
            rows = masks[s, b]
            y = Ys[s, b, rows]
            if (task == "svc" and len(np.unique(y)) < 2) or rows.sum() < ml.folds:
                continue  # a constant model, set by the caller
            est = SVC(kernel="rbf", tol=ml.tol) if task == "svc" else SVR(kernel="rbf", tol=ml.tol)
            model, p = _sklearn_search(est, param_grid, Xs[s, rows], y, folds[s, rows])
            pred[s, b] = model.predict(Xs[s])
            best[s, b] = _grid_index(task, grid, p)


def fit_models(
    task: str,
    X: np.ndarray,
    Y: np.ndarray,
    masks: np.ndarray,
    folds: np.ndarray,
    ml: MLConfig,
    backend: str | None = None,
    mesh=None,
) -> tuple[SVMModel, np.ndarray, float]:
    """The B models of one training set, to keep (predictors.py), fitted as in
    ``fit_curve_point``.

    Args:
      X: (N, D); Y: (B, N); masks: (B, N) training rows of each model; folds: (N,) as
        ``grouped_folds`` gives.
      mesh: devices the grid's gammas are split over (kernels/sharding.py; None: one).

    Returns:
      (model, best (B, 3) grid indices, seconds). The model's decision is > 0 for class 1
      (SVC), its output the target in its own units (SVR).
    """
    if task not in TASKS:
        raise ValueError(f"task must be one of {TASKS}, got {task!r}")
    backend = backend or ml.backend
    masks = np.asarray(masks, bool)
    B, N = masks.shape
    rows = masks.any(0)
    mean, std = _moments(np.asarray(X, np.float64), rows)
    Z = np.nan_to_num((np.asarray(X, np.float64)[rows] - mean) / std)
    Yr, mr, fr = np.asarray(Y, np.float64)[:, rows], masks[:, rows], np.maximum(folds[rows], 0)
    if task == "svr":
        moments = [_moments(Yr[b], mr[b]) for b in range(B)]
        y_mean = np.array([m for m, _ in moments])
        y_std = np.array([s for _, s in moments])
    else:
        y_mean, y_std = np.zeros(B), np.ones(B)
    Yn = np.nan_to_num((Yr - y_mean[:, None]) / y_std[:, None])
    grid = _grid(task, ml)
    coef = np.zeros((B, len(Z)))
    bias = np.zeros(B)
    gamma = np.full(B, grid["gammas"][0], np.float64)
    best = np.full((B, 3), -1, np.int32)
    const = constant_models(task, Yn, mr, ml.folds)
    if task == "svc":  # the decision's sign is the class; an SVR's bias 0 is the mean
        bias[const >= 0] = np.where(const[const >= 0] == 1, 1.0, -1.0)
    fit = np.flatnonzero(const < 0)
    t0 = time.perf_counter()
    if len(fit) and backend == "jax":
        from kernels import grid_search_cv

        res = grid_search_cv(Z, Yn[fit].astype(np.int32 if task == "svc" else np.float32),
                             task=task, mask=mr[fit], folds=fr, n_splits=ml.folds,
                             tol=ml.tol, solver=ml.solver, mesh=mesh, **grid)  # fmt: skip
        dual, rho = np.asarray(res.dual_coef)[:, 0], np.asarray(res.rho)[:, 0]
        # kernels' SVC decision is > 0 for the pair's first class (0): flip it.
        sign = -1.0 if task == "svc" else 1.0
        coef[fit], bias[fit] = sign * dual, -sign * rho
        gamma[fit] = np.asarray(res.best_gamma)
        best[fit] = np.asarray(res.best_index)
    elif len(fit) and backend == "sklearn":
        from sklearn.svm import SVC, SVR

        param_grid = _sklearn_grid(task, grid)
        for b in fit:
            idx = np.flatnonzero(mr[b])
            est = SVC(kernel="rbf", tol=ml.tol) if task == "svc" else SVR(kernel="rbf", tol=ml.tol)
            with _quiet_sklearn():
                m, p = _sklearn_search(est, param_grid, Z[idx], Yn[b, idx], fr[idx])
            coef[b, idx[m.support_]] = m.dual_coef_[0]
            bias[b] = m.intercept_[0]
            gamma[b] = p["gamma"]
            best[b] = _grid_index(task, grid, p)
    elif len(fit):
        raise ValueError(f"backend must be 'jax' or 'sklearn', got {backend!r}")
    seconds = time.perf_counter() - t0
    keep = np.abs(coef).max(0) > 0  # support vectors of any output
    if not keep.any():
        keep[:1] = True
    f32 = partial(np.asarray, dtype=np.float32)
    model = SVMModel(
        x_mean=f32(mean), x_scale=f32(std), support=f32(Z[keep]), coef=f32(coef[:, keep]),
        bias=f32(bias), gamma=f32(gamma), y_mean=f32(y_mean), y_scale=f32(y_std),
    )  # fmt: skip
    return model, best, seconds
