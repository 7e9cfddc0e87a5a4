"""Exact dual SVM solvers in JAX: C-SVC (binary, and one-vs-one multi-class) and
epsilon-SVR by SMO with libsvm's working-set selection; sample weights scale C per sample.

The dual (Chang & Lin, LIBSVM, 2011): minimise 1/2 a^T Q a + p^T a subject to 0 <= a <= C
and y^T a = 0, with Q_ij = y_i y_j K(x_i, x_j); C-SVC has p = -e, epsilon-SVR is the same
problem on 2N multipliers (see ``smo_svr``). SMO keeps the gradient G = Q a + p and at
each step updates two multipliers:

- i = argmax over I_up of -y_t G_t, where I_up = {t: y_t = +1, a_t < C or y_t = -1, a_t > 0};
- j = argmin over t in I_low with -y_t G_t < -y_i G_i of -b_it^2 / a_it (second-order
  selection, libsvm's WSS3), with b_it = -y_i G_i + y_t G_t > 0 and
  a_it = K_ii + K_tt - 2 K_it (tau = 1e-12 when not positive);
- the pair moves along a_i += y_i d, a_j -= y_j d by the Newton step d = b_ij / a_ij,
  clipped to the box, and G += d y (K_i - K_j).

It stops when the maximal violation m - M (m = max over I_up, M = min over I_low of -y G)
falls below ``tol`` (libsvm's stopping rule and default 1e-3), or after ``max_iter``. The
bias is libsvm's rho: the mean of y_t G_t over free multipliers (0 < a_t < C), or the
midpoint of the bounds when none is free; f(x) = sum_t a_t y_t K(x_t, x) - rho.

Fixed shapes: a ``mask`` (N,) takes samples out of the problem (their multipliers stay 0)
so that cross-validation folds of one dataset run as one ``jax.vmap``; a sample whose C is 0
(zero sample weight) is out of the problem too, as libsvm removes it. The kernel matrix is
computed once per fit (N x N in float32).

Steps per loop iteration: SMO is one ``lax.while_loop`` of tiny steps. On a GPU an
iteration of an XLA while loop costs a few kernel launches and a read of its predicate by
the host, far more than a step's arithmetic, so there each iteration runs
``steps_per_loop`` SMO steps (GPU_STEPS_PER_LOOP, a first choice, not tuned:
``devjax bench svm --loop 1,1 --loop 8,8`` compares), every one after convergence (or the
cap) a no-op: the same steps in the same order, the same solution. On a CPU one step per
iteration is the cheapest (``default_steps_per_loop``). ``solver="pallas"`` runs the same
steps inside one GPU kernel instead, one program per problem (kernels/svm_pallas.py), so
that neither the launches nor a batch's slowest problem set the pace.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from kernels._smo import TAU, violations
from kernels.checks import finite
from kernels.precision import matmul


class SVCSolution(NamedTuple):
    """A solved binary C-SVC.

    Fields:
      alpha: (N,) multipliers in [0, C] (0 for masked-out samples).
      rho: () libsvm's rho; the decision function is sum_t alpha_t y_t K(x_t, x) - rho.
      n_iter: () int32 SMO iterations.
      gap: () final maximal violation m - M.
    """

    alpha: Array
    rho: Array
    n_iter: Array
    gap: Array


KERNELS = ("rbf", "linear")
SOLVERS = ("xla", "pallas")  # the SMO loop: an XLA while loop, or one Pallas kernel
GPU_STEPS_PER_LOOP = 8


def default_steps_per_loop() -> int:
    """SMO steps per while-loop iteration on JAX's default backend (module docstring)."""
    return 1 if jax.default_backend() == "cpu" else GPU_STEPS_PER_LOOP


def rbf_kernel(A: Array, B: Array, gamma) -> Array:
    """(N, M) exp(-gamma |a - b|^2) for A (N, D), B (M, D)."""
    d = (A * A).sum(1)[:, None] - 2.0 * matmul(A, B.T) + (B * B).sum(1)[None, :]
    return jnp.exp(-gamma * jnp.maximum(d, 0.0))


def linear_kernel(A: Array, B: Array, gamma=None) -> Array:
    """(N, M) a . b for A (N, D), B (M, D); gamma is ignored (one signature for both)."""
    del gamma
    return matmul(A, B.T)


