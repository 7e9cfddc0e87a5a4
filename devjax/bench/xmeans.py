"""X-means time and the k it finds: kernels.xmeans against pyclustering's xmeans (C++ core)
and scikit-learn KMeans swept over k with BIC.

  devjax bench xmeans [--sizes 1000 10000] [--dims 16] [--kmax 20] [--true-k 8]
      [--skip-sklearn-above 20000] [--phases]

Data: Gaussian blobs (``--true-k`` centres, unit variance, well separated). JAX: compile
reported on its own (first call), then the mean of 3 timed calls ending in
``block_until_ready``. pyclustering (the ``bench`` extra): k-means++ initial 2 centres,
``ccore=True``, one timed run. scikit-learn: KMeans(n_init=1) for k = 1..kmax, the k with
the best BIC (the kernels' formula) kept; time of the whole sweep. pyclustering 0.10 calls
``np.warnings``, which numpy 2 removed; it is restored here, in the benchmark only.
``--phases`` also times the parts of one X-means round at the true k, each jitted on its
own: one Lloyd iteration, a whole improve-params (Lloyd to tolerance from k-means++ seeds)
and one improve-structure (every cluster's local 2-means and its criterion). Writes
benchmarks/results/bench_xmeans-*.json (and regenerates RESULTS.md's summary).
"""

from __future__ import annotations

import importlib
import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from devjax.bench.results import Figure, Report
from kernels.kmeans import absolute_tol, kmeans_plusplus, lloyd
from kernels.xmeans import bic_score, xmeans

# The improve-structure step, jitted here on its own for --phases (the package exports only
# the public xmeans function under that name).
_split_all = importlib.import_module("kernels.xmeans")._split_all


