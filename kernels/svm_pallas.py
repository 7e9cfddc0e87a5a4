"""SMO in one GPU kernel: the loop of kernels/svm.py with every step inside a Pallas kernel.

Why: ``_smo`` in kernels/svm.py is one ``lax.while_loop`` of tiny steps. On a GPU each XLA
loop iteration costs its kernel launches and a read of the predicate by the host, far more
than a step's arithmetic, and a batch of problems runs every problem for as many steps as
its slowest one needs; Stage II's grid search is thousands of such problems. Here one
program of the kernel solves one problem: its vectors (alpha, the gradient, labels, bounds:
N each) stay in the program's registers, the loop never leaves the card, and a finished
problem's program simply ends while the others go on. What that buys on a card is measured
in benchmarks/RESULTS.md ("SVM").

The algorithm is kernels/svm.py's, step for step: libsvm's WSS3 pair (i the maximal violator
in I_up, j by the second-order gain over I_low), the clipped Newton step, the stopping rule
m - M <= tol, the same ties (the lowest index). Reading one element of a register vector
is a masked sum (``pick``) and argmax a max then the lowest index attaining it, because a
Triton program has no dynamic indexing into registers (so the inputs, read-only in memory,
are read by scalar loads instead: 3 such sums a step are left); the kernel matrix stays in
global memory and each step loads rows i and j of it.

Shapes: the problem is padded to a power of two (Triton's block sizes), with the padding
out of the problem (bound 0); at most MAX_N samples (the vectors must fit a program's
registers). ``smo_pallas`` solves one problem; ``jax.vmap`` of it (Pallas's batching rule)
runs one program per problem, with a shared (unbatched) kernel matrix read by all.

On a CPU (tests) the kernel runs in Pallas's interpret mode, which executes the same kernel
body as XLA operations.

Pallas's Triton backend is marked deprecated in favour of Mosaic GPU from JAX 0.11: this
kernel will need porting when Triton goes.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
from jax import Array
from jax.experimental import pallas as pl

from kernels._smo import TAU, violations

MAX_N = 4096  # padded samples a program holds in registers (SVR: 2 N multipliers)


def padded(n: int) -> int:
    """The power of two (at least 16) a problem of n multipliers is padded to."""
    return max(16, 1 << (n - 1).bit_length())


def _num_warps(n: int) -> int:
    """Warps per program: 8 elements of each vector a thread (2,048: 8 warps; 4,096: 16),
    so that the dozen vectors a step keeps live fit the registers of a thread (a first
    choice: measured at 8 warps only, N = 2,048, not tuned)."""
    return min(16, max(1, n // (32 * 8)))


def _kernel(K_ref, diag_ref, y_ref, p_ref, C_ref, tol_ref, alpha_ref, it_ref, gap_ref, *,
            n: int, max_iter: int):  # fmt: skip
    """One problem: (n,) vectors in, alpha (n,), iterations (1,) and final gap (1,) out."""
    idx = jax.lax.broadcasted_iota(jnp.int32, (n,), 0)
    diag, y, p, C = diag_ref[...], y_ref[...], p_ref[...], C_ref[...]
    tol = jnp.max(tol_ref[...])
    inside = C > 0  # padding and masked-out samples have bound 0
    inf = jnp.float32(jnp.inf)

    def pick(x, k):  # x[k] of a register vector: one nonzero term, so the sum is exact
        return jnp.sum(jnp.where(idx == k, x, jnp.zeros_like(x)))

    def load(ref, *k):  # ref[k] of an input in memory: a scalar load, no reduction
        return jnp.sum(ref[tuple(pl.ds(e, 1) for e in k)])

    def first_min(x):  # (argmin, min) with the lowest index among ties, as jnp.argmin
        lo = jnp.min(x)
        return jnp.min(jnp.where(x == lo, idx, n)), lo

    def select_i(alpha, G):
        """i, v_i = -y_i G_i and the violation m - M of the maximal violating pair."""
        up, low, v = violations(y, G, alpha, C, inside)
        i, neg_m = first_min(jnp.where(up, -v, inf))  # argmax of v over I_up
        big_m = jnp.min(jnp.where(low, v, inf))
        return i, -neg_m, -neg_m - big_m

    def cond(carry):
        _, _, it, _, _, gap = carry
        return (gap > tol) & (it < max_iter)

    def step(carry):
        alpha, G, it, i, vi, _ = carry
        _, low, v = violations(y, G, alpha, C, inside)
        b = vi - v
        Ki = K_ref[pl.ds(i, 1), :].reshape(n)
        Kii = load(diag_ref, i)
        a = Kii + diag - 2.0 * Ki
        a = jnp.where(a > 0, a, TAU)
        j, _ = first_min(jnp.where(low & (b > 0), -(b * b) / a, inf))
        yi, yj = load(y_ref, i), load(y_ref, j)
        Ci, Cj = load(C_ref, i), load(C_ref, j)
        # b_j and a_j as the vectors above have them (the same operations, the same bits).
        a_j = Kii + load(diag_ref, j) - 2.0 * load(K_ref, i, j)
        a_j = jnp.where(a_j > 0, a_j, TAU)
        d = (vi - (-yj * pick(G, j))) / a_j
        ai, aj = pick(alpha, i), pick(alpha, j)
        lim_i = jnp.where(yi > 0, Ci - ai, ai)
        lim_j = jnp.where(yj > 0, aj, Cj - aj)
        d = jnp.minimum(d, jnp.minimum(lim_i, lim_j))
        # A clipped multiplier lands on its bound exactly (kernels/svm.py says why).
        new_i = jnp.where(d >= lim_i, jnp.where(yi > 0, Ci, 0.0), ai + yi * d)
        new_j = jnp.where(d >= lim_j, jnp.where(yj > 0, 0.0, Cj), aj - yj * d)
        alpha = jnp.where(idx == i, jnp.clip(new_i, 0.0, Ci), alpha)
        alpha = jnp.where(idx == j, jnp.clip(new_j, 0.0, Cj), alpha)
        Kj = K_ref[pl.ds(j, 1), :].reshape(n)
        G = G + d * y * (Ki - Kj)
        return (alpha, G, it + 1, *select_i(alpha, G))

    alpha0 = jnp.zeros((n,), jnp.float32)
    alpha, _, it, _, _, gap = jax.lax.while_loop(
        cond, step, (alpha0, p, jnp.int32(0), *select_i(alpha0, p))
    )
    alpha_ref[...] = alpha
    it_ref[...] = jnp.full((1,), it, jnp.int32)
    gap_ref[...] = jnp.full((1,), gap, jnp.float32)


def smo_pallas(K: Array, y: Array, p: Array, C: Array, mask: Array, tol, max_iter: int,
               interpret: bool | None = None) -> tuple[Array, Array, Array]:  # fmt: skip
    """SMO on min 1/2 a^T Q a + p^T a, 0 <= a <= C, y^T a = 0 (Q_ij = y_i y_j K_ij), as
    kernels/svm.py's loop, in one Pallas kernel.

    Args:
      K: (N, N) float32 kernel matrix (shared when vmapped: not batched, read by all; a
        batched one, one per gamma say, is one per program's batch index).
      y: (N,) labels +-1; p: (N,) linear term; C: (N,) bounds; mask: (N,) bool samples in
        the problem. N <= MAX_N.
      tol: () stopping tolerance (traced); max_iter: step cap (static).
      interpret: run in Pallas's interpret mode (default: on a CPU).

    Returns:
      alpha (N,) (0 outside the mask), n_iter () int32, gap () the final m - M.
    """
    n = K.shape[0]
    size = padded(n)
    if size > MAX_N:
        raise ValueError(
            f"the pallas solver holds at most {MAX_N} multipliers a problem (padded to a power "
            f"of two), got {n}: use solver='xla'"
        )
    if K.dtype != jnp.float32:
        raise ValueError(f"the pallas solver works in float32, got a {K.dtype} kernel matrix")
    if interpret is None:
        interpret = jax.default_backend() == "cpu"
    pad = size - n
    f32 = jnp.float32
    K = jnp.pad(K, ((0, pad), (0, pad)))
    bound = jnp.where(mask & (C > 0), C, 0.0).astype(f32)
    args = (
        K,
        jnp.diagonal(K),
        jnp.pad(y.astype(f32), (0, pad), constant_values=1.0),
        jnp.pad(p.astype(f32), (0, pad)),
        jnp.pad(bound, (0, pad)),
        jnp.reshape(jnp.asarray(tol, f32), (1,)),
    )
    kernel = partial(_kernel, n=size, max_iter=int(max_iter))
    params = {} if interpret else {"compiler_params": _triton_params(size)}
    alpha, it, gap = pl.pallas_call(
        kernel,
        out_shape=(
            jax.ShapeDtypeStruct((size,), f32),
            jax.ShapeDtypeStruct((1,), jnp.int32),
            jax.ShapeDtypeStruct((1,), f32),
        ),
        interpret=interpret,
        name="smo",
        **params,
    )(*args)
    return alpha[:n], it[0], gap[0]


def _triton_params(size: int):
    from jax.experimental.pallas import triton as pltriton

    return pltriton.CompilerParams(num_warps=_num_warps(size), num_stages=1)
