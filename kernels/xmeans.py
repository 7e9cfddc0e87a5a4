"""X-means (Pelleg & Moore, 2000): k-means that chooses k by a splitting criterion.

The algorithm, in fixed shapes (a buffer of ``kmax`` centres and an ``active`` mask, so that
it jits once per (N, D, kmax) and runs under ``jax.vmap`` over datasets and seeds):

1. start from ``kmin`` k-means++ centres;
2. improve-params: Lloyd iterations over the active centres;
3. improve-structure: every active cluster at once is split by a local 2-means on its own
   points (k-means++ seeds, then Lloyd, as a weighted k-means over the whole array with
   weight 0 outside the cluster); the criterion scores the parent (K = 1 on those points)
   against the children (K = 2);
4. splits that improve the score are accepted, best first, while free slots remain; the
   parent's slot takes one child and a free slot the other;
5. repeat 2-4 until ``kmax`` clusters exist (or ``patience`` rounds in a row have not
   improved the whole-model score); a round in which no split helps locally splits
   the least bad cluster anyway (``full_search``), and the output is the model with the
   best whole-model score met along the way, as Pelleg & Moore report it. The local test
   alone stalls on data whose top-level halves each hold several clusters: in D = 2 the
   variance a split removes barely pays for the assignment it adds (8 blobs: K = 1
   against K = 2 loses by 60 nats), while the whole-model score at the true K wins by
   thousands. ``full_search=False`` stops at the first round without a split
   (pyclustering's rule).

Criteria (both on one cluster's R points in D dimensions, K = 1 or 2 sub-clusters with
R_k points and squared-error sums SSE_k):

- ``bic``, identical spherical Gaussians with one pooled variance per dimension,
      sigma^2 = sum_k SSE_k / (D (R - K)),
      log L  = sum_k R_k log(R_k / R) - (R D / 2) log(2 pi sigma^2) - D (R - K) / 2,
      p      = K (D + 1)   (K - 1 mixing weights, K D means, 1 variance),
      BIC    = log L - (p / 2) log R;  split when BIC(children) > BIC(parent).
  This is the maximum-likelihood value of that model. It differs from Pelleg & Moore's
  printed formula, which pools sigma^2 = SSE / (R - K) over all D dimensions at once and
  writes the residual term as -(R_k - K) / 2, and from pyclustering's C++ core, which
  follows that formula and also subtracts the penalty once per cluster (K times); Weka's
  XMeans uses the paper's formula with the penalty once. With large D the paper's variance
  (D times ours) and its D-free residual make splits easier to accept; ours is the
  likelihood of the model the parameter count describes.
- ``bic_pyclustering``, the BIC exactly as pyclustering 0.10's C++ core scores a cluster
  set (``xmeans::bayesian_information_criterion``), for comparison with that reference:
      sigma^2 = SSE / (R - K)   (all D dimensions pooled),
      L_k = R_k log R_k - R_k log R - R_k log(2 pi) / 2 - R_k D log(sigma^2) / 2 - (R_k - K) / 2,
      score = sum_k (L_k - (p / 2) log R),   p = K (D + 1);
  the penalty, which already counts the K clusters' parameters, is subtracted once per
  cluster, so a split (K = 1 -> 2) pays 3 (D + 1) / 2 log R instead of the BIC's
  (D + 1) / 2 log R. Children of zero error score +inf (pyclustering splits them); a
  split with an empty child is never taken. On data whose clusters are far apart both
  find the same k; on near-duplicated data (Stage I's compact tactile vectors) the
  triple penalty is what keeps pyclustering's k low (docs/stage1-findings.md).
- ``mndl``, the minimum noiseless description length of Shahbaba & Beheshti as
  pyclustering states it (alpha = beta = 0.9 by default; lower is better): with
  sigma^2 = SSE / (R - K), W = sum_k SSE_k / R_k, Kw = (1 - K/R) sigma^2,
  Ks = (2 alpha sigma / sqrt R) sqrt(alpha^2 sigma^2 / R + W - Kw / 2),
      MNDL = sigma^2 K / R + W - Kw + 2 alpha^2 sigma^2 / R + Ks + beta sigma^2 sqrt(2K) / R;
  split when MNDL(children) < MNDL(parent). Measured: on Gaussian blobs it seldom splits.
  For K = 1, W - Kw is 0, while for K = 2 it is about the children's per-point error, so a
  split pays only when the parent's variance exceeds the children's by about sqrt(R). On
  36 make_blobs sets (k 2-15, D 2/16/400, std 0.5/1 in a 20-wide box) it found k on 7,
  BIC on 30 (the misses are 2-D sets whose blobs overlap); use BIC unless MNDL's bias
  towards few clusters is wanted.

Degenerate clusters never split and never give NaN: a cluster of fewer than 2 weighted
points, identical points (zero error), or children one of which is empty keep their
parent.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from kernels.checks import check_data
from kernels.kmeans import (
    absolute_tol,
    draw,
    kmeans_plusplus,
    lloyd,
    seeding_uniforms,
    sq_distances,
)
from kernels.precision import matmul

CRITERIA = ("bic", "mndl", "bic_pyclustering", "weka")
# Weka's XMeans defaults (-L 2 -H 4 -I 1 -C 0 -M/-J 1000), taken where a weka call leaves
# them out: the paper clustered with these (kernels/xmeans_weka.py).
WEKA_DEFAULTS = {"kmin": 2, "kmax": 4, "max_rounds": 1, "cutoff": 0.0, "max_iter": 1000}


class XMeansResult(NamedTuple):
    """An X-means solution in a buffer of kmax centres.

    Fields:
      centers: (kmax, D) centres; rows where ``active`` is False are unused.
      active: (kmax,) bool.
      labels: (N,) int32 slot of each point's centre.
      n_clusters: () int32 number of active centres.
      inertia: () weighted squared error of the final clustering.
      n_rounds: () int32 improve-structure rounds run.
      score: () the whole model's criterion, higher is better (MNDL negated; Weka's BIC for
        ``weka``): what ``n_init`` restarts are ranked by.
    """

    centers: Array
    active: Array
    labels: Array
    n_clusters: Array
    inertia: Array
    n_rounds: Array
    score: Array


def bic_score(sse: Array, counts: Array, dim: int, mask: Array | None = None) -> Array:
    """BIC of K spherical Gaussians sharing one per-dimension variance (module docstring).

    Args:
      sse: (K,) squared-error sums; counts: (K,) weighted point counts (> 0); dim: D.
      mask: (K,) bool, the clusters that exist (default all); K counts only these.
    Returns:
      () score, higher is better; -inf when the variance is undefined (R <= K) or zero.
    """
    mask = jnp.ones(sse.shape, bool) if mask is None else mask
    sse, counts = jnp.where(mask, sse, 0.0), jnp.where(mask, counts, 0.0)
    k = mask.sum()
    r = counts.sum()
    var = sse.sum() / jnp.maximum(dim * (r - k), 1e-30)
    ok = (r > k) & (var > 0) & jnp.where(mask, counts > 0, True).all()
    safe_var = jnp.where(ok, var, 1.0)
    safe_counts = jnp.where(mask, jnp.maximum(counts, 1e-30), 1.0)
    loglik = (
        (jnp.where(mask, safe_counts * jnp.log(safe_counts / jnp.maximum(r, 1e-30)), 0.0)).sum()
        - 0.5 * r * dim * jnp.log(2.0 * jnp.pi * safe_var)
        - 0.5 * dim * (r - k)
    )
    score = loglik - 0.5 * k * (dim + 1) * jnp.log(jnp.maximum(r, 1.0))
    return jnp.where(ok, score, -jnp.inf)


def mndl_score(
    sse: Array, counts: Array, alpha: float = 0.9, beta: float = 0.9, mask: Array | None = None
) -> Array:
    """MNDL of a K-cluster model (module docstring); lower is better, +inf if undefined."""
    mask = jnp.ones(sse.shape, bool) if mask is None else mask
    sse, counts = jnp.where(mask, sse, 0.0), jnp.where(mask, counts, 0.0)
    k = mask.sum()
    r = jnp.maximum(counts.sum(), 1e-30)
    ok = (r > k) & jnp.where(mask, counts > 0, True).all()
    var = sse.sum() / jnp.maximum(r - k, 1e-30)
    sigma = jnp.sqrt(var)
    w = jnp.where(mask, sse / jnp.maximum(counts, 1e-30), 0.0).sum()
    kw = (1.0 - k / r) * var
    ks = (2.0 * alpha * sigma / jnp.sqrt(r)) * jnp.sqrt(
        jnp.maximum(alpha**2 * var / r + w - kw / 2.0, 0.0)
    )
    uqa = w - kw + 2.0 * alpha**2 * var / r + ks
    score = var * k / r + uqa + var * beta * jnp.sqrt(2.0 * k) / r
    return jnp.where(ok, score, jnp.inf)


def pyclustering_bic_score(sse: Array, counts: Array, dim: int, mask: Array | None = None) -> Array:
    """pyclustering's BIC of a K-cluster model (module docstring), higher is better.

    Args and shapes as ``bic_score``. Returns -inf where it is undefined (R <= K, or an
    empty cluster) and +inf for a model of zero error."""
    mask = jnp.ones(sse.shape, bool) if mask is None else mask
    sse, counts = jnp.where(mask, sse, 0.0), jnp.where(mask, counts, 0.0)
    k = mask.sum()
    r = counts.sum()
    ok = (r > k) & jnp.where(mask, counts > 0, True).all()
    var = sse.sum() / jnp.maximum(r - k, 1e-30)
    safe_r = jnp.maximum(r, 1e-30)
    n = jnp.where(mask, jnp.maximum(counts, 1e-30), 1.0)
    p = k * (dim + 1.0)
    per_cluster = (
        n * jnp.log(n)
        - n * jnp.log(safe_r)
        - 0.5 * n * jnp.log(2.0 * jnp.pi)
        - 0.5 * n * dim * jnp.log(jnp.maximum(var, 0.0))
        - 0.5 * (n - k)
        - 0.5 * p * jnp.log(jnp.maximum(safe_r, 1.0))
    )
    score = jnp.where(mask, per_cluster, 0.0).sum()
    return jnp.where(ok, jnp.where(var > 0, score, jnp.inf), -jnp.inf)


def _gain(criterion: str, dim: int, alpha: float, beta: float, parent, children) -> Array:
    """How much splitting improves the criterion (> 0: split)."""
    (p_sse, p_n), (c_sse, c_n) = parent, children
    if criterion == "bic_pyclustering":
        # As pyclustering decides: split when the children score at least the parent
        # (a tie splits), children of zero error always, an undefined one never.
        child, par = (
            pyclustering_bic_score(c_sse, c_n, dim),
            pyclustering_bic_score(p_sse[None], p_n[None], dim),
        )
        gain = jnp.where(
            child == jnp.inf, jnp.inf, jnp.where(par == jnp.inf, -jnp.inf, child - par)
        )
        gain = jnp.where(gain == 0, jnp.finfo(p_sse.dtype).tiny, gain)
        return jnp.where(jnp.isnan(gain) | (child == -jnp.inf), -jnp.inf, gain)
    if criterion == "bic":
        gain = bic_score(c_sse, c_n, dim) - bic_score(p_sse[None], p_n[None], dim)
    else:
        gain = mndl_score(p_sse[None], p_n[None], alpha, beta) - mndl_score(c_sse, c_n, alpha, beta)
    # A parent without a finite score (too few points, zero error) is never split.
    return jnp.where(jnp.isfinite(gain), gain, -jnp.inf)


def _split_all(X, w, centers, active, labels, key, criterion, alpha, beta, max_iter, abs_tol):
    """improve-structure: the local 2-means of every active cluster and each split's gain.

    All clusters split at once in one pass over the data: every point only ever sees its
    own cluster's two children, so an iteration costs O(N D) for the two children of
    each point rather than O(kmax N D) for kmax separate weighted 2-means. The result is
    that of running, for each cluster j, ``kmeans_plusplus(X, 2, keys[j], w_j)`` and then
    ``lloyd`` with weights w_j (w inside the cluster, 0 outside), each with its own
    stopping test.

    Returns (children (kmax, 2, D), gain (kmax,)); inactive slots get gain -inf.
    """
    kmax, dim = centers.shape
    n = X.shape[0]
    rows = jnp.arange(kmax)
    keys = jax.random.split(key, kmax)
    u = jax.vmap(lambda k: seeding_uniforms(k, 2))(keys)  # (kmax, 2, trials)
    member = (labels[None, :] == rows[:, None]) & active[:, None]  # (kmax, N)
    wc = jnp.where(member, w[None, :], 0.0)

    # k-means++ seeds, cluster by cluster in parallel.
    first = jax.vmap(draw)(wc, u[:, 0, :1])[:, 0]
    closest = sq_distances(X, X[first]).T  # (kmax, N): to each cluster's first seed
    cand = jax.vmap(draw)(wc * closest, u[:, 1])  # (kmax, trials)
    trials = cand.shape[1]
    dc = sq_distances(X, X[cand.reshape(-1)]).T.reshape(kmax, trials, n)
    new_closest = jnp.minimum(closest[:, None, :], dc)
    best = jnp.argmin((new_closest * wc[:, None, :]).sum(-1), axis=1)
    children = jnp.stack([X[first], X[cand[rows, best]]], axis=1)  # (kmax, 2, D)

    def assign(children):
        d = sq_distances(X, children.reshape(-1, dim)).reshape(n, kmax, 2)
        own = d[jnp.arange(n), labels]  # (N, 2): to the children of the point's cluster
        return own, jnp.argmin(own, axis=1).astype(jnp.int32)

    def update(children):
        own, side = assign(children)
        hit = jax.nn.one_hot(labels * 2 + side, 2 * kmax, dtype=X.dtype) * w[:, None]
        mass = hit.sum(0).reshape(kmax, 2)
        means = matmul(hit.T, X).reshape(kmax, 2, dim) / jnp.maximum(mass, 1e-30)[..., None]
        empty = mass <= 0

        def reseed(means):
            # An empty child takes the cluster's point farthest from its own child.
            far = jnp.where(wc > 0, own[jnp.arange(n), side][None, :], -1.0)  # (kmax, N)
            kk = min(2, n)
            _, order = jax.lax.top_k(far, kk)  # (kmax, kk)
            rank = jnp.clip(jnp.cumsum(empty, axis=1) - 1, 0, kk - 1)
            reseed = X[jnp.take_along_axis(order, rank, axis=1)]  # (kmax, 2, D)
            return jnp.where(empty[..., None], reseed, means)

        # Inactive slots are empty too, but never read: only an active one needs the
        # top-k (as in kmeans.lloyd, skipped when none does).
        return jax.lax.cond((empty & active[:, None]).any(), reseed, lambda m: m, means)

    def cond(carry):
        _, done, it = carry
        return ~done.all() & (it < max_iter)

    def body(carry):
        children, done, it = carry
        new = update(children)
        shift = ((new - children) ** 2).sum((1, 2))
        children = jnp.where(done[:, None, None], children, new)
        return children, done | (shift <= abs_tol), it + 1

    children, _, _ = jax.lax.while_loop(cond, body, (children, jnp.zeros(kmax, bool), jnp.int32(0)))
    own, side = assign(children)
    hit = jax.nn.one_hot(side, 2, dtype=X.dtype)  # (N, 2)
    c_n = matmul(wc, hit)  # (kmax, 2)
    c_sse = matmul(wc, hit * own)
    p_n = wc.sum(1)
    p_sse = matmul(wc, jnp.take_along_axis(sq_distances(X, centers), labels[:, None], 1)[:, 0])
    gain = jax.vmap(lambda ps, pn, cs, cn: _gain(criterion, dim, alpha, beta, (ps, pn), (cs, cn)))(
        p_sse, p_n, c_sse, c_n
    )
    return children, jnp.where(active & (p_n >= 2), gain, -jnp.inf)


@partial(jax.jit, static_argnames=("kmax", "kmin", "criterion", "max_iter", "full_search"))
def _xmeans(
    X: Array,
    key: Array,
    *,
    kmax: int = 20,
    kmin: int = 1,
    criterion: str = "bic",
    weights: Array | None = None,
    tol: float = 1e-4,
    max_iter: int = 300,
    alpha: float = 0.9,
    beta: float = 0.9,
    full_search: bool = True,
    patience: int = 3,
) -> XMeansResult:
    """X-means of one dataset (see the module docstring for the algorithm and criteria).

    Args:
      X: (N, D) finite data (validate before: nothing can raise inside jit).
      key: PRNG key; the same key gives the same result.
      kmax: the largest number of clusters (static; the buffer size).
      kmin: clusters to start from (static), 1 <= kmin <= kmax.
      criterion: "bic", "mndl" or "bic_pyclustering" (static).
      weights: (N,) >= 0 or None (all ones).
      tol: Lloyd tolerance, relative to the mean feature variance (scikit-learn's).
      max_iter: Lloyd iterations per k-means at most (static).
      alpha, beta: MNDL's parameters.
      full_search: (static) when no split helps locally, split the least bad cluster anyway
        and go on to kmax, then return the best-scoring model met (Pelleg & Moore's "best
        model scored along the way"); False stops at the first round without a split, as
        pyclustering does.
      patience: stop after this many rounds in a row without a better whole-model score
        (with ``full_search`` the forced splits past the true k only lose score; waiting
        to kmax would cost kmax rounds on every dataset).

    Returns:
      XMeansResult.
    """
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {CRITERIA}, got {criterion!r}")
    if criterion == "weka":
        raise ValueError("criterion 'weka' runs through xmeans(), not _xmeans")
    if not 1 <= kmin <= kmax:
        raise ValueError(f"need 1 <= kmin <= kmax, got kmin={kmin}, kmax={kmax}")
    X = jnp.asarray(X)
    n, dim = X.shape
    w = jnp.ones(n, X.dtype) if weights is None else jnp.asarray(weights, X.dtype)
    abs_tol = absolute_tol(X, w, tol)
    key, sub = jax.random.split(key)
    centers = jnp.zeros((kmax, dim), X.dtype).at[:kmin].set(kmeans_plusplus(X, kmin, sub, w))
    active = jnp.arange(kmax) < kmin

    def improve_params(centers, active):
        return lloyd(X, w, centers, max_iter, abs_tol, active)

    def model_score(sol, active):
        """The whole model's score, higher is better (MNDL negated)."""
        d = jnp.take_along_axis(sq_distances(X, sol.centers), sol.labels[:, None], 1)[:, 0]
        hit = jax.nn.one_hot(sol.labels, kmax, dtype=X.dtype) * w[:, None]
        sse, counts = (hit * d[:, None]).sum(0), hit.sum(0)
        if criterion == "bic":
            return bic_score(sse, counts, dim, active)
        if criterion == "bic_pyclustering":
            return pyclustering_bic_score(sse, counts, dim, active)
        return -mndl_score(sse, counts, alpha, beta, active)

    def cond(carry):
        _, active, _, proposed, rounds, _, stale = carry
        going = (proposed > 0) & (active.sum() < kmax) & (rounds < kmax)
        return going & (stale < patience)

    def body(carry):
        centers, active, key, _, rounds, best, stale = carry
        key, sub = jax.random.split(key)
        sol = improve_params(centers, active)
        centers = sol.centers
        score = model_score(sol, active)
        better = score > best[0]
        best = jax.tree_util.tree_map(
            lambda new, old: jnp.where(better, new, old), (score, centers, active), best
        )
        stale = jnp.where(better, 0, stale + 1)
        children, gain = _split_all(
            X, w, centers, active, sol.labels, sub, criterion, alpha, beta, max_iter, abs_tol
        )
        free = kmax - active.sum()
        order = jnp.argsort(-gain)  # best split first
        rank = jnp.empty(kmax, jnp.int32).at[order].set(jnp.arange(kmax, dtype=jnp.int32))
        accept = (gain > 0) & (rank < free)
        if full_search:  # no split helps locally: take the least bad one and go on
            force = ~accept.any() & jnp.isfinite(gain[order[0]])
            accept = accept | (force & (rank == 0))
        # The r-th accepted split (by gain) puts its second child in the r-th free slot.
        acc_rank = jnp.cumsum(accept[order]) - 1  # along `order`
        r_of_slot = jnp.empty(kmax, jnp.int32).at[order].set(acc_rank.astype(jnp.int32))
        free_slots = jnp.argsort(active)  # inactive slots first, in index order (stable)
        target = free_slots[jnp.clip(r_of_slot, 0, kmax - 1)]
        centers = jnp.where(accept[:, None], children[:, 0], centers)
        new_rows = jnp.where(accept, target, kmax)  # kmax: dropped by the scatter
        centers = centers.at[new_rows].set(children[:, 1], mode="drop")
        active = active.at[new_rows].set(True, mode="drop")
        return centers, active, key, accept.sum(), rounds + 1, best, stale

    best = (jnp.asarray(-jnp.inf, X.dtype), centers, active)
    carry = (centers, active, key, jnp.int32(1), jnp.int32(0), best, jnp.int32(0))
    centers, active, _, _, rounds, best, _ = jax.lax.while_loop(cond, body, carry)
    sol = improve_params(centers, active)
    if full_search:  # the best model met along the way (Pelleg & Moore's output)
        last = model_score(sol, active)
        keep = best[0] > last
        centers = jnp.where(keep, best[1], sol.centers)
        active = jnp.where(keep, best[2], active)
        sol = improve_params(centers, active)
    return XMeansResult(
        centers=sol.centers,
        active=active,
        labels=sol.labels,
        n_clusters=active.sum().astype(jnp.int32),
        inertia=sol.inertia,
        n_rounds=rounds,
        score=model_score(sol, active),
    )


def xmeans(X, key: Array, *, mesh=None, n_init: int = 1, **kwargs) -> XMeansResult:
    """X-means of one dataset: ``_xmeans``'s arguments (the same docstring, below), checked
    (kernels/checks.py), and:

    - ``mesh``: None (JAX's default device), or a mesh of devices (kernels/sharding.py)
      over which the N points are split. Split, the points are padded to a multiple of the
      device count with points of weight 0 (which change no sum, count or draw) and the
      computation follows the data: each device assigns its own points, the per-cluster
      sums are all-reduced (XLA's partitioner places the collectives). The result is that
      of one device up to the order of those sums: the same labels, centres within float32
      rounding (tests/test_sharding.py).
    - ``n_init``: restarts from ``n_init`` keys split from ``key``, run as one vmapped
      batch; the one of the highest ``score`` is returned (ties: the first).
    - ``criterion="weka"``: Weka's XMeans (kernels/xmeans_weka.py), with its own arguments
      ``max_rounds`` (Weka's -I), ``cutoff`` (-C) and ``weka_seed`` (None: draw from
      ``key``; an int: replay the draws of Weka's ``java.util.Random(weka_seed)``, restart
      i from ``weka_seed + i``, which reproduces Weka's run: tests/test_xmeans_weka.py);
      ``kmin``, ``kmax``, ``max_iter`` and the others it takes default to Weka's
      (``WEKA_DEFAULTS``); ``tol``, ``alpha``, ``beta``, ``full_search`` and ``patience``
      are not Weka's and are not used. A centre Weka keeps although no point is nearest
      to it is left out (``active`` False), so ``n_clusters`` counts the clusters the
      labels name.
    """
    if not isinstance(n_init, int) or isinstance(n_init, bool) or n_init < 1:
        raise ValueError(f"n_init must be a positive integer, got {n_init!r}")
    check_data(X, kwargs.get("weights"))
    X, weights, n = _placed(X, kwargs.pop("weights", None), mesh)
    if kwargs.get("criterion") == "weka":
        res = _weka(X, weights, n, key, n_init, **kwargs)
    elif n_init == 1:
        res = _xmeans(X, key, weights=weights, **kwargs)
    else:
        keys = jax.random.split(key, n_init)
        res = _best(jax.vmap(lambda k: _xmeans(X, k, weights=weights, **kwargs))(keys))
    return res._replace(labels=res.labels[:n])


def _placed(X, weights, mesh):
    """(X, weights, n): as given on one device; split over ``mesh``, the N rows padded to a
    multiple of the device count with rows of weight 0 and placed (kernels/sharding.py)."""
    from kernels import sharding

    n = np.shape(X)[0]
    if not sharding.split(mesh):
        return X, weights, n
    X = np.asarray(X)
    w = np.ones(n, X.dtype) if weights is None else np.asarray(weights, X.dtype)
    size = sharding.padded(n, mesh)
    X = sharding.rows(sharding.pad_rows(X, size), mesh)
    return X, sharding.rows(sharding.pad_rows(w, size, fill=0), mesh), n


def _best(runs: XMeansResult) -> XMeansResult:
    """The restart (leading axis of ``runs``) of the highest score; NaN never wins."""
    score = jnp.where(jnp.isnan(runs.score), -jnp.inf, runs.score)
    best = jnp.argmax(score)
    return jax.tree_util.tree_map(lambda a: a[best], runs)


_WEKA_UNUSED = ("tol", "alpha", "beta", "full_search", "patience")


def _weka(X, weights, n, key, n_init, *, weka_seed=None, criterion="weka", **kwargs):
    """``xmeans`` with ``criterion="weka"`` (its docstring) on placed rows, n of them real."""
    from kernels.java_random import weka_xmeans_draws
    from kernels.xmeans_weka import weka_xmeans

    for name in _WEKA_UNUSED:
        kwargs.pop(name, None)
    unknown = set(kwargs) - set(WEKA_DEFAULTS)
    if unknown:
        raise TypeError(f"xmeans(criterion='weka') got unexpected arguments {sorted(unknown)}")
    opts = {**WEKA_DEFAULTS, **kwargs}
    kmin, kmax = opts.pop("kmin"), opts["kmax"]
    if not 1 <= kmin <= kmax:
        raise ValueError(f"need 1 <= kmin <= kmax, got kmin={kmin}, kmax={kmax}")
    dim = np.shape(X)[1]
    size = opts["max_rounds"] * kmax  # split directions any run can use
    if weka_seed is None:
        keys = jax.random.split(key, n_init)
        starts = jax.vmap(lambda k: jax.random.randint(k, (kmin,), 0, n))(keys)
        streams = jax.vmap(lambda k: jax.random.uniform(jax.random.fold_in(k, 1), (size, dim)))(
            keys
        )
    else:
        draws = [weka_xmeans_draws(weka_seed + i, n, kmin, size, dim) for i in range(n_init)]
        starts = jnp.asarray(np.stack([d[0] for d in draws]))
        streams = jnp.asarray(np.stack([d[1] for d in draws]), jnp.float32)
    X = jnp.asarray(X)
    X = X if jnp.issubdtype(X.dtype, jnp.floating) else X.astype(jnp.float32)
    w = jnp.ones(X.shape[0], X.dtype) if weights is None else jnp.asarray(weights, X.dtype)

    def one(start, stream):
        centers, active, labels, bic, rounds = weka_xmeans(X, w, start, stream, **opts)
        hit = jax.nn.one_hot(labels, kmax, dtype=X.dtype) * w[:, None]
        holds = active & (hit.sum(0) > 0)
        sq = ((X - centers[labels]) ** 2).sum(1)
        return XMeansResult(
            centers=centers,
            active=holds,
            labels=labels,
            n_clusters=holds.sum().astype(jnp.int32),
            inertia=(w * sq).sum(),
            n_rounds=rounds,
            score=bic,
        )

    return _best(jax.vmap(one)(starts, streams))


xmeans.__doc__ += _xmeans.__doc__
xmeans.__wrapped__ = _xmeans  # tests read the jit cache there