def kernel_matrix(kernel: str, A: Array, B: Array, gamma) -> Array:
    """(N, M) the named kernel ("rbf" or "linear") between the rows of A and B."""
    if kernel == "rbf":
        return rbf_kernel(A, B, gamma)
    if kernel == "linear":
        return linear_kernel(A, B)
    raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")


def scale_gamma(X: Array) -> Array:
    """scikit-learn's gamma="scale": 1 / (n_features * X.var()) (1 if the variance is 0)."""
    var = jnp.var(X)
    return jnp.where(var > 0, 1.0 / (X.shape[1] * jnp.where(var > 0, var, 1.0)), 1.0)


def _smo(K, y, p, C, mask, tol, max_iter, steps_per_loop=None, solver="xla") -> SVCSolution:
    """SMO on min 1/2 a^T Q a + p^T a, 0 <= a <= C, y^T a = 0, Q_ij = y_i y_j K_ij: the
    loop as an XLA while loop (``solver="xla"``) or in one Pallas kernel ("pallas",
    kernels/svm_pallas.py: the same steps); then libsvm's rho."""
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    if steps_per_loop is None:
        steps_per_loop = default_steps_per_loop()
    if (
        isinstance(steps_per_loop, bool)
        or not isinstance(steps_per_loop, int)
        or steps_per_loop < 1
    ):
        raise ValueError(f"steps_per_loop must be an integer >= 1 or None, got {steps_per_loop!r}")
    n = K.shape[0]
    y = y.astype(K.dtype)
    C = jnp.broadcast_to(jnp.asarray(C, K.dtype), (n,))  # per-sample bounds (sample weights)
    mask = mask & (C > 0)  # a zero bound pins a_t = 0: the sample is not in the problem
    diag = jnp.diag(K)

    def select_i(alpha, G):
        """(i, m - M): the maximal violator in I_up and the violation of the pair."""
        up, low, v = violations(y, G, alpha, C, mask)
        vu = jnp.where(up, v, -jnp.inf)
        i = jnp.argmax(vu)
        return i, vu[i] - jnp.min(jnp.where(low, v, jnp.inf))

    def cond(carry):
        alpha, G, it, i, gap = carry
        return (gap > tol) & (it < max_iter)

    def step(carry):
        # i was chosen at the end of the previous step, with the stopping test, so each
        # step makes three reductions over N (j, then the next i and gap), not four.
        alpha, G, it, i, _ = carry
        _, low, v = violations(y, G, alpha, C, mask)
        b = v[i] - v  # b_it > 0 for candidates
        a = diag[i] + diag - 2.0 * K[i]
        a = jnp.where(a > 0, a, TAU)
        score = jnp.where(low & (b > 0), -(b * b) / a, jnp.inf)
        j = jnp.argmin(score)
        d = b[j] / a[j]
        # Box limits on the step d > 0 for a_i += y_i d and a_j -= y_j d.
        lim_i = jnp.where(y[i] > 0, C[i] - alpha[i], alpha[i])
        lim_j = jnp.where(y[j] > 0, alpha[j], C[j] - alpha[j])
        d = jnp.minimum(d, jnp.minimum(lim_i, lim_j))
        # A clipped multiplier is set to its bound exactly: a + (C - a) can miss C by an ulp,
        # which leaves it "free" and selectable again for steps of ~1e-16 (thousands of them
        # on badly scaled data).
        ai = jnp.where(d >= lim_i, jnp.where(y[i] > 0, C[i], 0.0), alpha[i] + y[i] * d)
        aj = jnp.where(d >= lim_j, jnp.where(y[j] > 0, 0.0, C[j]), alpha[j] - y[j] * d)
        alpha = alpha.at[i].set(jnp.clip(ai, 0.0, C[i])).at[j].set(jnp.clip(aj, 0.0, C[j]))
        G = G + d * y * (K[i] - K[j])
        return (alpha, G, it + 1, *select_i(alpha, G))

    def guarded(_, carry):  # a step, or nothing once converged or at the cap
        new = step(carry)
        go = cond(carry)
        return jax.tree_util.tree_map(lambda a, b: jnp.where(go, a, b), new, carry)

    def body(carry):
        if steps_per_loop == 1:
            return step(carry)
        return jax.lax.fori_loop(0, steps_per_loop, guarded, carry, unroll=True)

    if solver == "pallas":
        from kernels.svm_pallas import smo_pallas  # imports Pallas only when it is asked for

        alpha, it, gap = smo_pallas(K, y, p, C, mask, tol, max_iter)
    else:
        alpha0 = jnp.zeros(n, K.dtype)
        G0 = p.astype(K.dtype)
        alpha, _, it, _, gap = jax.lax.while_loop(
            cond, body, (alpha0, G0, jnp.int32(0), *select_i(alpha0, G0))
        )

    # libsvm's rho, from the gradient recomputed exactly: G was updated incrementally in
    # float32 over possibly thousands of steps, and its drift would bias rho.
    G = y * matmul(K, alpha * y) + p
    yG = y * G
    at_upper = alpha >= C
    at_lower = alpha <= 0
    free = mask & ~at_upper & ~at_lower
    ub_set = mask & ((at_upper & (y < 0)) | (at_lower & (y > 0)))
    lb_set = mask & ((at_upper & (y > 0)) | (at_lower & (y < 0)))
    ub = jnp.min(jnp.where(ub_set, yG, jnp.inf))
    lb = jnp.max(jnp.where(lb_set, yG, -jnp.inf))
    n_free = free.sum()
    rho = jnp.where(
        n_free > 0, jnp.where(free, yG, 0.0).sum() / jnp.maximum(n_free, 1), 0.5 * (ub + lb)
    )
    return SVCSolution(jnp.where(mask, alpha, 0.0), rho, it, gap)


