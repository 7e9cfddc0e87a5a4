"""SVM time: kernels.svm_cv.grid_search_cv and kernels.sklearn.SVC against scikit-learn
(libsvm) on the same machine.

  devjax bench svm [--grid-sizes 500] [--fit-sizes 1000] [--skip-sklearn-above 2000]
      [--dtype float32] [--loop STEPS,GAMMAS[,CS] ...] [--solver xla|pallas ...]

(a) The affordance workload of Stage II: 4 behaviours x 5 folds x an 8 x 8 (C, gamma) grid
    on D = 43 standardised object features, one ``grid_search_cv`` call for all 4
    behaviours, against ``GridSearchCV(SVC(), n_jobs=-1)`` once per behaviour (refit on).
(b) One RBF C-SVC fit (C = 1, gamma = "scale") at N samples: our ``SVC`` against
    scikit-learn's ``SVC`` (default cache, shrinking on: libsvm as researchers run it).

Data: synthetic, seeded: features N(0, 1) with 10 of 43 informative; behaviour b's label is
a noisy non-linear function of a different subset of them (class balance 20-60 %). JAX:
compile reported on its own (first call minus a timed call), then one timed call ending in
``block_until_ready``; scikit-learn: one timed run. Also reported: the best mean CV
accuracy each found (same folds for both) and the agreement of predictions in (b).
``--loop 1,1 --loop 8,8,8`` times (a) once per setting of SMO steps per while-loop
iteration, gammas solved together and (optional) Cs solved together (kernels/svm.py,
kernels/svm_cv.py; default: the backend's). ``--solver xla --solver pallas`` times (a)
with each SMO loop (kernels/svm_pallas.py: the loop inside one GPU kernel), in the same run.
Writes benchmarks/results/bench_svm-*.json (and regenerates RESULTS.md's summary).
"""

from __future__ import annotations

import os
import time

import jax
import numpy as np

from devjax.bench.results import Figure, Report
from kernels.sklearn import SVC
from kernels.svm_cv import grid_search_cv

D = 43
BEHAVIOURS = 4
FOLDS = 5
CS = np.logspace(-1, 2.5, 8)
GAMMAS = np.logspace(-3, 0, 8)


