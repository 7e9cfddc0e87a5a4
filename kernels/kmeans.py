"""Weighted k-means with k-means++ seeding, in fixed shapes (jit once per (N, D, k)).

Lloyd's algorithm (assign every point to its nearest centre, move every centre to the mean
of its points) from k-means++ seeds (Arthur & Vassilvitskii, 2007, with scikit-learn's
greedy variant: 2 + log k candidates per new centre, the one that lowers the potential
most wins), until the centres move less than ``tol`` (relative to the data's mean
per-feature variance, scikit-learn's convention) or ``max_iter``. A cluster left empty is
reseeded at the point farthest from its centre, as scikit-learn does.

Weights: every point has a weight >= 0 and weight 0 takes a point out of the problem
altogether; X-means runs its local 2-means splits this way, over one fixed-size array.
Restarts (``n_init``) run under ``jax.vmap`` over keys; the lowest inertia wins.
"""

from __future__ import annotations

import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from kernels.checks import checked
from kernels.precision import matmul


class KMeansResult(NamedTuple):
    """A k-means solution.

    Fields:
      centers: (k, D) cluster centres.
      labels: (N,) int32 index of each point's centre (points of weight 0 included).
      inertia: () weighted sum of squared distances of points to their centres.
      n_iter: () int32 Lloyd iterations run.
    """

    centers: Array
    labels: Array
    inertia: Array
    n_iter: Array


def sq_distances(X: Array, C: Array) -> Array:
    """(N, k) squared Euclidean distances, clipped at 0 (the expansion can round below)."""
    d = (X * X).sum(1)[:, None] - 2.0 * matmul(X, C.T) + (C * C).sum(1)[None, :]
    return jnp.maximum(d, 0.0)


def seeding_uniforms(key: Array, k: int) -> Array:
    """(k, trials) uniform draws that drive ``kmeans_plusplus`` (row 0: the first centre),
    exposed so that a reference implementation can replay the same seeding."""
    return jax.random.uniform(key, (k, 2 + int(math.log(k))))


def draw(weights: Array, u: Array) -> Array:
    """Indices drawn with probability proportional to ``weights`` (N,) >= 0 by inverse CDF
    at the uniforms ``u``; all-zero weights draw uniformly."""
    n = weights.shape[0]
    total = weights.sum()
    w = jnp.where(total > 0, weights, jnp.ones_like(weights))
    cdf = jnp.cumsum(w)
    idx = jnp.searchsorted(cdf, u * cdf[-1], side="right")
    return jnp.clip(idx, 0, n - 1).astype(jnp.int32)


def kmeans_plusplus(X: Array, k: int, key: Array, weights: Array | None = None) -> Array:
    """(k, D) greedy k-means++ seeds: the first centre drawn by weight, each next one the
    best (lowest potential) of 2 + floor(ln k) candidates drawn with probability
    proportional to weight x squared distance to the nearest centre so far."""
    n = X.shape[0]
    w = jnp.ones(n, X.dtype) if weights is None else weights.astype(X.dtype)
    u = seeding_uniforms(key, k)
    first = draw(w, u[0, :1])[0]
    centers = jnp.zeros((k, X.shape[1]), X.dtype).at[0].set(X[first])
    closest = sq_distances(X, X[first][None])[:, 0]

    def add(i, carry):
        centers, closest = carry
        cand = draw(w * closest, u[i])
        new_closest = jnp.minimum(closest[None, :], sq_distances(X, X[cand]).T)  # (trials, N)
        best = jnp.argmin((new_closest * w[None, :]).sum(1))
        return centers.at[i].set(X[cand[best]]), new_closest[best]

    centers, _ = jax.lax.fori_loop(1, k, add, (centers, closest))
    return centers


