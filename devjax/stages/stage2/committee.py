"""The learners of an active-exploration round (stages/stage2/active.py): one primitive's
affordance detector or effect predictor, with a bootstrap committee beside it.

A ``Committee`` is M = 1 + ``members`` models of T targets on one primitive's rows: member
0 fitted on all of them (the learner whose test error the study reports), the others on
bootstrap resamples (kernels/acquisition.py ``bootstrap_counts``, the counts as per-sample
C: all members are one vmapped SMO call). Every member of a target shares its (C, gamma,
epsilon), chosen by the same grouped cross-validation as Stage II's learners (learners.py:
standardised inputs and targets, objects dealt to folds, ties to the first grid point)
when the caller asks (``choose``), else the last choice. Constant models as learners.py
makes them: a target of one class, or of fewer rows than folds, is that class (or its
mean); a member whose resample holds one class votes that class.

Shapes are padded to geometric sizes (``bucket``), so that a growing dataset compiles a
handful of programs, not one a round.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from devjax.stages.config import MLConfig
from devjax.stages.learners import constant_models, grouped_folds
from kernels.acquisition import bootstrap_counts
from kernels.svm import rbf_kernel, smo_svc, smo_svr

BUCKET = 32  # rows: the smallest padded size


def bucket(n: int, size: int = BUCKET) -> int:
    """The padded size of n rows: the least of ``size`` x 2^k and ``size`` x 1.5 x 2^k that
    holds them. Geometric, so that a dataset growing by a batch a round compiles a new
    program every few rounds, not every round (on a card each compile of the CV grid is
    seconds: docs/active-exploration.md); at most 1.5x the rows, 2.25x their kernel."""
    size = max(int(size), 1)
    while size < n:
        half = size // 2
        size = size + half if half and size + half >= n else 2 * size
    return size


class Choice(NamedTuple):
    """Hyper-parameters chosen by CV for T targets: C, gamma, epsilon (T,) float32, and
    the rows there were when they were chosen."""

    C: np.ndarray
    gamma: np.ndarray
    epsilon: np.ndarray
    rows: int


class Committee(NamedTuple):
    """M members of T targets on one primitive's rows (numpy).

    Fields:
      task: ``svc`` (one target, decision > 0 for success) or ``svr``.
      x_mean, x_scale: (D,) the inputs' standardisation; support: (N, D) the standardised
        training rows (padding rows zero).
      coef: (M, T, N) dual coefficients (alpha y for SVC, alpha - alpha* for SVR); rho: (M, T).
      gamma: (T,); y_mean, y_scale: (T,) the targets' standardisation (SVC: 0, 1).
      constant: (M, T) the member's constant output in standardised units where it is one
        (NaN where it is fitted).
      choice: the hyper-parameters the members were fitted at.
    """

    task: str
    x_mean: np.ndarray
    x_scale: np.ndarray
    support: np.ndarray
    coef: np.ndarray
    rho: np.ndarray
    gamma: np.ndarray
    y_mean: np.ndarray
    y_scale: np.ndarray
    constant: np.ndarray
    choice: Choice

    def predict(self, X: np.ndarray) -> np.ndarray:
        """(M, T, K) every member's output for inputs X (K, D): the SVC decision, or the
        SVR's prediction in the targets' units."""
        X = np.asarray(X, np.float32)
        k = len(X)
        Z = np.zeros((bucket(k, 1024), X.shape[1]), np.float32)
        Z[:k] = np.nan_to_num((X - self.x_mean) / self.x_scale)
        out = np.asarray(_outputs(jnp.asarray(Z), jnp.asarray(self.support),
                                  jnp.asarray(self.coef), jnp.asarray(self.rho),
                                  jnp.asarray(self.gamma)))[:, :, :k]  # fmt: skip
        out = np.where(np.isnan(self.constant)[..., None], out, self.constant[..., None])
        return out * self.y_scale[None, :, None] + self.y_mean[None, :, None]


@jax.jit
def _outputs(Z, support, coef, rho, gamma):
    """(M, T, K): sum_t coef K(z, x_t) - rho for each member and target."""

    def target(c, r, g):  # c (M, N), r (M,)
        return c @ rbf_kernel(Z, support, g).T - r[:, None]

    return jax.vmap(target, in_axes=(1, 1, 0), out_axes=1)(coef, rho, gamma)


@partial(jax.jit, static_argnames=("task",))
def _fit_members(Z, Y, mask, weights, C, gamma, epsilon, tol, *, task):
    """(coef (M, T, N), rho (M, T)): every member (weights (M, N)) of every target (Y, mask
    (T, N); C, gamma, epsilon (T,)) on the standardised rows Z (N, D)."""

    def target(y, m, c, g, e):
        K = rbf_kernel(Z, Z, g)

        def member(w):
            rows = m & (w > 0)
            if task == "svc":
                sol = smo_svc(K, y, c * w, mask=rows, tol=tol)
                return sol.alpha * y, sol.rho
            sol = smo_svr(K, y, c * w, e, mask=rows, tol=tol)
            return sol.coef, sol.rho

        return jax.vmap(member)(weights)

    coef, rho = jax.vmap(target, out_axes=(1, 1))(Y, mask, C, gamma, epsilon)
    return coef, rho


def _cv_choice(task: str, Z, Y, mask, folds, fit, ml: MLConfig, rows: int) -> Choice:
    """The grid point of best grouped-CV score of each target in ``fit`` (the others: the
    first grid point, their models constant)."""
    from kernels import grid_search_cv

    eps = ml.epsilons if task == "svr" else (0.1,)
    T = len(Y)
    C = np.full(T, ml.Cs[0], np.float32)
    gamma = np.full(T, ml.gammas[0], np.float32)
    epsilon = np.full(T, eps[0], np.float32)
    if len(fit):
        y = Y[fit].astype(np.int32) if task == "svc" else Y[fit]
        res = grid_search_cv(Z, y, task=task, Cs=ml.Cs, gammas=ml.gammas, epsilons=eps,
                             n_splits=ml.folds, folds=folds, mask=mask[fit], tol=ml.tol,
                             solver=ml.solver)  # fmt: skip
        C[fit] = np.asarray(res.best_C)
        gamma[fit] = np.asarray(res.best_gamma)
        epsilon[fit] = np.asarray(res.best_epsilon)
    return Choice(C, gamma, epsilon, rows)


def fit_committee(
    task: str,
    X: np.ndarray,
    Y: np.ndarray,
    measured: np.ndarray,
    groups: np.ndarray,
    members: int,
    key: jax.Array,
    ml: MLConfig,
    choice: Choice | None = None,
) -> Committee:
    """The committee of one primitive's rows.

    Args:
      task: ``svc`` (Y (1, N) in {0, 1}) or ``svr`` (Y (T, N) targets).
      X: (N, D) inputs; measured: (T, N) bool, which targets each row has; groups: (N,)
        each row's object (the CV's folds deal objects).
      members: bootstrap members besides the model of all rows; key: their resamples.
      choice: the hyper-parameters to fit at (None: choose them by CV now).
    """
    X = np.asarray(X, np.float64)
    Y = np.asarray(Y, np.float64)
    T, n = Y.shape
    mean = X.mean(0)
    std = X.std(0)
    std = np.where(std > 1e-12, std, 1.0)
    size = bucket(n)
    Z = np.zeros((size, X.shape[1]), np.float32)
    Z[:n] = np.nan_to_num((X - mean) / std)
    mask = np.zeros((T, size), bool)
    mask[:, :n] = measured
    y_mean, y_scale = np.zeros(T), np.ones(T)
    if task == "svr":
        for t in range(T):
            if measured[t].any():
                y_mean[t] = Y[t, measured[t]].mean()
                s = Y[t, measured[t]].std()
                y_scale[t] = s if s > 1e-12 else 1.0
    Yn = np.zeros((T, size), np.float32)
    Yn[:, :n] = np.nan_to_num((Y - y_mean[:, None]) / y_scale[:, None])
    if task == "svc":
        Yn[:, :n] = np.where(Y > 0.5, 1.0, -1.0)
    # Stage II's learners' rule for a constant model (learners.py): its class 0/1 (a
    # decision of -1/+1 here) or 0 for regression; -1 where the target is fitted.
    c = constant_models(task, (Yn > 0).astype(int), mask, ml.folds)
    const = np.where(c < 0, np.nan, 2.0 * c - 1.0 if task == "svc" else 0.0)
    fit = np.flatnonzero(np.isnan(const))
    if choice is None:
        folds = np.zeros(size, np.int32)  # the objects dealt to folds in index order
        folds[:n] = np.maximum(grouped_folds(groups, np.unique(groups), ml.folds), 0)
        choice = _cv_choice(task, Z, Yn if task == "svr" else (Yn > 0), mask, folds, fit, ml, n)
    weights = np.zeros((1 + members, size), np.float32)
    weights[0, :n] = 1.0
    weights[1:] = np.asarray(bootstrap_counts(key, jnp.asarray(np.arange(size) < n), members))
    coef, rho = _fit_members(jnp.asarray(Z), jnp.asarray(Yn), jnp.asarray(mask),
                             jnp.asarray(weights), jnp.asarray(choice.C),
                             jnp.asarray(choice.gamma), jnp.asarray(choice.epsilon),
                             ml.tol, task=task)  # fmt: skip
    coef, rho = np.asarray(coef), np.asarray(rho)
    constant = np.broadcast_to(const, (1 + members, T)).copy()
    if task == "svc":
        # A member whose resample holds one class votes that class.
        drawn = (weights[:, None, :] > 0) & mask[None]  # (M, T, N)
        pos = (drawn & (Yn[None] > 0)).sum(-1)
        tot = drawn.sum(-1)
        one = np.where(pos == tot, 1.0, np.where(pos == 0, -1.0, np.nan))
        constant = np.where(np.isnan(constant), one, constant)
    return Committee(task, mean.astype(np.float32), std.astype(np.float32), Z, coef, rho,
                     choice.gamma, y_mean, y_scale, constant, choice)  # fmt: skip