def blobs(n: int, d: int, k: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    centers = rng.normal(size=(k, d)) * 10.0 / np.sqrt(min(d, 16)) * 4
    y = rng.integers(0, k, n)
    return (centers[y] + rng.normal(size=(n, d))).astype(np.float32), y


def time_jax(X: np.ndarray, kmax: int) -> dict:
    t0 = time.perf_counter()
    r = xmeans(X, jax.random.key(0), kmax=kmax)
    jax.block_until_ready(r)
    first = time.perf_counter() - t0
    walls = []
    for i in range(3):
        t0 = time.perf_counter()
        r = xmeans(X, jax.random.key(i + 1), kmax=kmax)
        jax.block_until_ready(r)
        walls.append(time.perf_counter() - t0)
    wall = float(np.mean(walls))
    # Improve-structure rounds run (each a local 2-means of every cluster and a Lloyd pass
    # over all): with the wall time, where the time goes.
    return {"wall_s": wall, "compile_s": first - wall, "k": int(r.n_clusters),
            "rounds": int(r.n_rounds)}  # fmt: skip


def _ms(fn, *args) -> float:
    """Milliseconds of one call of jit(fn), after a compiling call."""
    f = jax.jit(fn)
    jax.block_until_ready(f(*args))
    t0 = time.perf_counter()
    jax.block_until_ready(f(*args))
    return 1e3 * (time.perf_counter() - t0)


def time_phases(X: np.ndarray, kmax: int, k: int) -> dict:
    """ms of an X-means round's parts with k of kmax slots active (see the docstring)."""
    X = jnp.asarray(X)
    w = jnp.ones(X.shape[0], X.dtype)
    tol = absolute_tol(X, w, 1e-4)
    active = jnp.arange(kmax) < k
    seeds = (
        jnp.zeros((kmax, X.shape[1]), X.dtype)
        .at[:k]
        .set(kmeans_plusplus(X, k, jax.random.key(0), w))
    )
    sol = lloyd(X, w, seeds, 300, tol, active)
    return {
        "k": k,
        "lloyd_iteration_ms": _ms(lambda c: lloyd(X, w, c, 1, tol, active).centers, seeds),
        "improve_params_ms": _ms(lambda c: lloyd(X, w, c, 300, tol, active).centers, seeds),
        "improve_params_iterations": int(sol.n_iter),
        "improve_structure_ms": _ms(
            lambda c, lab: _split_all(
                X, w, c, active, lab, jax.random.key(1), "bic", 0.9, 0.9, 300, tol
            )[1],
            sol.centers,
            sol.labels,
        ),
    }


def time_pyclustering(X: np.ndarray, kmax: int) -> dict | None:
    np.warnings = warnings  # pyclustering 0.10 on numpy 2
    try:
        from pyclustering.cluster.center_initializer import kmeans_plusplus_initializer
        from pyclustering.cluster.xmeans import xmeans as pc_xmeans
    except ImportError:
        return None
    data = X.astype(np.float64)
    t0 = time.perf_counter()
    init = kmeans_plusplus_initializer(data, 2, random_state=0).initialize()
    model = pc_xmeans(data, init, kmax, ccore=True)
    model.process()
    return {"wall_s": time.perf_counter() - t0, "k": len(model.get_clusters())}


def time_sklearn(X: np.ndarray, kmax: int) -> dict:
    from sklearn.cluster import KMeans

    KMeans(2, n_init=1, random_state=0).fit(X[:100])  # its first call's start-up, untimed
    for k in range(1, kmax + 1):  # the score is the kernels' (JAX): its compiles, untimed
        float(bic_score(np.ones(k), np.full(k, 2.0), X.shape[1]))
    t0 = time.perf_counter()
    best_k, best = 1, -np.inf
    for k in range(1, kmax + 1):
        km = KMeans(k, n_init=1, random_state=0).fit(X)
        d = ((X - km.cluster_centers_[km.labels_]) ** 2).sum(1)
        sse = np.bincount(km.labels_, weights=d, minlength=k)
        cnt = np.bincount(km.labels_, minlength=k).astype(np.float64)
        score = float(bic_score(sse, cnt, X.shape[1]))
        if score > best:
            best_k, best = k, score
    return {"wall_s": time.perf_counter() - t0, "k": best_k}


def run(args) -> Report:
    device = jax.devices()[0].device_kind
    runs, rows, figures = [], [], []
    for n in args.sizes:
        for d in args.dims:
            X, _ = blobs(n, d, args.true_k, seed=n + d)
            res = {"n": n, "d": d, "true_k": args.true_k, "jax": time_jax(X, args.kmax)}
            if n <= args.skip_pyclustering_above:
                res["pyclustering"] = time_pyclustering(X, args.kmax)
            if n <= args.skip_sklearn_above:
                res["sklearn_bic_sweep"] = time_sklearn(X, args.kmax)
            if args.phases:
                res["phases"] = time_phases(X, args.kmax, args.true_k)
            runs.append(res)
            jx = res["jax"]
            pc, sk = res.get("pyclustering"), res.get("sklearn_bic_sweep")
            found = f"k found {jx['k']} of {args.true_k}"
            what = f"X-means, N={n}, D={d}, kmax={args.kmax} (s; {found})"
            if pc:
                ratio = pc["wall_s"] / jx["wall_s"]
                rows.append((f"X-means speed-up over pyclustering (N={n}, D={d}, kmax={args.kmax})",
                             f"{ratio:.1f}", str(n)))  # fmt: skip
                figures.append(Figure(what, f"{jx['wall_s']:.3f}",
                                      f"pyclustering (C++) {pc['wall_s']:.3f} (k={pc['k']})",
                                      ratio, device, jx["compile_s"]))  # fmt: skip
            else:
                figures.append(Figure(what, f"{jx['wall_s']:.3f}", "pyclustering not installed "
                                      "(pip install 'devjax[bench]')", None, device,
                                      jx["compile_s"]))  # fmt: skip
            if sk:
                figures.append(Figure(f"X-means against a k-means sweep with BIC, N={n}, D={d} (s)",
                                      f"{jx['wall_s']:.3f}",
                                      f"scikit-learn KMeans k=1..{args.kmax} {sk['wall_s']:.3f} "
                                      f"(k={sk['k']})", sk["wall_s"] / jx["wall_s"], device,
                                      jx["compile_s"]))  # fmt: skip
            rows.append(
                (
                    f"X-means time, JAX on {device} (N={n}, D={d}, kmax={args.kmax}; k found "
                    f"{jx['k']} of {args.true_k})",
                    f"{jx['wall_s']:.3f} s",
                    str(n),
                )
            )
    return Report("bench_xmeans", {"device": device, "runs": runs}, rows, figures)
