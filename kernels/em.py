"""EM of diagonal Gaussians with k chosen by cross-validation, as Weka's ``EM`` does it.

The paper clustered its discrete encodings with Weka's EM (footnote 4). Weka's EM, read
from Weka 3.6's ``EM.java`` (numeric attributes, ``-N -1``):

- **Model.** K clusters, each an independent normal per attribute, and priors.
- **Start.** The best (lowest squared error) of 10 k-means runs; each cluster's mean, its
  members' standard deviation per attribute and its share of the points.
- **Iterations.** E step (posteriors), then stop once the mean log-likelihood per
  instance rose by less than 1e-6, else M step (priors, weighted means and variances); at
  most ``max_iter`` (100). A standard deviation at or below ``min_std`` (1e-6) becomes the
  attribute's standard deviation over the whole data, and ``min_std`` if that is no larger
  (so a cluster of identical values does not collapse to a point mass).
- **k by cross-validation.** From k = 1 up: the mean held-out log-likelihood per instance
  over 10 folds (fewer than 10 points: one fold a point); k grows while that strictly
  increases, and the answer is the last k that increased it. The final model is fitted
  with that k on all points.

Departures, named: the k-means starts are k-means++ (``kernels.kmeans``) on the data
normalized to [0, 1] per attribute (Weka's SimpleKMeans draws random instances, and
measures distances normalized the same way); the folds are a random permutation from the
key (Weka shuffles with its own ``java.util.Random``); ``kmax`` bounds the search (Weka has
none). Everything works on a buffer of ``kmax`` components with an ``active`` mask, so k is
traced: one compilation serves every k, and the 10 folds of one k run as one vmapped batch.

``em`` computes in float64 (``jax.enable_x64`` around the call), as Weka does in Java's
double: held-out points outside a training fold's range score about -1e13 under a 1e-6
deviation, and in float32 the differences between one k and the next, a few nats, vanish
below that term's rounding (measured on Stage I's compact vectors: float32 stopped at
k = 1 on 5 of 10 data sets, docs/stage1-findings.md).
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from kernels.checks import check_data
from kernels.kmeans import absolute_tol, kmeans_plusplus, lloyd
from kernels.precision import matmul

_LOG_SQRT_2PI = 0.5 * np.log(2.0 * np.pi)
_CONVERGED = 1e-6  # Weka's: stop when the mean log-likelihood rose by less


class EMResult(NamedTuple):
    """A mixture of diagonal Gaussians in a buffer of kmax components.

    Fields:
      means: (kmax, D); stds: (kmax, D); priors: (kmax,) (0 where inactive).
      active: (kmax,) bool, the first ``n_clusters`` slots.
      labels: (N,) int32 most probable component of each point.
      n_clusters: () int32.
      loglik: () mean log-likelihood per (weighted) point of the fitted data.
      n_iter: () int32 EM iterations run.
      cv_loglik: (kmax,) mean held-out log-likelihood per point of each k tried (k = i + 1
        in slot i; NaN where not tried); filled in by ``em``.
    """

    means: Array
    stds: Array
    priors: Array
    active: Array
    labels: Array
    n_clusters: Array
    loglik: Array
    n_iter: Array
    cv_loglik: Array


def log_density(X: Array, means: Array, stds: Array, priors: Array, active: Array) -> Array:
    """(N, kmax) log prior + log density of each point under each component (-inf where
    inactive)."""
    z = (X[:, None, :] - means[None]) / stds[None]
    logp = (-0.5 * z**2 - _LOG_SQRT_2PI - jnp.log(stds)[None]).sum(-1)
    return jnp.where(active[None], logp + jnp.log(jnp.where(active, priors, 1.0))[None], -jnp.inf)


def _floored(std: Array, whole: Array, min_std: float) -> Array:
    """Weka's floor: at or below min_std, the whole data's deviation, then min_std."""
    std = jnp.where(std <= min_std, whole[None], std)
    return jnp.where(std <= min_std, min_std, std)


@partial(jax.jit, static_argnames=("kmax", "max_iter", "n_kmeans"))
def _fit(
    X: Array,
    w: Array,
    k: Array,
    key: Array,
    *,
    kmax: int,
    max_iter: int = 100,
    min_std: float = 1e-6,
    n_kmeans: int = 10,
) -> EMResult:
    """EM with k (traced, 1 <= k <= kmax) components on the points of weight w > 0."""
    n, dim = X.shape
    active = jnp.arange(kmax) < k
    total = jnp.maximum(w.sum(), 1e-30)
    mean_all = (w[:, None] * X).sum(0) / total
    whole = jnp.sqrt((w[:, None] * (X - mean_all) ** 2).sum(0) / total)
    valid = (w > 0)[:, None]
    lo = jnp.where(valid, X, jnp.inf).min(0)
    width = jnp.where(valid, X, -jnp.inf).max(0) - lo
    Xn = jnp.where(width > 0, (X - lo) / jnp.where(width > 0, width, 1.0), 0.0)
    tol = absolute_tol(Xn, w, 1e-4)

    def kmeans_start(key):
        sol = lloyd(Xn, w, kmeans_plusplus(Xn, kmax, key, w), 300, tol, active)
        return sol.labels, sol.inertia

    labels, inertia = jax.vmap(kmeans_start)(jax.random.split(key, n_kmeans))
    labels = labels[jnp.argmin(inertia)]

    def m_step(resp):
        r = resp * w[:, None]  # (N, kmax)
        mass = r.sum(0)
        s1 = matmul(r.T, X)
        s2 = matmul(r.T, X * X)
        safe = jnp.where(mass > 0, mass, 1.0)[:, None]
        means = s1 / safe
        std = jnp.sqrt(jnp.maximum((s2 - s1 * s1 / safe) / safe, 0.0))
        std = _floored(std, whole, min_std)
        # Weka: a component without mass gets an enormous deviation (it takes no point).
        std = jnp.where(mass[:, None] > 0, std, jnp.finfo(X.dtype).max ** 0.25)
        priors = jnp.where(active, mass, 0.0) / total
        return means, std, priors

    means, stds, priors = m_step(jax.nn.one_hot(labels, kmax, dtype=X.dtype))

    def e_step(means, stds, priors):
        logp = log_density(X, means, stds, priors, active)
        lse = jax.nn.logsumexp(logp, axis=1)
        return jnp.exp(logp - lse[:, None]), (w * lse).sum() / total

    def cond(c):
        return ~c[5] & (c[4] < max_iter)

    def body(c):
        means, stds, priors, old, it, _ = c
        resp, ll = e_step(means, stds, priors)
        stop = (it > 0) & (ll - old < _CONVERGED)
        new = m_step(resp)
        means, stds, priors = jax.tree_util.tree_map(
            lambda a, b: jnp.where(stop, a, b), (means, stds, priors), new
        )
        return means, stds, priors, ll, it + 1, stop

    init = (means, stds, priors, jnp.asarray(0.0, X.dtype), jnp.int32(0), jnp.bool_(False))
    means, stds, priors, ll, it, _ = jax.lax.while_loop(cond, body, init)
    logp = log_density(X, means, stds, priors, active)
    return EMResult(
        means=means,
        stds=stds,
        priors=priors,
        active=active,
        labels=jnp.argmax(logp, axis=1).astype(jnp.int32),
        n_clusters=jnp.asarray(k, jnp.int32),
        loglik=ll,
        n_iter=it,
        cv_loglik=jnp.full(kmax, jnp.nan, X.dtype),
    )


@partial(jax.jit, static_argnames=("kmax", "folds", "max_iter", "n_kmeans"))
def cv_fit(
    X: Array,
    w: Array,
    k: Array,
    key: Array,
    *,
    kmax: int,
    folds: int = 10,
    max_iter: int = 100,
    min_std: float = 1e-6,
    n_kmeans: int = 10,
) -> tuple[Array, EMResult]:
    """EM with k components, cross-validated and fitted: (() the mean over ``folds`` folds
    of the held-out mean log-likelihood per point, each fold fitted on the others as one
    vmapped batch; the fit on all points). One compilation per data shape serves every k
    (the full fit rides along: one function to compile instead of two)."""
    n = X.shape[0]
    perm_key, fit_key, full_key = jax.random.split(key, 3)
    fold = (
        jnp.zeros(n, jnp.int32)
        .at[jax.random.permutation(perm_key, n)]
        .set(jnp.arange(n, dtype=jnp.int32) % folds)
    )
    opts = {"kmax": kmax, "max_iter": max_iter, "min_std": min_std, "n_kmeans": n_kmeans}

    def one(f):
        train = jnp.where(fold != f, w, 0.0)
        test = jnp.where(fold == f, w, 0.0)
        m = _fit(X, train, k, fit_key, **opts)
        lse = jax.nn.logsumexp(log_density(X, m.means, m.stds, m.priors, m.active), axis=1)
        return (test * lse).sum() / jnp.maximum(test.sum(), 1e-30)

    return jax.vmap(one)(jnp.arange(folds)).mean(), _fit(X, w, k, full_key, **opts)


def em(
    X,
    key: Array,
    *,
    n_clusters: int | None = None,
    kmax: int = 20,
    weights=None,
    max_iter: int = 100,
    min_std: float = 1e-6,
    n_kmeans: int = 10,
) -> EMResult:
    """EM of one dataset (module docstring): k by cross-validation, or ``n_clusters``.

    Args:
      X: (N, D) finite data; key: PRNG key (the same key, the same result).
      n_clusters: None (Weka's -N -1: k by 10-fold cross-validation, at most kmax) or k.
      kmax: the buffer size and the largest k tried (static).
      weights: (N,) >= 0 or None (all ones).
      max_iter: EM iterations at most (Weka's -I); min_std: Weka's -M; n_kmeans: the
        k-means starts of each fit.
    Returns:
      EMResult (``cv_loglik`` holds every k tried).
    """
    check_data(X, weights)
    with jax.enable_x64(True):
        return _em(X, key, n_clusters, kmax, weights, max_iter, min_std, n_kmeans)


def _em(X, key, n_clusters, kmax, weights, max_iter, min_std, n_kmeans) -> EMResult:
    """``em`` in float64 (its docstring)."""
    X = jnp.asarray(X, jnp.float64)
    n = X.shape[0]
    w = jnp.ones(n, X.dtype) if weights is None else jnp.asarray(weights, X.dtype)
    if n_clusters is not None and not 1 <= n_clusters <= kmax:
        raise ValueError(f"need 1 <= n_clusters <= kmax, got {n_clusters} and {kmax}")
    opts = {"kmax": kmax, "max_iter": max_iter, "min_std": min_std, "n_kmeans": n_kmeans}
    scores = np.full(kmax, np.nan)
    if n_clusters is not None:
        return _fit(X, w, jnp.int32(n_clusters), key, **opts)._replace(
            cv_loglik=jnp.asarray(scores, X.dtype)
        )
    folds = min(10, int((np.asarray(w) > 0).sum()))
    best, res = -np.inf, None
    for k in range(1, kmax + 1):
        score, fit = cv_fit(X, w, jnp.int32(k), key, folds=folds, **opts)
        scores[k - 1] = score = float(score)
        if res is not None and not score > best:
            break
        best, res = score, fit
    return res._replace(cv_loglik=jnp.asarray(scores, X.dtype))
