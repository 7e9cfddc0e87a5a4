"""Every matrix product the kernels trace asks for full float32
precision (kernels/precision.py): on a CPU this cannot be seen in the numbers, on an
Ampere-or-later GPU the default (TF32) changed the k X-means found."""

import jax
import jax.extend
import jax.numpy as jnp
import numpy as np
import pytest

from kernels import grid_search_cv, kernel_matrix, kmeans, kmedoids, smo_svr, xmeans
from kernels.em import _fit as em_fit
from kernels.precision import PRECISION
from kernels.xmeans_weka import weka_xmeans


def _dot_precisions(jaxpr) -> list:
    """The precision of every dot_general in a closed jaxpr, sub-jaxprs (loops, conds,
    inner jits) included."""
    out = []
    for eqn in jaxpr.eqns:
        if eqn.primitive.name == "dot_general":
            out.append(eqn.params["precision"])
        for sub in jax.extend.core.jaxprs_in_params(eqn.params):
            out += _dot_precisions(sub)
    return out


def _is_highest(precision) -> bool:
    pair = precision if isinstance(precision, tuple) else (precision, precision)
    return all(p == PRECISION for p in pair)


X = np.random.default_rng(0).normal(size=(40, 5)).astype(np.float32)
Y = (X[:, 0] > 0).astype(np.int32)
KEY = jax.random.key(0)

TRACED = {
    "kmeans": lambda: kmeans.__wrapped__(X, 3, KEY),
    "xmeans": lambda: xmeans.__wrapped__(X, KEY, kmax=6),
    "kernel_matrix": lambda: kernel_matrix("rbf", X, X, 0.5),
    "smo_svr": lambda: smo_svr(kernel_matrix("rbf", X, X, 0.5), X[:, 0], 1.0, 0.1),
    "grid_search_cv": lambda: grid_search_cv(X, Y, Cs=(1.0, 10.0), gammas=(0.1, 1.0)),
    "kmedoids": lambda: kmedoids(jnp.abs(X[:, :1] - X[:, 0]), 3, KEY),
    "xmeans_weka": lambda: weka_xmeans(X, jnp.ones(40), jnp.array([0, 1]), jnp.ones((4, 5))),
    "em": lambda: em_fit(X, jnp.ones(40), jnp.int32(2), KEY, kmax=4),
}


@pytest.mark.parametrize("name", sorted(TRACED))
def test_every_matrix_product_is_full_float32(name):
    precisions = _dot_precisions(jax.make_jaxpr(TRACED[name])().jaxpr)
    assert precisions, f"{name} traced no matrix product: the test would prove nothing"
    assert all(_is_highest(p) for p in precisions), precisions
