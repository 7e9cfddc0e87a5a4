"""One round of active exploration's scoring (kernels/acquisition.py, issue 51): a committee
of RBF C-SVCs votes on M candidates, their vote entropy scores them, and a diverse batch of
B is picked; against the same arithmetic in NumPy.

  devjax bench acquisition [--candidates 100000] [--rows 1000] [--members 5] [--batch 64]
      [--weight 0.5]

The committee: ``--members`` bootstrap resamples (``bootstrap_counts``) of ``--rows``
training rows of 46 inputs (the effect predictors' 43 features and an end), fitted as one
vmapped ``smo_svc`` with the counts as per-sample C. Its fit is timed on its own. The
candidates are fresh rows of the same distribution. The peer scores them with the fitted
committee's multipliers in NumPy (float64) and picks by the same greedy rule
(``select_diverse``), so both do the same work; the figures are the best of ``--repeats``
timed calls after a first (compiling) one, ending in ``block_until_ready``. Also reported:
how many of the batch's picks the two agree on (float32 against float64 can reorder near
ties). Writes benchmarks/results/bench_acquisition-*.json.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from devjax.bench.results import Figure, Report
from kernels.acquisition import bootstrap_counts, select_diverse, vote_disagreement
from kernels.svm import rbf_kernel, smo_svc, svc_decision

D = 46  # the effect predictors' inputs: 43 object features and the end


def problem(rows: int, candidates: int, seed: int = 0):
    """Training rows X (N, D), labels y (N,) in {-1, +1} and candidates (M, D) float32."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(rows, D)).astype(np.float32)
    s = X[:, 0] + np.sin(2 * X[:, 1]) * X[:, 2] + 0.5 * rng.normal(size=rows)
    y = np.where(s > 0, 1.0, -1.0).astype(np.float32)
    return X, y, rng.normal(size=(candidates, D)).astype(np.float32)


def best_of(fn, repeats: int) -> tuple[float, float, object]:
    """(first call s, best of ``repeats`` timed calls s, the last result)."""
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn())
    first = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn())
        times.append(time.perf_counter() - t0)
    return first, min(times), out


def numpy_round(X, y, alpha, rho, gamma, cand, batch, weight, radius):
    """The peer: the committee's decisions, vote entropy and greedy batch, float64."""
    Xd, cd = X.astype(np.float64), cand.astype(np.float64)
    d2 = (cd**2).sum(1)[:, None] - 2 * cd @ Xd.T + (Xd**2).sum(1)[None]
    K = np.exp(-gamma * np.maximum(d2, 0))  # (M, N)
    f = (alpha * y[None]) @ K.T - rho[:, None]  # (C, M)
    p = (f > 0).mean(0)
    with np.errstate(divide="ignore", invalid="ignore"):
        score = -np.nan_to_num(p * np.log2(p)) - np.nan_to_num((1 - p) * np.log2(1 - p))
    free, nearest, picks = np.ones(len(cd), bool), np.full(len(cd), radius), []
    for _ in range(batch):
        i = int(np.argmax(np.where(free, score + weight / radius * nearest, -np.inf)))
        picks.append(i)
        free[i] = False
        nearest = np.minimum(nearest, np.sqrt(((cd - cd[i]) ** 2).sum(1)))
    return score, np.array(picks)


def run(args) -> Report:
    device = jax.devices()[0].device_kind
    X, y, cand = problem(args.rows, args.candidates)
    gamma = 1.0 / D
    counts = bootstrap_counts(jax.random.key(0), jnp.ones(args.rows, bool), args.members)
    K = rbf_kernel(jnp.asarray(X), jnp.asarray(X), gamma)
    ys = jnp.asarray(y)
    fit = jax.jit(jax.vmap(lambda w: smo_svc(K, ys, w)))
    fit_first, fit_s, sols = best_of(lambda: fit(counts.astype(jnp.float32)), args.repeats)

    @jax.jit
    def score(sols, cand):
        Kc = rbf_kernel(cand, jnp.asarray(X), gamma)  # (M, N)
        f = jax.vmap(lambda s: svc_decision(Kc, ys, s))(sols)  # (C, M)
        return vote_disagreement(f > 0)

    cand_j = jnp.asarray(cand)
    score_first, score_s, s = best_of(lambda: score(sols, cand_j), args.repeats)

    def pick():
        return select_diverse(s, cand_j, args.batch, weight=args.weight, radius=args.radius)

    pick_first, pick_s, (picks, _) = best_of(pick, args.repeats)
    alpha, rho = np.asarray(sols.alpha, np.float64), np.asarray(sols.rho, np.float64)
    t0 = time.perf_counter()
    ref_score, ref_picks = numpy_round(X, y, alpha, rho, gamma, cand, args.batch, args.weight,
                                       args.radius)  # fmt: skip
    peer_s = time.perf_counter() - t0
    agree = len(set(np.asarray(picks).tolist()) & set(ref_picks.tolist())) / args.batch
    score_diff = float(np.max(np.abs(np.asarray(s, np.float64) - ref_score)))
    total = score_s + pick_s
    payload = {
        "benchmark_name": "bench_acquisition", "candidates": args.candidates,
        "train_rows": args.rows, "members": args.members, "batch": args.batch,
        "weight": args.weight, "radius": args.radius, "inputs": D,
        "fit_s": fit_s, "fit_compile_s": max(0.0, fit_first - fit_s),
        "score_s": score_s, "score_compile_s": max(0.0, score_first - score_s),
        "select_s": pick_s, "select_compile_s": max(0.0, pick_first - pick_s),
        "round_s": total, "numpy_round_s": peer_s, "picks_agree": agree,
        "max_score_difference": score_diff,
    }  # fmt: skip
    what = f"{args.members} SVCs on {args.rows:,} rows, {args.candidates:,} candidates"
    rows = [(f"acquisition round s ({what}, batch {args.batch})", f"{total:.3f}",
             str(args.candidates))]  # fmt: skip
    figures = [
        Figure(f"acquisition: committee vote entropy, {what} (s)", f"{score_s:.3f}",
               "-", None, device, payload["score_compile_s"]),
        Figure(f"acquisition: diverse batch of {args.batch} from {args.candidates:,} (s)",
               f"{pick_s:.3f}", "-", None, device, payload["select_compile_s"]),
        Figure(f"acquisition: the round, scores and batch ({args.candidates:,} candidates, s)",
               f"{total:.3f}", f"NumPy {peer_s:.3f} (picks agree {100 * agree:.0f} %)",
               peer_s / total, device, None),
        Figure(f"acquisition: committee fit, {args.members} SVCs on {args.rows:,} rows (s)",
               f"{fit_s:.3f}", "-", None, device, payload["fit_compile_s"]),
    ]  # fmt: skip
    return Report("bench_acquisition", payload, rows, figures)