@finite("K", "y", "C")
@partial(jax.jit, static_argnames=("max_iter", "steps_per_loop", "solver"))
def smo_svc(
    K: Array,
    y: Array,
    C,
    *,
    mask: Array | None = None,
    tol: float = 1e-3,
    max_iter: int = 100000,
    steps_per_loop: int | None = None,
    solver: str = "xla",
) -> SVCSolution:
    """Solve the binary C-SVC dual for a precomputed kernel.

    Args:
      K: (N, N) kernel matrix.
      y: (N,) labels in {-1, +1}.
      C: () box bound > 0, or (N,) per-sample bounds: C x sample weight, as libsvm
        weights samples (traced: grids of C vmap without recompiling).
      mask: (N,) bool, the samples in the problem (default all).
      tol: stopping tolerance on the maximal violation.
      max_iter: SMO iterations at most (static).
      steps_per_loop: SMO steps per while-loop iteration (static; None: the backend's
        ``default_steps_per_loop``); the solution does not depend on it.
      solver: "xla" (a while loop) or "pallas" (the loop in one GPU kernel, at most
        svm_pallas.MAX_N samples; interpreted on a CPU); the same steps (static).
    """
    n = K.shape[0]
    mask = jnp.ones(n, bool) if mask is None else mask
    return _smo(K, y, -jnp.ones(n, K.dtype), C, mask, tol, max_iter, steps_per_loop, solver)


def class_pairs(n_classes: int) -> tuple[tuple[int, int], ...]:
    """The one-vs-one pairs (a, b), a < b, in libsvm's order."""
    return tuple((a, b) for a in range(n_classes) for b in range(a + 1, n_classes))


@finite("K", "labels", "C")
@partial(jax.jit, static_argnames=("n_classes", "max_iter", "steps_per_loop", "solver"))
def smo_svc_ovo(
    K: Array,
    labels: Array,
    C,
    n_classes: int,
    *,
    mask: Array | None = None,
    tol: float = 1e-3,
    max_iter: int = 100000,
    steps_per_loop: int | None = None,
    solver: str = "xla",
) -> SVCSolution:
    """Multi-class C-SVC, one-vs-one as libsvm: one binary problem per class pair (a, b),
    a labelled +1 and b -1, the others masked out, all pairs in one ``vmap``.

    Args:
      K: (N, N) kernel; labels: (N,) int class index in 0..n_classes-1.
      C: () or (N,) as in ``smo_svc``; n_classes: (static); solver: as ``smo_svc``.

    Returns:
      SVCSolution with a leading pair axis (P = n_classes (n_classes - 1) / 2).
    """
    n = K.shape[0]
    mask = jnp.ones(n, bool) if mask is None else mask
    pairs = jnp.array(class_pairs(n_classes))

    def one(pair):
        a, b = pair[0], pair[1]
        y = jnp.where(labels == a, 1.0, -1.0).astype(K.dtype)
        m = mask & ((labels == a) | (labels == b))
        return _smo(K, y, -jnp.ones(n, K.dtype), C, m, tol, max_iter, steps_per_loop, solver)

    return jax.vmap(one)(pairs)


