"""What to try next: the scores of an active learner's candidates, and a diverse batch of
the best (issue 51's exploration in rounds; the caller fits the learners and runs the batch).

A round of active exploration scores M candidate executions by how little the current
learners know of them, then runs the B best as one engine batch. The scores here are the
usual ones of pool-based active learning (Settles, "Active Learning Literature Survey",
2009), each of one dataset (``jax.vmap`` over primitives or seeds in the caller):

- ``margin_uncertainty``: an SVM's closeness to its decision boundary, -|f(x)|.
- ``vote_disagreement``: a committee's vote entropy (query by committee), in [0, 1] bits.
- ``committee_spread``: the spread of a committee's regression outputs (an effect
  predictor's), the root of the per-output variance averaged over outputs.
- ``learning_progress``: the drop of a held-out error over the last rounds, per arm (a
  primitive), the intrinsic motivation of Oudeyer et al. (2007) that the paper names.

A committee is B bootstrap resamples of the training rows (``bootstrap_counts``); its
counts are per-sample weights, which kernels.svm's solvers take as per-sample C, so that
the members are one vmapped fit.

The batch is chosen greedily (``select_diverse``): each pick maximises the score plus a
bonus for distance from the picks so far, so that a batch does not spend its executions on
near-copies of one uncertain candidate (Brinker, ICML 2003, in spirit; the bonus saturates
at ``radius``). With ``weight`` 0 it is the plain top B.

Shapes: M candidates, D input features, C committee members, N training rows, R rounds,
A arms, B the batch.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
from jax import Array


def margin_uncertainty(decision: Array) -> Array:
    """(M,) -|f|: the SVM decision values (M,) nearest the boundary score highest."""
    return -jnp.abs(decision)


def vote_disagreement(votes: Array) -> Array:
    """(M,) the binary vote entropy in bits, in [0, 1], of a committee's votes (C, M) bool:
    0 where the members agree, 1 where they split evenly."""
    p = jnp.mean(votes.astype(jnp.float32), axis=0)
    q = 1.0 - p

    def part(x):
        return jnp.where(x > 0, -x * jnp.log2(jnp.where(x > 0, x, 1.0)), 0.0)

    return part(p) + part(q)


def committee_spread(predictions: Array, weights: Array | None = None) -> Array:
    """(M,) sqrt of the members' variance averaged over outputs: predictions (C, M) or
    (C, M, O) of C members; ``weights`` (O,) scale each output's variance (a unit's
    choice: the position outputs in m, say, without the visibility one)."""
    pred = predictions if predictions.ndim == 3 else predictions[..., None]
    var = jnp.var(pred, axis=0)  # (M, O), the population variance over members
    w = jnp.ones(var.shape[-1], var.dtype) if weights is None else jnp.asarray(weights, var.dtype)
    return jnp.sqrt(var @ w / jnp.sum(w))


def learning_progress(errors: Array, window: int) -> Array:
    """(A,) per arm, the mean held-out error of the ``window`` rounds before the last
    ``window`` less that of the last ``window``: errors (R, A), R >= 2 * window. Positive
    where the arm's learner is still improving; near 0 on a plateau or where it is not
    learning at all."""
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window}")
    if errors.shape[0] < 2 * window:
        raise ValueError(f"learning progress over a window of {window} needs "
                         f"{2 * window} rounds of errors, got {errors.shape[0]}")  # fmt: skip
    recent = jnp.mean(errors[-window:], axis=0)
    before = jnp.mean(errors[-2 * window : -window], axis=0)
    return before - recent


@partial(jax.jit, static_argnames=("members",))
def bootstrap_counts(key: Array, valid: Array, members: int) -> Array:
    """(C, N) int32 counts of ``members`` bootstrap resamples of the valid rows (N,) bool:
    each member draws as many rows as are valid, with replacement, from the valid rows
    only (an invalid row's count is 0)."""
    n = valid.shape[0]
    logits = jnp.where(valid, 0.0, -jnp.inf)
    draws = jax.random.categorical(key, logits, shape=(members, n))  # (C, N) row indices
    take = jnp.arange(n) < jnp.sum(valid)  # draw as many as there are valid rows
    rows = jnp.where(take[None], draws, n)  # n: a row past the end, dropped below
    return jax.vmap(lambda r: jnp.bincount(r, length=n + 1)[:n])(rows).astype(jnp.int32)


@partial(jax.jit, static_argnames=("batch",))
def select_diverse(
    scores: Array,
    X: Array,
    batch: int,
    *,
    weight: float = 0.0,
    radius: float = 1.0,
    valid: Array | None = None,
) -> tuple[Array, Array]:
    """The indices (B,) int32 of a batch of B candidates and whether each is a pick (B,)
    bool (False once no valid candidate is left; its index is then -1).

    Greedy: each pick is the valid, unpicked candidate of the largest
    ``score + weight * min(d, radius) / radius``, d being its distance (in the inputs X
    (M, D)) to the nearest pick so far (``radius`` before the first); ties go to the
    lowest index. scores (M,); weight, radius: traced.
    """
    m = scores.shape[0]
    valid = jnp.ones(m, bool) if valid is None else valid
    Xf = X.astype(jnp.float32)
    radius = jnp.asarray(radius, jnp.float32)
    bonus_scale = jnp.asarray(weight, jnp.float32) / radius
    scores = scores.astype(jnp.float32)

    def pick(k, carry):
        free, nearest, picks, ok = carry
        utility = jnp.where(free, scores + bonus_scale * nearest, -jnp.inf)
        i = jnp.argmax(utility)
        any_free = jnp.any(free)
        d = jnp.sqrt(jnp.maximum(jnp.sum((Xf - Xf[i]) ** 2, axis=1), 0.0))
        nearest = jnp.where(any_free, jnp.minimum(nearest, d), nearest)
        free = free.at[i].set(False)  # (where none was free, it was not already)
        picks = picks.at[k].set(jnp.where(any_free, i, -1).astype(jnp.int32))
        return free, nearest, picks, ok.at[k].set(any_free)

    start = (valid, jnp.full(m, radius), jnp.full(batch, -1, jnp.int32), jnp.zeros(batch, bool))
    _, _, picks, ok = jax.lax.fori_loop(0, batch, pick, start)
    return picks, ok
