"""Dynamic time warping distances and a DTW clustering (k-medoids, k by silhouette).

The paper compares X-means on compact tactile encodings with DTW on the raw trajectories;
this is the DTW side.

DTW: with the local cost c(i, j) = |a_i - b_j|^2 (squared Euclidean over channels), the
accumulated cost R(i, j) = c(i, j) + min(R(i-1, j), R(i, j-1), R(i-1, j-1)), and the
distance is sqrt(R(T-1, U-1)). It is computed anti-diagonal by anti-diagonal (every cell
of diagonal s depends only on diagonals s-1 and s-2), so one ``lax.scan`` of T + U - 1
vector steps replaces the T x U serial loop. A Sakoe-Chiba band keeps |i - j * T / U| <=
``band`` (cells outside cost +inf); ``band=None`` is unconstrained.

Clustering: DTW is a distance, not a vector space, so there are no means and no Gaussian
likelihood for BIC. The clusters are k-medoids (alternating: assign to the nearest medoid,
then make each cluster's medoid the member with the least summed distance to the others)
over the DTW distance matrix, from k-means++-style seeds, and k is the one of 2..kmax with
the largest mean silhouette (Rousseeuw, 1987), which needs nothing but the distances.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from kernels.checks import finite
from kernels.precision import matmul


@finite("a", "b")
def dtw_distance(a: Array, b: Array, band: int | None = None) -> Array:
    """DTW distance between two sequences.

    Args:
      a: (T, C) or (T,) sequence; b: (U, C) or (U,).
      band: Sakoe-Chiba half-width in samples of ``a`` (static), or None.

    Returns:
      () float distance (sqrt of the accumulated squared cost); +inf if the band admits
      no path.
    """
    a = jnp.asarray(a, jnp.float32)
    b = jnp.asarray(b, jnp.float32)
    a = a[:, None] if a.ndim == 1 else a
    b = b[:, None] if b.ndim == 1 else b
    t, u = a.shape[0], b.shape[0]
    cost = ((a[:, None, :] - b[None, :, :]) ** 2).sum(-1)  # (T, U)
    i = jnp.arange(t)
    if band is not None:
        j_ideal = jnp.arange(u)[None, :] * (t - 1) / max(u - 1, 1)
        cost = jnp.where(jnp.abs(i[:, None] - j_ideal) <= band, cost, jnp.inf)
    inf = jnp.float32(jnp.inf)

    # Diagonal s holds cells (i, s - i) for i = 0..T-1 (invalid j -> inf).
    def step(carry, s):
        prev2, prev1 = carry  # diagonals s-2 and s-1, indexed by i
        j = s - i
        valid = (j >= 0) & (j < u)
        c = jnp.where(valid, cost[i, jnp.clip(j, 0, u - 1)], inf)
        up = prev1  # (i, j-1) lies on diagonal s-1 at the same i
        left = jnp.concatenate([jnp.array([inf]), prev1[:-1]])  # (i-1, j)
        diag = jnp.concatenate([jnp.array([inf]), prev2[:-1]])  # (i-1, j-1)
        best = jnp.minimum(jnp.minimum(up, left), diag)
        best = jnp.where((s == 0) & (i == 0), 0.0, best)
        cur = jnp.where(valid, c + best, inf)
        return (prev1, cur), None

    init = (jnp.full(t, inf), jnp.full(t, inf))
    (_, last), _ = jax.lax.scan(step, init, jnp.arange(t + u - 1))
    return jnp.sqrt(last[t - 1])


MEMORY_PER_BLOCK = 1 << 29  # bytes: the cost matrices one block of ``dtw_matrix`` holds


def dtw_block(n: int, m: int, t: int, u: int, memory: int = MEMORY_PER_BLOCK) -> int:
    """Rows of an (n, m) DTW matrix of (T = t)- by (U = u)-step sequences to compute at once:
    each of a block's rows holds m (t, u) float32 cost matrices, so as many as fit in
    ``memory`` bytes (at least 1, at most n). A fixed block of 256 rows exhausted the memory
    at Stage I's DTW subsample (docs/stage1-findings.md, "N = 10,000 on the CPU")."""
    return int(max(1, min(n, memory // max(1, m * t * u * 4))))


@finite("X", "Y")
@partial(jax.jit, static_argnames=("band", "block"))
def dtw_matrix(
    X: Array, Y: Array | None = None, band: int | None = None, block: int | None = None
) -> Array:
    """(N, M) DTW distances between the sequences of X (N, T, C) and Y (M, U, C) (Y = X if
    None), computed ``block`` rows at a time (``lax.map``; None: ``dtw_block``'s, which
    bounds the memory)."""
    X = jnp.asarray(X, jnp.float32)
    Y = X if Y is None else jnp.asarray(Y, jnp.float32)
    row = jax.vmap(lambda x: jax.vmap(lambda y: dtw_distance(x, y, band))(Y))
    n = X.shape[0]
    if block is None:
        block = dtw_block(n, Y.shape[0], X.shape[1], Y.shape[1])
    pad = (-n) % block
    Xp = jnp.concatenate([X, jnp.zeros((pad, *X.shape[1:]), X.dtype)]) if pad else X
    out = jax.lax.map(row, Xp.reshape(-1, block, *X.shape[1:]))
    return out.reshape(-1, Y.shape[0])[:n]


class KMedoidsResult(NamedTuple):
    """Fields: medoids (k,) int32 row indices; labels (N,) int32; cost () summed distance
    of points to their medoids."""

    medoids: Array
    labels: Array
    cost: Array


@finite("D")
@partial(jax.jit, static_argnames=("k", "max_iter"))
def kmedoids(D: Array, k: int, key: Array, max_iter: int = 100) -> KMedoidsResult:
    """k-medoids over a (N, N) distance matrix: seeds drawn k-means++-style (probability
    proportional to squared distance to the nearest medoid so far), then alternating
    assignment and medoid update until the medoids stop changing or ``max_iter``."""
    n = D.shape[0]
    keys = jax.random.split(key, k)
    first = jax.random.randint(keys[0], (), 0, n)
    medoids = jnp.zeros(k, jnp.int32).at[0].set(first)

    def seed(m, carry):
        medoids, closest = carry
        p = closest**2
        p = jnp.where(p.sum() > 0, p / jnp.maximum(p.sum(), 1e-30), jnp.full(n, 1.0 / n))
        new = jax.random.choice(keys[m], n, p=p).astype(jnp.int32)
        return medoids.at[m].set(new), jnp.minimum(closest, D[new])

    medoids, _ = jax.lax.fori_loop(1, k, seed, (medoids, D[first]))

    def assign(medoids):
        return jnp.argmin(D[:, medoids], axis=1).astype(jnp.int32)

    def body(carry):
        medoids, _, it = carry
        labels = assign(medoids)
        member = labels[None, :] == jnp.arange(k)[:, None]  # (k, N)
        # Cost of each point as its cluster's medoid: summed distance to the members.
        within = matmul(member.astype(D.dtype), D.T)  # (k, N): point p's summed distance to members
        within = jnp.where(member, within, jnp.inf)
        new = jnp.where(member.any(1), jnp.argmin(within, axis=1), medoids).astype(jnp.int32)
        return new, jnp.any(new != medoids), it + 1

    def cond(carry):
        _, changed, it = carry
        return changed & (it < max_iter)

    medoids, _, _ = jax.lax.while_loop(cond, body, (medoids, jnp.bool_(True), 0))
    labels = assign(medoids)
    return KMedoidsResult(medoids, labels, D[jnp.arange(n), medoids[labels]].sum())


def silhouette(D: Array, labels: Array, k: int) -> Array:
    """() mean silhouette of a clustering (labels in 0..k-1) from its distance matrix;
    points alone in their cluster score 0, as in scikit-learn."""
    onehot = jax.nn.one_hot(labels, k, dtype=D.dtype)  # (N, k)
    size = onehot.sum(0)
    sums = matmul(D, onehot)  # (N, k) summed distance to each cluster
    own = size[labels]
    a = jnp.take_along_axis(sums, labels[:, None], 1)[:, 0] / jnp.maximum(own - 1, 1)
    mean_other = sums / jnp.maximum(size, 1)[None, :]
    mean_other = jnp.where((size[None, :] > 0) & (onehot == 0), mean_other, jnp.inf)
    b = mean_other.min(1)
    s = jnp.where(own > 1, (b - a) / jnp.maximum(jnp.maximum(a, b), 1e-30), 0.0)
    return jnp.where(jnp.isfinite(s), s, 0.0).mean()


class DTWClusters(NamedTuple):
    """Fields: k () int32 chosen; labels (N,); medoids (kmax,) (first k used);
    silhouettes (kmax - 1,) mean silhouette for k = 2..kmax."""

    k: Array
    labels: Array
    medoids: Array
    silhouettes: Array


@finite("D")
def dtw_cluster(D: Array, key: Array, kmax: int = 10) -> DTWClusters:
    """Cluster sequences from their (N, N) DTW matrix: k-medoids for every k in 2..kmax,
    the k with the largest mean silhouette kept (module docstring)."""
    if kmax < 2:
        raise ValueError(f"kmax must be >= 2, got {kmax}")
    D = jnp.asarray(D, jnp.float32)
    results = [kmedoids(D, k, jax.random.fold_in(key, k)) for k in range(2, kmax + 1)]
    scores = jnp.stack(
        [silhouette(D, r.labels, k) for k, r in zip(range(2, kmax + 1), results, strict=True)]
    )
    best = int(jnp.argmax(scores))
    r = results[best]
    medoids = jnp.full(kmax, -1, jnp.int32).at[: best + 2].set(r.medoids)
    return DTWClusters(jnp.int32(best + 2), r.labels, medoids, scores)