def affordance_data(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """X (n, 43) standardised features and Y (4, n) binary labels, one row per behaviour."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, D))
    Y = np.zeros((BEHAVIOURS, n), int)
    for b in range(BEHAVIOURS):
        cols = rng.choice(10, 4, replace=False)
        w = rng.normal(size=4)
        s = X[:, cols] @ w + np.sin(2 * X[:, cols[0]]) * X[:, cols[1]]
        s += 0.3 * s.std() * rng.normal(size=n)
        Y[b] = s > np.quantile(s, rng.uniform(0.4, 0.8))
    X = (X - X.mean(0)) / X.std(0)
    return X.astype(np.float32), Y


def folds_for(Y: np.ndarray, seed: int = 0) -> np.ndarray:
    """(4, n) stratified fold of each sample, per behaviour (given to both)."""
    from sklearn.model_selection import StratifiedKFold

    folds = np.zeros_like(Y)
    for b, y in enumerate(Y):
        cv = StratifiedKFold(FOLDS, shuffle=True, random_state=seed)
        for k, (_, test) in enumerate(cv.split(np.zeros(len(y)), y)):
            folds[b, test] = k
    return folds


def time_grid_jax(X, Y, folds, steps_per_loop=None, gamma_batch=None, c_batch=None,
                  solver="xla") -> dict:  # fmt: skip
    def run():
        r = grid_search_cv(X, Y, Cs=CS, gammas=GAMMAS, n_splits=FOLDS, folds=folds,
                           steps_per_loop=steps_per_loop, gamma_batch=gamma_batch,
                           c_batch=c_batch, solver=solver)  # fmt: skip
        return jax.block_until_ready(r)

    t0 = time.perf_counter()
    run()
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    r = run()
    wall = time.perf_counter() - t0
    best = np.asarray(r.mean_scores).reshape(BEHAVIOURS, -1).max(1)
    return {"wall_s": wall, "compile_s": first - wall, "best_cv_accuracy": best.tolist(),
            "steps_per_loop": steps_per_loop, "gamma_batch": gamma_batch,
            "c_batch": c_batch, "solver": solver}  # fmt: skip


def try_grid_jax(X, Y, folds, steps_per_loop, gamma_batch, c_batch, solver) -> dict:
    """time_grid_jax; a failure of the pallas solver (a kernel the card's compiler rejects,
    or one out of registers) is recorded with its message instead of ending the run, so the
    XLA figures of the same run are kept."""
    try:
        return time_grid_jax(X, Y, folds, steps_per_loop, gamma_batch, c_batch, solver)
    except Exception as e:  # reported in the output and the JSON
        if solver == "xla":
            raise
        return {"solver": solver, "error": f"{type(e).__name__}: {str(e)[:2000]}"}


def parse_loop(spec: str) -> tuple[int | None, int | None, int | None]:
    """ "STEPS,GAMMAS[,CS]" (each may be "default") into grid_search_cv's loop settings:
    steps_per_loop, gamma_batch, c_batch."""
    try:
        values = spec.split(",")
        if len(values) not in (2, 3):
            raise ValueError
        out = tuple(None if v == "default" else int(v) for v in values)
        return out if len(out) == 3 else (*out, None)
    except ValueError:
        raise ValueError(
            f"--loop wants STEPS,GAMMAS[,CS] (integers or 'default'), got {spec!r}"
        ) from None


def time_grid_sklearn(X, Y, folds) -> dict:
    from sklearn.model_selection import GridSearchCV, PredefinedSplit
    from sklearn.svm import SVC as SkSVC

    t0 = time.perf_counter()
    best = []
    for b, y in enumerate(Y):
        gs = GridSearchCV(
            SkSVC(kernel="rbf"),
            {"C": CS, "gamma": GAMMAS},
            cv=PredefinedSplit(folds[b]),
            n_jobs=-1,
            refit=True,
        ).fit(X, y)
        best.append(float(gs.best_score_))
    return {"wall_s": time.perf_counter() - t0, "best_cv_accuracy": best, "n_jobs": os.cpu_count()}


def time_fit(n: int, dtype: str, skip_sklearn: bool) -> dict:
    X, Y = affordance_data(n, seed=n)
    y = Y[0]
    est = SVC(dtype=dtype)
    t0 = time.perf_counter()
    est.fit(X, y)
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    est.fit(X, y)  # fit ends in NumPy arrays: the device work is done when it returns
    wall = time.perf_counter() - t0
    out = {"n": n, "jax": {"wall_s": wall, "compile_s": first - wall, "n_sv": len(est.support_),
                           "n_iter": int(est.n_iter_[0])}}  # fmt: skip
    if not skip_sklearn:
        from sklearn.svm import SVC as SkSVC

        t0 = time.perf_counter()
        ref = SkSVC().fit(X, y)
        out["sklearn"] = {"wall_s": time.perf_counter() - t0, "n_sv": len(ref.support_),
                          "n_iter": int(ref.n_iter_[0])}  # fmt: skip
        test, _ = affordance_data(min(n, 5000), seed=n + 1)
        out["prediction_agreement"] = float((est.predict(test) == ref.predict(test)).mean())
    return out


def run(args) -> Report:
    loops = [parse_loop(v) for v in args.loop] or [(None, None, None)]
    runs = [(*loop, solver) for loop in loops for solver in args.solver or ["xla"]]
    device = jax.devices()[0].device_kind
    grid, fits, rows, figures = [], [], [], []
    for n in args.grid_sizes:
        X, Y = affordance_data(n)
        folds = folds_for(Y)
        res = {"n": n, "jax": [try_grid_jax(X, Y, folds, *run) for run in runs]}
        if n <= args.skip_sklearn_above:
            res["sklearn"] = time_grid_sklearn(X, Y, folds)
        for jx in res["jax"]:
            if "error" in jx:
                figures.append(Figure(f"SVM grid search, N={n}, {jx['solver']} solver",
                                      "failed", jx["error"][:80], None, device, None))  # fmt: skip
                continue
            settings = (jx["steps_per_loop"], jx["gamma_batch"], jx["c_batch"])
            loop = ("" if settings == (None, None, None) else
                    f", {jx['steps_per_loop'] or 'default'} steps per loop, gamma batch "
                    f"{jx['gamma_batch'] or 'default'}, C batch "
                    f"{jx['c_batch'] or 'default'}")  # fmt: skip
            if jx["solver"] != "xla":
                loop += f", SMO loop in one {jx['solver']} kernel"
            what = f"SVM grid search 4 x 5 folds x 8 x 8, N={n}, D=43{loop} (s)"
            if "sklearn" in res:
                ratio = res["sklearn"]["wall_s"] / jx["wall_s"]
                jx["speedup"] = ratio
                rows.append((f"SVM grid search speed-up over scikit-learn GridSearchCV(n_jobs=-1, "
                             f"{os.cpu_count()} cores), 4 x 5 x 8 x 8, D=43{loop}", f"{ratio:.2f}",
                             str(n)))  # fmt: skip
                figures.append(Figure(what, f"{jx['wall_s']:.2f}",
                                      f"scikit-learn GridSearchCV {res['sklearn']['wall_s']:.2f}",
                                      ratio, device, jx["compile_s"]))  # fmt: skip
            else:
                figures.append(Figure(what, f"{jx['wall_s']:.2f}", "scikit-learn skipped at "
                                      "this size", None, device, jx["compile_s"]))  # fmt: skip
            rows.append((f"SVM grid search time, JAX on {device} (4 behaviours x 5 folds x 8 x 8 "
                         f"grid, D=43{loop})", f"{jx['wall_s']:.2f} s", str(n)))  # fmt: skip
        grid.append(res)
    for n in args.fit_sizes:
        res = time_fit(n, args.dtype, n > args.skip_sklearn_fit_above)
        what = f"SVC fit, N={n}, D=43, {args.dtype} (s)"
        if "sklearn" in res:
            ratio = res["sklearn"]["wall_s"] / res["jax"]["wall_s"]
            res["speedup"] = ratio
            rows.append((f"SVC fit speed-up over scikit-learn SVC ({args.dtype}, D=43)",
                         f"{ratio:.2f}", str(n)))  # fmt: skip
            figures.append(Figure(what, f"{res['jax']['wall_s']:.2f}",
                                  f"scikit-learn SVC {res['sklearn']['wall_s']:.2f} (predictions "
                                  f"agree {res['prediction_agreement']:.1%})", ratio, device,
                                  res["jax"]["compile_s"]))  # fmt: skip
        else:
            figures.append(Figure(what, f"{res['jax']['wall_s']:.2f}", "scikit-learn skipped at "
                                  "this size", None, device, res["jax"]["compile_s"]))  # fmt: skip
        rows.append((f"SVC fit time, JAX on {device} ({args.dtype}, D=43)",
                     f"{res['jax']['wall_s']:.2f} s", str(n)))  # fmt: skip
        fits.append(res)
    payload = {"device": device, "dtype": args.dtype, "grid_search": grid, "fit": fits}
    return Report("bench_svm", payload, rows, figures)
