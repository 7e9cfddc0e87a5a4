"""X-means as Weka's ``weka.clusterers.XMeans`` runs it (the paper's tool, footnote 4).

Weka's XMeans departs from Pelleg & Moore's paper, and from ``kernels.xmeans``' other
criteria, in the ways below; each is kept here, because the paper's four primitives are
what this algorithm with these defaults answered (docs/stage1-findings.md). Read from
Weka 3.6's ``XMeans.java``, ``AlgVector.java`` and ``EuclideanDistance.java``.

- **Distances.** Euclidean on attributes normalized to [0, 1] by each attribute's minimum
  and maximum over the data (an attribute of zero range contributes 0). Centres are kept in
  raw units; every distance normalizes both ends.
- **Start.** ``kmin`` centres at random instances (drawn with replacement).
- **Improve-params.** Lloyd iterations until no centre moves (at most ``max_iter``). A
  centre left without points moves to the origin of raw units (Weka's mean of no
  instances is 0).
- **Improve-structure.** Every cluster of more than 2 points is split: its children sit at
  the centre plus and minus a random vector (components uniform in [0, 1)) scaled to length
  sqrt(mean distance to the centre), in raw units, and are converged by a 2-means on the
  parent's points alone. Each split is decided locally (children's BIC against the
  parent's, on the parent's points); the winners are taken best first while ``kmax``
  allows, and with none winning, the ``cutoff`` share of the clusters is split anyway (only
  those whose children's BIC is > 0). The children replace their parent in the list of
  centres (the order Weka keeps, which decides ties and the order of the draws).
- **Global test.** The new set of centres is kept only if the BIC of all points, assigned
  once to the new centres (no Lloyd), beats the BIC before the split. A round that keeps
  the old set, or reaches ``kmax``, ends the run; at most ``max_rounds`` rounds (Weka's
  ``-I``, 1 by default: 2 start centres become at most 4).
- **BIC.** Per cluster of R_n points with distortion S_n (the sum of the *unsquared*
  distances to the centre) in M attributes, for R_n > 1 (else 0):
      var_n = S_n / (R_n - 1),
      l_n = -R_n/2 ln(2 pi) - floor(R_n M / 2) ln(var_n) - (R_n - 1)/2 + R_n ln R_n;
  BIC = sum_n l_n - R ln R - p/2 ln R, p = (K - 1) + K M + K. Pelleg & Moore square the
  distances, divide by R_n - K and keep -R_n ln R inside the sum; the floor is Java's
  integer division. A cluster of identical points has var_n = 0 and l_n = +inf: Weka splits
  such children always and, once its model holds one, never accepts a new set (inf > inf
  is false); so does this code.

Weka's output has one start; ``kernels.xmeans.xmeans(..., n_init=...)`` runs several as
one vmapped batch and keeps the best final BIC.

The draws (start instances, split directions) are inputs, so that the same function runs
from a JAX key or from Weka's own ``java.util.Random`` stream (kernels/java_random.py),
which reproduces Weka's run.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from kernels.precision import matmul

# Weka scores a cluster too small to split as +MAX_VALUE (parent) against 0 (children).
_TOO_SMALL = float(np.finfo(np.float32).max)
# Direct differences below this many attributes (exact, as Weka sums them), the
# |a|^2 - 2 a.b + |b|^2 expansion above (memory N K D against N K).
_DIRECT_MAX_DIM = 64


def _norm_dist(A: Array, B: Array) -> Array:
    """(N, K) Euclidean distances between rows of normalized A (N, D) and B (K, D)."""
    if A.shape[1] <= _DIRECT_MAX_DIM:
        sq = ((A[:, None, :] - B[None, :, :]) ** 2).sum(-1)
    else:
        sq = (A * A).sum(1)[:, None] - 2.0 * matmul(A, B.T) + (B * B).sum(1)[None, :]
    return jnp.sqrt(jnp.maximum(sq, 0.0))


def weka_bic(counts: Array, distortion: Array, dim: int, mask: Array) -> Array:
    """Weka's BIC of a set of clusters (module docstring).

    Args:
      counts: (K,) points per cluster (weighted); distortion: (K,) sum of unsquared
        distances to the centre; dim: M; mask: (K,) bool, the clusters in the set.
    Returns:
      () BIC, higher is better; +inf when a cluster of > 1 identical points is in the set.
    """
    n = jnp.where(mask, counts, 0.0)
    big = n > 1
    safe_n = jnp.where(big, n, 2.0)
    var = jnp.where(big, distortion, 1.0) / (safe_n - 1.0)
    l_n = (
        -0.5 * safe_n * jnp.log(2.0 * jnp.pi)
        - jnp.floor(safe_n * dim / 2.0) * jnp.log(var)
        - 0.5 * (safe_n - 1.0)
        + safe_n * jnp.log(safe_n)
    )
    k = mask.sum()
    r = jnp.maximum(n.sum(), 1.0)
    p = (k - 1) + k * dim + k
    return jnp.where(big, l_n, 0.0).sum() - r * jnp.log(r) - 0.5 * p * jnp.log(r)


@partial(jax.jit, static_argnames=("kmax", "max_rounds", "max_iter"))
def weka_xmeans(
    X: Array,
    weights: Array,
    start: Array,
    stream: Array,
    *,
    kmax: int = 4,
    max_rounds: int = 1,
    cutoff: float = 0.0,
    max_iter: int = 1000,
):
    """One Weka XMeans run from given draws (module docstring).

    Args:
      X: (N, D) finite data; weights: (N,) >= 0 (0: a padding row, out of every count,
        mean and range; Weka's instances all weigh 1).
      start: (kmin,) int32 rows of X to start from (kmin = Weka's ``-L``).
      stream: (S, D) uniforms in [0, 1): row j is the direction of the j-th split prepared
        (S >= max_rounds * kmax covers any run).
      kmax: ``-H`` (static); max_rounds: ``-I`` (static); cutoff: ``-C``; max_iter: the
        Lloyd iterations of each k-means at most (``-M`` and ``-J``, static).
    Returns:
      (centers (kmax, D) raw units, active (kmax,) bool (a prefix, in Weka's order),
      labels (N,) int32, bic (), rounds () int32).
    """
    X = jnp.asarray(X)
    n, dim = X.shape
    w = jnp.asarray(weights, X.dtype)
    valid = w > 0
    lo = jnp.where(valid[:, None], X, jnp.inf).min(0)
    hi = jnp.where(valid[:, None], X, -jnp.inf).max(0)
    width = hi - lo
    ranged = width > 0

    def norm(A):
        return jnp.where(ranged, (A - lo) / jnp.where(ranged, width, 1.0), 0.0)

    Xn = norm(X)
    slots = jnp.arange(kmax)
    kmin = start.shape[0]

    def assign(centers, active):
        """Each point's nearest active centre (ties: the first, as Weka) and its distance."""
        d = jnp.where(active[None, :], _norm_dist(Xn, norm(centers)), jnp.inf)
        labels = jnp.argmin(d, axis=1).astype(jnp.int32)
        return labels, d[jnp.arange(n), labels]

    def distance_to(centers, labels):
        """(N,) each point's distance to the centre of its label."""
        return _norm_dist(Xn, norm(centers))[jnp.arange(n), labels]

    def means(labels, k):
        """(k, D) weighted means of each label's points; 0 where a label has none.

        Where a label's points share an attribute's value, the mean is that value exactly:
        XLA's vectorized division on the CPU is off by an ulp (6000 / 30 = 200.00002),
        which would give a cluster of identical points a distortion above 0 where Weka's
        double arithmetic gives 0 on Stage I's integer vectors, and so a finite BIC
        where Weka's is +inf (which decides whether Weka takes a split)."""
        hit = jax.nn.one_hot(labels, k, dtype=X.dtype) * w[:, None]
        mass = hit.sum(0)
        mean = matmul(hit.T, X) / jnp.where(mass > 0, mass, 1.0)[:, None]
        low = jax.ops.segment_min(jnp.where(valid[:, None], X, jnp.inf), labels, k)
        high = jax.ops.segment_max(jnp.where(valid[:, None], X, -jnp.inf), labels, k)
        return jnp.where((low == high) & (mass[:, None] > 0), low, mean), mass

    def clusters(labels, dist):
        """(kmax,) points and distortion (sum of distances) of each label."""
        hit = jax.nn.one_hot(labels, kmax, dtype=X.dtype) * w[:, None]
        return hit.sum(0), matmul(hit.T, dist[:, None])[:, 0]

    def improve_params(centers, active):
        def cond(c):
            return ~c[3] & (c[2] < max_iter)

        def body(c):
            centers, _, it, _ = c
            labels, _ = assign(centers, active)
            new = jnp.where(active[:, None], means(labels, kmax)[0], centers)
            return new, labels, it + 1, (new == centers).all()

        init = (centers, jnp.zeros(n, jnp.int32), jnp.int32(0), jnp.bool_(False))
        centers, labels, _, _ = jax.lax.while_loop(cond, body, init)
        return centers, labels

    def split_all(centers, active, labels, counts, mle, offset):
        """Every cluster's children and their local BIC against the parent's."""
        eligible = active & (counts > 2)
        row = offset + jnp.cumsum(eligible) - eligible
        r = stream[jnp.clip(row, 0, stream.shape[0] - 1)].astype(X.dtype)  # (kmax, D)
        length = jnp.sqrt(mle / jnp.where(eligible, counts, 1.0))
        r = r * (length / jnp.maximum(jnp.linalg.norm(r, axis=1), 1e-30))[:, None]
        children = jnp.stack([centers + r, centers - r], axis=1)  # (kmax, 2, D)
        member = valid & eligible[labels]

        def side_of(children):
            cn = norm(children.reshape(-1, dim)).reshape(kmax, 2, dim)
            own = jnp.sqrt(((Xn[:, None, :] - cn[labels]) ** 2).sum(-1))  # (N, 2)
            return jnp.argmin(own, axis=1).astype(jnp.int32), own

        def cond(c):
            return ~c[2].all() & (c[3] < max_iter)

        def body(c):
            children, prev, done, it = c
            side, _ = side_of(children)
            changed = (member & (side != prev)).astype(jnp.int32)
            moved = jnp.zeros(kmax, jnp.int32).at[labels].add(changed) > 0
            new, _ = means(labels * 2 + side, 2 * kmax)
            refit = ~done & moved
            children = jnp.where(refit[:, None, None], new.reshape(kmax, 2, dim), children)
            return children, side, done | ~moved, it + 1

        init = (children, jnp.full(n, -1, jnp.int32), ~eligible, jnp.int32(0))
        children, side, _, _ = jax.lax.while_loop(cond, body, init)
        _, own = side_of(children)
        hit = jax.nn.one_hot(labels * 2 + side, 2 * kmax, dtype=X.dtype) * w[:, None]
        c_n = hit.sum(0).reshape(kmax, 2)
        c_s = matmul(hit.T, own[jnp.arange(n), side][:, None])[:, 0].reshape(kmax, 2)
        pair = jnp.ones(2, bool)
        cbic = jax.vmap(lambda cn_, cs_: weka_bic(cn_, cs_, dim, pair))(c_n, c_s)
        pbic = jax.vmap(lambda n_, s_: weka_bic(n_[None], s_[None], dim, pair[:1]))(counts, mle)
        cbic = jnp.where(eligible, cbic, 0.0)
        pbic = jnp.where(eligible, pbic, _TOO_SMALL)
        return children, pbic, cbic, offset + eligible.sum()

    def choose(pbic, cbic, active):
        """Weka's newCentersAfterSplit: which clusters are replaced by their children."""
        k = active.sum()
        won = active & (cbic > pbic)
        per_cutoff = (won.sum() == 0) & (cutoff > 0)
        wanted = jnp.where(per_cutoff, jnp.floor(k * cutoff).astype(jnp.int32), won.sum())
        diff = pbic - cbic
        nan = jnp.isnan(diff)
        order = jnp.lexsort((jnp.where(nan, 0.0, diff), nan, ~active))  # ascending, NaN last
        possible = jnp.minimum(kmax - k, wanted)
        j = jnp.arange(kmax)
        by_cutoff = jnp.cumprod((j < possible) & (cbic[order] > 0)).astype(bool)
        by_rank = won[order] & (jnp.cumsum(won[order]) - 1 < possible)
        take = jnp.where(per_cutoff, by_cutoff, by_rank) & (possible > 0)
        return jnp.zeros(kmax, bool).at[order].set(take)

    def body(c):
        centers, active, _, _, offset, rounds, _ = c
        centers, labels = improve_params(centers, active)
        counts, mle = clusters(labels, distance_to(centers, labels))
        bic = weka_bic(counts, mle, dim, active)
        children, pbic, cbic, offset = split_all(centers, active, labels, counts, mle, offset)
        split = choose(pbic, cbic, active)
        pos = slots + jnp.cumsum(split) - split  # the children take their parent's place
        first = jnp.where(split[:, None], children[:, 0], centers)
        new_centers = (
            jnp.zeros_like(centers).at[jnp.where(active, pos, kmax)].set(first, mode="drop")
        )
        new_centers = new_centers.at[jnp.where(split, pos + 1, kmax)].set(
            children[:, 1], mode="drop"
        )
        k, new_k = active.sum(), active.sum() + split.sum()
        new_active = slots < new_k
        new_labels, new_dist = assign(new_centers, new_active)
        new_counts, new_mle = clusters(new_labels, new_dist)
        new_bic = weka_bic(new_counts, new_mle, dim, new_active)
        keep = (new_k != k) & (new_bic > bic)
        centers = jnp.where(keep, new_centers, centers)
        active = jnp.where(keep, new_active, active)
        labels = jnp.where(keep, new_labels, labels)
        bic = jnp.where(keep, new_bic, bic)
        finished = (active.sum() >= kmax) | (active.sum() == k)
        return centers, active, labels, bic, offset, rounds + 1, finished

    def cond(c):
        return ~c[6] & (c[5] < max_rounds)

    centers = jnp.zeros((kmax, dim), X.dtype).at[:kmin].set(X[start])
    init = (
        centers,
        slots < kmin,
        jnp.zeros(n, jnp.int32),
        jnp.asarray(-jnp.inf, X.dtype),
        jnp.int32(0),
        jnp.int32(0),
        jnp.bool_(False),
    )
    centers, active, labels, bic, _, rounds, _ = jax.lax.while_loop(cond, body, init)
    return centers, active, labels, bic, rounds
