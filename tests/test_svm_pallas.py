"""The SMO loop inside one Pallas kernel (kernels/svm_pallas.py) against the XLA loop of
kernels/svm.py: the same steps, so the same multipliers, iteration counts and rho, for
C-SVC, epsilon-SVR, masks, per-sample bounds, the iteration cap and a vmapped batch; the
grid search gives the same scores. On a CPU the kernel runs in Pallas's interpret mode;
that it lowers for a GPU (to Triton) is checked here too, without one."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kernels.precision import matmul
from kernels.svm import rbf_kernel, smo_svc, smo_svr
from kernels.svm_cv import grid_search_cv
from kernels.svm_pallas import MAX_N, padded, smo_pallas


def _problem(n, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 4)).astype(np.float32)
    y = np.where(X[:, 0] + 0.6 * rng.normal(size=n) > 0, 1.0, -1.0).astype(np.float32)
    K = rbf_kernel(jnp.asarray(X), jnp.asarray(X), 0.3)
    return X, K, jnp.asarray(y)


def _same(a, b):
    def multipliers(sol):
        return np.asarray(sol.alpha if hasattr(sol, "alpha") else sol.coef)

    np.testing.assert_array_equal(multipliers(a), multipliers(b))
    assert int(a.n_iter) == int(b.n_iter)
    assert float(a.rho) == float(b.rho)


@pytest.mark.parametrize("n,C,max_iter", [(150, 0.7, 100000), (150, 20.0, 100000), (97, 5.0, 23)])
def test_svc_takes_the_xla_loops_steps(n, C, max_iter):
    """Same multipliers to the bit, same step count (also when the cap stops it), same rho;
    n = 97 pads to 128 (the padding must stay out of the problem)."""
    _, K, y = _problem(n)
    mask = jnp.asarray(np.random.default_rng(1).uniform(size=n) < 0.85)
    xla, pal = (smo_svc(K, y, C, mask=mask, max_iter=max_iter, solver=s) for s in ("xla", "pallas"))
    _same(xla, pal)
    assert int(pal.n_iter) <= max_iter
    assert np.all(np.asarray(pal.alpha)[~np.asarray(mask)] == 0)


def test_svr_and_per_sample_bounds_take_the_same_steps():
    X, K, _ = _problem(80, seed=2)
    z = jnp.asarray(np.sin(X[:, 0]) + 0.1 * X[:, 1])
    xla, pal = (smo_svr(K, z, 3.0, 0.05, solver=s) for s in ("xla", "pallas"))
    _same(xla, pal)
    _, K, y = _problem(120, seed=3)
    bounds = jnp.asarray(np.random.default_rng(4).uniform(0.0, 4.0, size=120))  # weights x C
    xla, pal = (smo_svc(K, y, bounds, solver=s) for s in ("xla", "pallas"))
    _same(xla, pal)


def test_a_vmapped_batch_is_one_program_per_problem_with_a_shared_kernel():
    _, K, y = _problem(100, seed=5)
    Cs = jnp.array([0.3, 3.0, 30.0])
    solve = jax.jit(jax.vmap(lambda C: smo_svc(K, y, C, solver="pallas")))
    batch = solve(Cs)
    for k, C in enumerate(Cs):
        one = smo_svc(K, y, C, solver="xla")
        np.testing.assert_array_equal(np.asarray(batch.alpha[k]), np.asarray(one.alpha))
        assert int(batch.n_iter[k]) == int(one.n_iter)


def test_grid_search_gives_the_same_scores():
    rng = np.random.default_rng(6)
    X = rng.normal(size=(90, 6)).astype(np.float32)
    Y = np.stack([(X[:, 0] > 0), (X[:, 1] + X[:, 2] > 0.3)]).astype(int)

    # One gamma and C at a time (a CPU's default), and all together as on a GPU: there the
    # kernel matrices are batched too, one per gamma, under the same pallas_call. (Batching
    # changes XLA's fusions and so the last bits of the scores, by 6e-8 here: each is
    # compared with the XLA loop's at the same batching.)
    def search(solver, batch):
        grid = {"Cs": [0.5, 8.0], "gammas": [0.05, 0.5], "gamma_batch": batch, "c_batch": batch}
        return grid_search_cv(X, Y, n_splits=3, solver=solver, **grid)

    for batch in (1, 2):
        xla, pallas = search("xla", batch), search("pallas", batch)
        np.testing.assert_array_equal(np.asarray(xla.scores), np.asarray(pallas.scores))
        np.testing.assert_array_equal(np.asarray(xla.dual_coef), np.asarray(pallas.dual_coef))
    with pytest.raises(ValueError, match="solver"):
        grid_search_cv(X, Y, n_splits=3, solver="triton")


def test_it_lowers_to_triton_for_a_gpu():
    """The kernel's lowering for CUDA (Pallas to Triton IR) runs on any machine: a construct
    Triton cannot express fails here, not first on the card."""
    _, K, y = _problem(64)
    p, C, mask = -jnp.ones(64), jnp.full(64, 1.0), jnp.ones(64, bool)

    def batch(Cs):
        return jax.vmap(lambda c: smo_pallas(K, y, p, C * c, mask, 1e-3, 1000, interpret=False))(Cs)

    lowered = jax.jit(batch).trace(jnp.ones(3)).lower(lowering_platforms=("cuda",))
    assert "triton" in lowered.as_text()


def test_bad_input_is_a_clear_error():
    _, K, y = _problem(20)
    with pytest.raises(ValueError, match="solver"):
        smo_svc(K, y, 1.0, solver="cuda")
    assert padded(MAX_N) == MAX_N and padded(MAX_N + 1) > MAX_N
    big = MAX_N + 1
    with pytest.raises(ValueError, match="float32"):
        smo_pallas(K.astype(jnp.float16), y, -jnp.ones(20), jnp.ones(20), jnp.ones(20, bool),
                   1e-3, 10)  # fmt: skip
    with pytest.raises(ValueError, match="at most"):
        smo_pallas(jnp.zeros((big, big)), jnp.ones(big), -jnp.ones(big), jnp.ones(big),
                   jnp.ones(big, bool), 1e-3, 10)  # fmt: skip


@pytest.mark.gpu
@pytest.mark.skipif(jax.default_backend() == "cpu", reason="needs an accelerator")
def test_on_the_card_the_compiled_kernel_solves_what_the_xla_loop_does():
    """Compiled by Triton (not interpreted), a batch of problems against the XLA loop on the
    same card: the two compilers may round a step differently, so decision values within
    the libsvm-parity bound (tests/test_svm.py) rather than bit equality."""
    _, K, y = _problem(1500, seed=7)
    Cs = jnp.array([0.1, 1.0, 10.0, 100.0])

    def solve(solver):
        return jax.vmap(lambda C: smo_svc(K, y, C, solver=solver))(Cs)

    xla, pallas = solve("xla"), solve("pallas")
    f_xla = np.asarray(matmul(K, (xla.alpha * y).T) - xla.rho)
    f_pal = np.asarray(matmul(K, (pallas.alpha * y).T) - pallas.rho)
    scale = np.abs(f_xla).max(0)
    assert (np.abs(f_pal - f_xla).max(0) <= 1e-3 * scale).all()
    assert np.all(np.asarray(pallas.gap) <= 1e-3)