def lloyd(
    X: Array, w: Array, centers: Array, max_iter: int, tol: Array, active: Array | None = None
) -> KMeansResult:
    """Lloyd iterations from ``centers`` (k, D); only ``active`` (k,) centres take points
    (inactive ones are carried unchanged: X-means keeps its free slots this way)."""
    k = centers.shape[0]
    active = jnp.ones(k, bool) if active is None else active

    def assign(centers):
        d = jnp.where(active[None, :], sq_distances(X, centers), jnp.inf)
        return d, jnp.argmin(d, axis=1).astype(jnp.int32)

    def update(centers):
        d, labels = assign(centers)
        onehot = jax.nn.one_hot(labels, k, dtype=X.dtype) * w[:, None]  # (N, k)
        mass = onehot.sum(0)
        means = matmul(onehot.T, X) / jnp.maximum(mass, 1e-30)[:, None]
        means = jnp.where(active[:, None], means, centers)
        # Empty clusters take the points farthest from their own centres, one each.
        empty = (mass <= 0) & active

        def reseed(means):
            far = jnp.where(w > 0, jnp.take_along_axis(d, labels[:, None], 1)[:, 0], -1.0)
            kk = min(k, X.shape[0])
            _, order = jax.lax.top_k(far, kk)
            rank = jnp.cumsum(empty) - 1
            return jnp.where(empty[:, None], X[order[jnp.clip(rank, 0, kk - 1)]], means)

        # A top-k over all N points on every iteration, seldom needed: skip it when no
        # cluster is empty (under vmap both branches run; what it saves:
        # docs/measured-choices.md, "Kernels").
        return jax.lax.cond(empty.any(), reseed, lambda m: m, means)

    def cond(carry):
        _, shift, it = carry
        return (it < max_iter) & (shift > tol)

    def body(carry):
        centers, _, it = carry
        new = update(centers)
        return new, ((new - centers) ** 2).sum(), it + 1

    centers, _, it = jax.lax.while_loop(
        cond, body, (centers, jnp.asarray(jnp.inf, X.dtype), jnp.int32(0))
    )
    d, labels = assign(centers)
    inertia = (w * jnp.take_along_axis(d, labels[:, None], 1)[:, 0]).sum()
    return KMeansResult(centers, labels, inertia, it)


def absolute_tol(X: Array, w: Array, tol: float) -> Array:
    """scikit-learn's tolerance: ``tol`` x the mean per-feature (weighted) variance."""
    total = jnp.maximum(w.sum(), 1e-30)
    mean = (w[:, None] * X).sum(0) / total
    return tol * ((w[:, None] * (X - mean) ** 2).sum(0) / total).mean()


@partial(jax.jit, static_argnames=("k", "n_init", "max_iter"))
def _kmeans(
    X: Array,
    k: int,
    key: Array,
    *,
    weights: Array | None = None,
    n_init: int = 1,
    max_iter: int = 300,
    tol: float = 1e-4,
) -> KMeansResult:
    """k-means of one dataset: the best of ``n_init`` seeded restarts.

    Args:
      X: (N, D) data, finite (validate before: inside jit nothing can raise).
      k: clusters (static), 1 <= k; k > number of weighted points leaves duplicates.
      key: PRNG key; the same key gives the same result.
      weights: (N,) >= 0, or None for all ones; 0 removes a point.
      n_init: restarts (static), vmapped over split keys.
      max_iter: Lloyd iterations at most (static).
      tol: stop when the squared centre shift falls below tol x mean feature variance.

    Returns:
      KMeansResult of the restart with the lowest inertia.
    """
    X = jnp.asarray(X)
    w = jnp.ones(X.shape[0], X.dtype) if weights is None else jnp.asarray(weights, X.dtype)
    abs_tol = absolute_tol(X, w, tol)

    def one(key):
        return lloyd(X, w, kmeans_plusplus(X, k, key, w), max_iter, abs_tol)

    runs = jax.vmap(one)(jax.random.split(key, n_init))
    best = jnp.argmin(runs.inertia)
    return jax.tree_util.tree_map(lambda a: a[best], runs)


# The public entry point: the jitted function behind a check of X and weights.
kmeans = checked(_kmeans)