def ovo_vote(f: Array, n_classes: int) -> Array:
    """(M,) libsvm's one-vs-one vote from (P, M) pair decisions, positive for the pair's
    first class (ties: the lower class)."""
    votes = jnp.zeros((f.shape[1], n_classes), jnp.int32)
    for p, (a, b) in enumerate(class_pairs(n_classes)):
        votes = votes.at[:, a].add(f[p] > 0).at[:, b].add(f[p] <= 0)
    return jnp.argmax(votes, axis=1)


def pair_signs(labels: Array, n_classes: int, dtype=jnp.float32) -> Array:
    """(P, N) y of each one-vs-one pair (a, b): +1 for class a, -1 otherwise."""
    firsts = jnp.array([a for a, _ in class_pairs(n_classes)])
    return jnp.where(labels[None, :] == firsts[:, None], 1.0, -1.0).astype(dtype)


def ovo_predict(K_test_train: Array, labels: Array, sol: SVCSolution, n_classes: int) -> Array:
    """(M,) class by libsvm's vote over the pairs' decisions (ties: the lower class)."""
    y = pair_signs(labels, n_classes, K_test_train.dtype)
    f = matmul(sol.alpha * y, K_test_train.T) - sol.rho[:, None]  # (P, M)
    return ovo_vote(f, n_classes)


class SVRSolution(NamedTuple):
    """A solved epsilon-SVR: coef (N,) = alpha - alpha*, rho (), n_iter (), gap ().
    Prediction: sum_t coef_t K(x_t, x) - rho."""

    coef: Array
    rho: Array
    n_iter: Array
    gap: Array


@finite("K", "z", "C", "epsilon")
@partial(jax.jit, static_argnames=("max_iter", "steps_per_loop", "solver"))
def smo_svr(
    K: Array,
    z: Array,
    C,
    epsilon,
    *,
    mask: Array | None = None,
    tol: float = 1e-3,
    max_iter: int = 100000,
    steps_per_loop: int | None = None,
    solver: str = "xla",
) -> SVRSolution:
    """Solve the epsilon-SVR dual as libsvm does: 2N multipliers (alpha, alpha*) with
    labels (+1, -1), kernel [[K, K], [K, K]] and linear term (epsilon - z, epsilon + z).

    Args:
      K: (N, N) kernel matrix; z: (N,) targets.
      C: () or (N,) per-sample bounds, each bounding both of a sample's multipliers.
      epsilon: () tube half-width. C and epsilon are traced.
      mask, tol, max_iter, steps_per_loop, solver: as ``smo_svc`` (the pallas solver's
        limit counts the 2 N multipliers).
    """
    n = K.shape[0]
    mask = jnp.ones(n, bool) if mask is None else mask
    z = z.astype(K.dtype)
    C = jnp.broadcast_to(jnp.asarray(C, K.dtype), (n,))
    K2 = jnp.block([[K, K], [K, K]])
    y2 = jnp.concatenate([jnp.ones(n, K.dtype), -jnp.ones(n, K.dtype)])
    p2 = jnp.concatenate([epsilon - z, epsilon + z])
    sol = _smo(
        K2,
        y2,
        p2,
        jnp.concatenate([C, C]),
        jnp.concatenate([mask, mask]),
        tol,
        max_iter,
        steps_per_loop,
        solver,
    )
    coef = sol.alpha[:n] - sol.alpha[n:]
    return SVRSolution(coef, sol.rho, sol.n_iter, sol.gap)


def svr_predict(K_test_train: Array, sol: SVRSolution) -> Array:
    """(M,) predictions sum_t coef_t K(x, x_t) - rho for the rows of K (M, N)."""
    return matmul(K_test_train, sol.coef) - sol.rho


def svc_decision(K_test_train: Array, y: Array, sol: SVCSolution) -> Array:
    """(M,) decision values sum_t alpha_t y_t K(x, x_t) - rho for the rows of K (M, N)."""
    return matmul(K_test_train, sol.alpha * y.astype(K_test_train.dtype)) - sol.rho
