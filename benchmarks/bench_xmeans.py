"""X-means time and the k it finds: kernels.xmeans against pyclustering's xmeans (C++ core)
and scikit-learn KMeans swept over k with BIC.

  python benchmarks/bench_xmeans.py [--sizes 1000 10000 100000] [--dims 16 400]
      [--kmax 20] [--true-k 8] [--skip-sklearn-above 20000] [--phases]

Data: Gaussian blobs (``--true-k`` centres, unit variance, well separated). JAX: compile
reported on its own (first call), then the mean of 3 timed calls ending in
``block_until_ready``. pyclustering: k-means++ initial 2 centres, ``ccore=True``, one timed
run. scikit-learn: KMeans(n_init=1) for k = 1..kmax, the k with the best BIC (the kernels'
formula) kept; time of the whole sweep. pyclustering 0.10 calls ``np.warnings``, which
numpy 2 removed; it is restored here, in the benchmark only. ``--phases`` also times the
parts of one X-means round at the true k, each jitted on its own: one Lloyd iteration, a
whole improve-params (Lloyd to tolerance from k-means++ seeds) and one improve-structure
(every cluster's local 2-means and its criterion). Writes
benchmarks/results/bench_xmeans-*.json (and regenerates RESULTS.md's summary).
"""

from __future__ import annotations

import argparse
import importlib
import time
import warnings

import jax
import jax.numpy as jnp
import numpy as np

import _results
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


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000])
    p.add_argument("--dims", type=int, nargs="+", default=[16, 400])
    p.add_argument("--kmax", type=int, default=20)
    p.add_argument("--true-k", type=int, default=8)
    p.add_argument("--skip-sklearn-above", type=int, default=20000)
    p.add_argument("--skip-pyclustering-above", type=int, default=10**9)
    p.add_argument("--phases", action="store_true", help="also time one round's parts")
    p.add_argument("--no-write", action="store_true")
    args = p.parse_args()
    device = jax.devices()[0].device_kind
    runs, rows = [], []
    for n in args.sizes:
        for d in args.dims:
            X, _ = blobs(n, d, args.true_k, seed=n + d)
            res = {"n": n, "d": d, "true_k": args.true_k, "jax": time_jax(X, args.kmax)}
            if n <= args.skip_pyclustering_above:
                res["pyclustering"] = time_pyclustering(X, args.kmax)
            if n <= args.skip_sklearn_above:
                res["sklearn_bic_sweep"] = time_sklearn(X, args.kmax)
            if args.phases:
                res["phases"] = ph = time_phases(X, args.kmax, args.true_k)
                print(
                    f"N {n:7d} D {d:4d}  phases at k={ph['k']}: Lloyd iteration "
                    f"{ph['lloyd_iteration_ms']:.2f} ms, improve-params "
                    f"{ph['improve_params_ms']:.1f} ms ({ph['improve_params_iterations']} "
                    f"iterations), improve-structure {ph['improve_structure_ms']:.1f} ms",
                    flush=True,
                )
            runs.append(res)
            line = (f"N {n:7d} D {d:4d}  jax {res['jax']['wall_s']:8.3f} s (k={res['jax']['k']}, "
                    f"{res['jax']['rounds']} rounds)")  # fmt: skip
            pc = res.get("pyclustering")
            if pc:
                ratio = pc["wall_s"] / res["jax"]["wall_s"]
                line += f"  pyclustering {pc['wall_s']:8.3f} s (k={pc['k']}, x{ratio:.1f})"
                rows.append(
                    (
                        f"X-means speed-up over pyclustering (N={n}, D={d}, kmax={args.kmax})",
                        f"{ratio:.1f}",
                        str(n),
                    )
                )
            sk = res.get("sklearn_bic_sweep")
            if sk:
                line += f"  sklearn sweep {sk['wall_s']:8.3f} s (k={sk['k']})"
            print(line + f"  compile {res['jax']['compile_s']:.1f} s", flush=True)
            rows.append(
                (
                    f"X-means time, JAX on {device} (N={n}, D={d}, kmax={args.kmax}; k found "
                    f"{res['jax']['k']} of {args.true_k})",
                    f"{res['jax']['wall_s']:.3f} s",
                    str(n),
                )
            )
    if not args.no_write:
        path = _results.write("bench_xmeans", {"device": device, "runs": runs}, rows)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
