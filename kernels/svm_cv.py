"""Cross-validated grid search for the SMO SVMs as one batched computation.

Stage II fits, per behaviour, an affordance classifier and effect regressors, each chosen by
K-fold cross-validation over a (C, gamma[, epsilon]) grid: thousands of small SVM problems
on the same object features. Here they are one jitted call:

- the kernel matrix depends only on gamma, so it is built once per gamma (``lax.map`` over
  the gammas bounds memory to a few N x N matrices at a time);
- every (label set, fold, C, epsilon) problem of one gamma shares that matrix and runs in
  ``jax.vmap`` of the SMO solver (on a CPU one C at a time: ``c_batch``); a fold is a mask,
  never a copy of the data;
- the score of each problem is taken on its held-out fold.

The score table has scikit-learn's ``GridSearchCV`` order (C, then gamma, then epsilon), and
ties go to the first grid point in that order, as scikit-learn's ``best_index_`` does. The
best point of each label set is refitted on all its samples.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.sharding import PartitionSpec

from kernels import sharding
from kernels.precision import matmul
from kernels.svm import SOLVERS, kernel_matrix, ovo_vote, pair_signs, smo_svc_ovo, smo_svr

TASKS = ("svc", "svr")
SCORINGS = {"svc": ("accuracy",), "svr": ("r2", "neg_mean_squared_error")}


class GridSearchResult(NamedTuple):
    """Scores, best parameters and refitted models of ``grid_search_cv``.

    B label sets (behaviours), grid sizes nC x nG x nE, K folds, N samples, P class pairs
    (P = 1 for SVR and binary SVC).

    Fields:
      scores: (B, nC, nG, nE, K) held-out score of each fold.
      mean_scores: (B, nC, nG, nE) mean over folds.
      best_index: (B, 3) int32 indices (C, gamma, epsilon) of the best mean score.
      best_C, best_gamma, best_epsilon: (B,) the best parameters.
      dual_coef: (B, P, N) refit on all samples: alpha_t y_t per class pair (SVC, y = +1 for
        the pair's first class) or alpha_t - alpha*_t (SVR); 0 off the support.
      rho: (B, P) the refit's libsvm rho: f(x) = sum_t dual_coef_t K(x_t, x) - rho.
    """

    scores: Array
    mean_scores: Array
    best_index: Array
    best_C: Array
    best_gamma: Array
    best_epsilon: Array
    dual_coef: Array
    rho: Array


def kfold_assignment(key: Array, n: int, n_splits: int) -> Array:
    """(n,) int32 fold of each sample: a random permutation dealt round-robin into folds
    (fold sizes differ by at most one)."""
    order = jax.random.permutation(key, n)
    return jnp.zeros(n, jnp.int32).at[order].set(jnp.arange(n, dtype=jnp.int32) % n_splits)


def stratified_assignment(key: Array, labels: Array, n_splits: int) -> Array:
    """(N,) int32 folds with each class spread evenly: samples sorted by class (randomly
    within a class) and dealt round-robin, so every class's count per fold differs by at
    most one between folds, as in scikit-learn's ``StratifiedKFold``."""
    n = labels.shape[0]
    order = jnp.lexsort((jax.random.uniform(key, (n,)), labels))
    return jnp.zeros(n, jnp.int32).at[order].set(jnp.arange(n, dtype=jnp.int32) % n_splits)


def _fit(K, y, C, eps, mask, task, n_classes, tol, max_iter, steps, solver):
    """(P, N) dual coefficients and (P,) rho of one problem on the samples in ``mask``."""
    if task == "svc":
        sol = smo_svc_ovo(
            K, y, C, n_classes, mask=mask, tol=tol, max_iter=max_iter, steps_per_loop=steps,
            solver=solver,
        )  # fmt: skip
        return sol.alpha * pair_signs(y, n_classes, K.dtype), sol.rho
    sol = smo_svr(K, y, C, eps, mask=mask, tol=tol, max_iter=max_iter, steps_per_loop=steps,
                  solver=solver)  # fmt: skip
    return sol.coef[None], sol.rho[None]


def _score(K, y, dual, rho, test, task, scoring, n_classes):
    """Score on the samples in ``test`` of the model (dual, rho) trained on the others."""
    f = matmul(dual, K) - rho[:, None]  # (P, N): K is symmetric, so row t is K(x_t, .)
    n_test = jnp.maximum(test.sum(), 1)
    if task == "svc":
        return jnp.where(test, ovo_vote(f, n_classes) == y, False).sum() / n_test
    err = jnp.where(test, (f[0] - y) ** 2, 0.0).sum()
    if scoring == "neg_mean_squared_error":
        return -err / n_test
    mean = jnp.where(test, y, 0.0).sum() / n_test
    tot = jnp.where(test, (y - mean) ** 2, 0.0).sum()
    return jnp.where(tot > 0, 1.0 - err / jnp.where(tot > 0, tot, 1.0), 0.0)


@partial(
    jax.jit,
    static_argnames=(
        "task", "kernel", "n_classes", "n_splits", "scoring", "max_iter", "steps_per_loop",
        "gamma_batch", "c_batch", "solver", "mesh",
    ),
)  # fmt: skip
def _grid_search(X, Y, folds, mask, Cs, gammas, epsilons, *, task, kernel, n_classes,
                 n_splits, scoring, tol, max_iter, steps_per_loop, gamma_batch,
                 c_batch, solver, mesh=None):  # fmt: skip
    B = Y.shape[0]
    nG = gammas.shape[0]
    nC, nE = Cs.shape[0], epsilons.shape[0]
    # Every (label set, fold, epsilon) problem of one C, flattened for one vmap.
    b, k, e = (a.ravel() for a in jnp.meshgrid(
        jnp.arange(B), jnp.arange(n_splits), jnp.arange(nE), indexing="ij"
    ))  # fmt: skip

    def one_gamma(X, Y, folds, mask, Cs, epsilons, g):
        K = kernel_matrix(kernel, X, X, g)

        def problem(bi, ki, ci, ei):
            y, fold, m = Y[bi], folds[bi], mask[bi]
            train = m & (fold != ki)
            dual, rho = _fit(
                K, y, Cs[ci], epsilons[ei], train, task, n_classes, tol, max_iter,
                steps_per_loop, solver,
            )  # fmt: skip
            return _score(K, y, dual, rho, m & (fold == ki), task, scoring, n_classes)

        def one_c(ci):
            return jax.vmap(problem, in_axes=(0, 0, None, 0))(b, k, ci, e)

        # c_batch Cs at a time in one vmap: (nC, B * K * nE) -> (B, K, nC, nE).
        s = jax.lax.map(one_c, jnp.arange(nC), batch_size=c_batch)
        return s.reshape(nC, B, n_splits, nE).transpose(1, 2, 0, 3)

    def some_gammas(X, Y, folds, mask, Cs, epsilons, gs):
        # gamma_batch gammas at a time in one vmap (their kernels side by side in memory).
        def one(g):
            return one_gamma(X, Y, folds, mask, Cs, epsilons, g)

        return jax.lax.map(one, gs, batch_size=gamma_batch)  # (len(gs), B, K, nC, nE)

    if mesh is None:
        scores = some_gammas(X, Y, folds, mask, Cs, epsilons, gammas)
    else:
        # The gammas split over the devices, each solving its own gammas' problems with
        # the data on every device: problems never talk to each other (no collective).
        # The grid is padded with copies of its last gamma, whose scores are dropped.
        size = -(-nG // mesh.size) * mesh.size
        gs = jnp.concatenate([gammas, jnp.repeat(gammas[-1:], size - nG)])
        row, whole = PartitionSpec(sharding.AXIS), PartitionSpec()
        scores = jax.shard_map(some_gammas, mesh=mesh, in_specs=(whole,) * 6 + (row,),
                               out_specs=row, check_vma=False)(
            X, Y, folds, mask, Cs, epsilons, gs)[:nG]  # fmt: skip
    scores = scores.transpose(1, 3, 0, 4, 2)  # (B, nC, nG, nE, K)
    mean = scores.mean(-1)
    flat = jnp.argmax(mean.reshape(B, -1), axis=1)  # first maximum: scikit-learn's tie rule
    best = jnp.stack(jnp.unravel_index(flat, mean.shape[1:]), axis=1).astype(jnp.int32)
    best_C, best_g, best_e = Cs[best[:, 0]], gammas[best[:, 1]], epsilons[best[:, 2]]

    def refit(y, m, C, g, eps):
        K = kernel_matrix(kernel, X, X, g)
        return _fit(K, y, C, eps, m, task, n_classes, tol, max_iter, steps_per_loop, solver)

    dual, rho = jax.vmap(refit)(Y, mask, best_C, best_g, best_e)
    return GridSearchResult(scores, mean, best, best_C, best_g, best_e, dual, rho)


def _check(X, Y, task, n_classes, n_splits, mask, scoring):
    if task not in TASKS:
        raise ValueError(f"task must be one of {TASKS}, got {task!r}")
    if scoring not in SCORINGS[task]:
        raise ValueError(f"scoring for {task} must be one of {SCORINGS[task]}, got {scoring!r}")
    if isinstance(n_splits, bool) or not isinstance(n_splits, int) or n_splits < 2:
        raise ValueError(f"n_splits must be an integer >= 2, got {n_splits!r}")
    if isinstance(X, jax.core.Tracer) or isinstance(Y, jax.core.Tracer):
        return
    x, y = np.asarray(X), np.asarray(Y)
    if x.ndim != 2 or x.shape[0] < 2:
        raise ValueError(f"X must have shape (N >= 2, D), got {x.shape}")
    if y.ndim not in (1, 2) or y.shape[-1] != x.shape[0]:
        raise ValueError(f"y must have shape (N,) or (B, N) with N = {x.shape[0]}, got {y.shape}")
    if not np.isfinite(x).all() or not np.isfinite(y).all():
        raise ValueError("X and y must not contain NaN or inf")
    rows = np.atleast_2d(y)
    m = np.ones(x.shape[0], bool) if mask is None else np.asarray(mask, bool)
    if m.shape not in ((x.shape[0],), rows.shape):
        raise ValueError(f"mask must have shape ({x.shape[0]},) or {rows.shape}, got {m.shape}")
    m = np.broadcast_to(m, rows.shape)
    if m.sum(1).min() < n_splits:
        raise ValueError(f"{int(m.sum(1).min())} samples cannot be split into {n_splits} folds")
    if task == "svc":
        for row, mr in zip(rows, m, strict=True):
            present = np.unique(row[mr])
            if not np.array_equal(present, np.round(present)) or present.min() < 0:
                raise ValueError("SVC labels must be class indices 0..n_classes-1")
            if present.max() >= n_classes:
                raise ValueError(f"label {int(present.max())} >= n_classes = {n_classes}")
            if len(present) < 2:
                raise ValueError(
                    f"The number of classes has to be greater than one; got {len(present)} class"
                )


def grid_search_cv(
    X,
    y,
    *,
    task: str = "svc",
    Cs=(1.0,),
    gammas=(1.0,),
    epsilons=(0.1,),
    kernel: str = "rbf",
    n_classes: int = 2,
    n_splits: int = 5,
    key: Array | None = None,
    folds=None,
    mask=None,
    scoring: str | None = None,
    tol: float = 1e-3,
    max_iter: int = 100000,
    steps_per_loop: int | None = None,
    gamma_batch: int | None = None,
    c_batch: int | None = None,
    solver: str = "xla",
    mesh=None,
) -> GridSearchResult:
    """K-fold cross-validated grid search of C-SVC or epsilon-SVR, batched over label sets,
    folds and the grid; then a refit at the best point of each label set.

    Args:
      X: (N, D) features, shared by all label sets.
      y: (N,) or (B, N): SVC class indices in 0..n_classes-1, or SVR targets; B label sets
        (the behaviours of Stage II) are searched at once.
      task: "svc" or "svr".
      Cs, gammas, epsilons: the grid (epsilons only matter for SVR; gammas are ignored by
        the linear kernel). Traced: new values of the same sizes do not recompile.
      kernel: "rbf" or "linear".
      n_classes: SVC classes (static); one-vs-one for more than 2.
      n_splits: folds K (static).
      key: PRNG key for the fold assignment (stratified by class for SVC); default key 0.
      folds: (N,) or (B, N) int fold of each sample, overriding ``key`` (to reproduce a
        split made elsewhere, scikit-learn's say).
      mask: (N,) or (B, N) bool samples in the problem (default all), shared by the label
        sets or one per label set: growing datasets, or the training subsets of a
        learning curve, at one shape.
      scoring: "accuracy" (SVC, the default), "r2" (SVR default, scikit-learn's
        ``SVR.score``) or "neg_mean_squared_error".
      tol, max_iter: SMO stopping tolerance and iteration cap per problem.
      steps_per_loop: SMO steps per while-loop iteration (kernels/svm.py; None: the
        backend's default). The scores do not depend on it.
      gamma_batch: how many gammas are solved together in one vmap (the others follow in
        sequence). Every problem of a vmapped while loop runs until its slowest is done, so
        on a CPU, where those idle steps cost arithmetic, one gamma at a time is the
        cheapest; on a GPU, where a step costs its launches more than its arithmetic, all
        at once should be (docs/measured-choices.md, "Kernels"). The default None chooses
        so. Memory: gamma_batch kernels of N x N.
      c_batch: how many Cs of a gamma are solved together in one vmap, for the same
        reason: a large C takes many more SMO steps than a small one, so on a CPU one C at
        a time does much less arithmetic than all together; on a GPU all together runs
        fewer steps in sequence (docs/measured-choices.md, "Kernels"). The default None: 1
        on a CPU, all elsewhere.
      solver: the SMO loop, "xla" (a while loop) or "pallas" (kernels/svm_pallas.py: one
        GPU program per problem, the loop inside it, so that a finished problem stops
        costing; at most svm_pallas.MAX_N samples, 2 N for SVR). The same steps and
        scores; on a CPU "pallas" runs interpreted (slow: for tests).
      mesh: None (JAX's default device), or a mesh of devices (kernels/sharding.py) over
        which the gammas are split: each device solves every problem of its gammas (the
        data on every device), with the same arithmetic as one device does.

    Returns:
      GridSearchResult (see there); with y of shape (N,), B = 1.
    """
    scoring = scoring or SCORINGS.get(task, ("accuracy",))[0]
    _check(X, y, task, n_classes, n_splits, mask, scoring)
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    X = jnp.asarray(X, jnp.float32)
    Y = jnp.atleast_2d(jnp.asarray(y, jnp.int32 if task == "svc" else jnp.float32))
    n = X.shape[0]
    mask = jnp.broadcast_to(jnp.ones(n, bool) if mask is None else jnp.asarray(mask, bool), Y.shape)
    if folds is None:
        key = jax.random.key(0) if key is None else key
        keys = jax.random.split(key, Y.shape[0])
        if task == "svc":
            # Samples outside the mask sort last (label n_classes) and so never unbalance
            # the folds of the samples inside it.
            labels = jnp.where(mask, Y, n_classes)
            folds = jax.vmap(stratified_assignment, (0, 0, None))(keys, labels, n_splits)
        else:
            folds = jax.vmap(kfold_assignment, (0, None, None))(keys, n, n_splits)
    folds = jnp.broadcast_to(jnp.asarray(folds, jnp.int32), Y.shape)
    return _grid_search(
        X,
        Y,
        folds,
        mask,
        jnp.asarray(Cs, jnp.float32),
        jnp.asarray(gammas, jnp.float32),
        jnp.asarray(epsilons, jnp.float32),
        task=task,
        kernel=kernel,
        n_classes=n_classes,
        n_splits=n_splits,
        scoring=scoring,
        tol=tol,
        max_iter=max_iter,
        steps_per_loop=steps_per_loop,
        gamma_batch=_map_batch("gamma_batch", gamma_batch, int(np.prod(np.shape(gammas)))),
        c_batch=_map_batch("c_batch", c_batch, int(np.prod(np.shape(Cs)))),
        solver=solver,
        mesh=mesh if sharding.split(mesh) else None,
    )


def _map_batch(name: str, batch: int | None, n: int) -> int | None:
    """The lax.map batch size over n grid values (None: one at a time); the default, None,
    is one at a time on a CPU and all at once elsewhere."""
    if batch is None:
        return None if jax.default_backend() == "cpu" else n
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise ValueError(f"{name} must be an integer >= 1 or None, got {batch!r}")
    return None if batch == 1 else min(batch, n)


def cv_predict(result: GridSearchResult, X_train, X_new, *, task: str = "svc",
               kernel: str = "rbf", n_classes: int = 2) -> Array:  # fmt: skip
    """(B, M) predictions of the refitted models for X_new (M, D): classes for SVC, targets
    for SVR. X_train (N, D) is the X given to ``grid_search_cv``."""
    Xt = jnp.asarray(X_train, jnp.float32)
    Xn = jnp.asarray(X_new, jnp.float32)

    def one(dual, rho, g):
        f = matmul(dual, kernel_matrix(kernel, Xt, Xn, g)) - rho[:, None]  # (P, M)
        return ovo_vote(f, n_classes) if task == "svc" else f[0]

    return jax.vmap(one)(result.dual_coef, result.rho, result.best_gamma)
