"""Stage III's planning throughput: goals planned per second by the grid search of eq. 7
(``planner.best_step``), its optax refinement and the beam search of eq. 8, each vmapped
over a batch of goals, against the same grid search in NumPy (one goal at a time, every
candidate of a goal in one vectorised kernel evaluation).

  devjax bench planning [--run RUN_DIR] [--goals 64] [--objects 2] [--depth 3]
      [--beam 8] [--beam-goals 16] [--chunk 32] [--beam-chunk 4] [--repeats 1]

The predictors: a run's Stage II models (``--run``), or by default random kernel machines
of the paper configuration's sizes (77, 173 and 160 support vectors of 46 inputs, 4
outputs; 50-65 for the detectors): the time depends on the sizes alone. Ends: the default
grid (6 rings x 16 directions x 7 heights = 567 per primitive, 3 primitives). States and
goals: random scenes of K objects, vmapped ``--chunk`` at a time, the beam search's
``--beam-chunk`` (``lax.map`` over the chunks: memory). JAX: compile reported on its own
(first call minus a timed one), then the best of ``--repeats`` timed calls ending in
``block_until_ready``.
Writes benchmarks/results/bench_planning-*.json (and regenerates RESULTS.md's summary).
"""

from __future__ import annotations

import json
import time
from functools import partial
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from devjax.bench.results import Figure, Report
from devjax.perception.features import N_FEATURES
from devjax.stages.predictors import Predictors, SVMModel, load_predictors
from devjax.stages.stage3 import beam_search, best_step, make_planner, refine

NAMES = ("push", "release", "grasp")
PEER_RUNS = 3  # the NumPy peer's timed runs; the best is its figure
SIZES = {"push": (77, 50), "release": (173, 61), "grasp": (160, 65)}  # (effect, affordance)
TARGETS = {"push": (0.014, -0.020, -0.012), "release": (0.019, 0.027, -0.009),
           "grasp": (0.017, 0.024, 0.001)}  # fmt: skip


def random_predictors(seed: int = 0) -> Predictors:
    rng = np.random.default_rng(seed)

    def model(s, d, outputs):
        support = jnp.asarray(rng.normal(size=(s, d)), jnp.float32)
        return SVMModel(jnp.zeros(d), jnp.ones(d), support,
                        jnp.asarray(rng.normal(size=(outputs, s)), jnp.float32),
                        jnp.zeros(outputs), jnp.full(outputs, 0.02), jnp.zeros(outputs),
                        jnp.full(outputs, 0.05))  # fmt: skip

    eff = {b: model(SIZES[b][0], N_FEATURES + 3, 4) for b in NAMES}
    aff = {b: model(SIZES[b][1], N_FEATURES, 1) for b in NAMES}
    return Predictors(aff, eff)


def scenes(rng, g: int, k: int) -> np.ndarray:
    s = rng.normal(size=(g, k, N_FEATURES)).astype(np.float32)
    s[:, :, 0] = 1.0
    s[:, :, 1:4] = rng.uniform(-0.15, 0.15, (g, k, 3))
    return s


def numpy_grid(planner, states, goals) -> np.ndarray:
    """(G,) the best single step's error, one goal at a time in NumPy (the peer)."""
    w = np.asarray(planner.weights)
    models = [jax.tree.map(np.asarray, m) for m in planner.effect]
    detectors = [jax.tree.map(np.asarray, m) for m in planner.affordance]
    ends = np.asarray(planner.ends)
    out = np.empty(len(states))
    for i, (s, g) in enumerate(zip(states, goals, strict=True)):
        k = len(s)
        r = (g - s)[:, :4] * w
        base = np.linalg.norm(r, axis=1)
        best = np.inf
        for b, m in enumerate(models):
            e = ends[b]
            x = np.concatenate([np.repeat(s, len(e), 0), np.tile(e, (k, 1))], axis=1)
            z = (x - m.x_mean) / m.x_scale
            d = (z * z).sum(1)[:, None] - 2 * z @ m.support.T + (m.support**2).sum(1)[None]
            kern = np.exp(-m.gamma[:, None, None] * np.maximum(d, 0)[None])
            eff = (np.einsum("bms,bs->mb", kern, m.coef) + m.bias) * m.y_scale + m.y_mean
            eff = eff.reshape(k, len(e), 4)
            moved = np.linalg.norm(r[:, None] - eff * w, axis=-1)
            err = base.sum() - base[:, None] + moved
            a = detectors[b]
            za = (s - a.x_mean) / a.x_scale
            da = (za * za).sum(1)[:, None] - 2 * za @ a.support.T + (a.support**2).sum(1)[None]
            yes = (np.exp(-a.gamma[0] * np.maximum(da, 0)) @ a.coef[0] + a.bias[0]) > 0
            err = np.where((yes & (s[:, 0] > 0))[:, None], err, np.inf)  # the same rule
            best = min(best, float(err.min()))
        out[i] = best
    return out


def timed(fn, *args, repeats: int) -> tuple[float, float]:
    """(compile s, best run s) of a jitted call."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        runs.append(time.perf_counter() - t0)
    return max(0.0, first - min(runs)), min(runs)


def run(args) -> Report:
    if args.run:
        pred = load_predictors(args.run)
        executed = json.loads((Path(args.run) / "stage2" / "executed.json").read_text())
        targets = {p["name"]: np.asarray(p["params"]["target"]) for p in executed
                   if p["name"] in pred.effect}  # fmt: skip
        source = f"Stage II models of {args.run}"
    else:
        pred, targets, source = random_predictors(), TARGETS, "random models, paper sizes"
    planner = make_planner(pred, targets, (0.03, 0.15), (0.0, 0.12),
                           held_heights=(-0.12, 0.06))  # fmt: skip
    ends = int(np.prod(planner.ends.shape[:2]))
    rng = np.random.default_rng(0)
    device = jax.devices()[0].device_kind

    def batched(fn, chunk):
        """fn over a batch of goals: vmapped, ``chunk`` goals at a time (lax.map)."""
        return jax.jit(lambda p, *xs: jax.lax.map(lambda a: fn(p, *a), xs, batch_size=chunk))

    grid = batched(best_step, args.chunk)
    fine = batched(refine, args.chunk)
    beam = batched(partial(beam_search, depth=args.depth, beam=args.beam), args.beam_chunk)
    runs, rows = [], []
    for g in args.goals:
        s, goal = (
            jnp.asarray(scenes(rng, g, args.objects)),
            jnp.asarray(scenes(rng, g, args.objects)),
        )
        held = jnp.full(g, -1, jnp.int32)
        z = s[:, :, 3]
        c_grid, t_grid = timed(grid, planner, s, goal, held, z, repeats=args.repeats)
        steps = grid(planner, s, goal, held, z)
        c_fine, t_fine = timed(fine, planner, steps, s, goal, z, held, repeats=args.repeats)
        gb = min(g, args.beam_goals)
        c_beam, t_beam = timed(beam, planner, s[:gb], goal[:gb], held[:gb], z[:gb],
                               repeats=args.repeats)  # fmt: skip
        run = {"goals": g, "grid_goals_per_s": g / t_grid, "grid_compile_s": c_grid,
               "refine_goals_per_s": g / t_fine, "refine_compile_s": c_fine,
               "beam_goals": gb, "beam_goals_per_s": gb / t_beam,
               "beam_compile_s": c_beam}  # fmt: skip
        runs.append(run)
        for part in ("grid", "beam"):
            rows.append((f"{part} search goals/s", f"{run[f'{part}_goals_per_s']:.1f}", str(g)))
    n = min(args.peer_goals, args.goals[0])
    s, goal = scenes(rng, n, args.objects), scenes(rng, n, args.objects)
    peer_s = []
    for _ in range(PEER_RUNS):  # the best of a few: one cold run's time swung 2x
        t0 = time.perf_counter()
        ref = numpy_grid(planner, s, goal)
        peer_s.append(time.perf_counter() - t0)
    peer = n / min(peer_s)
    ours = np.asarray(grid(planner, jnp.asarray(s), jnp.asarray(goal), jnp.full(n, -1, jnp.int32),
                           jnp.asarray(s[:, :, 3])).error)  # fmt: skip
    agree = float(np.max(np.abs(ours - ref)))
    payload = {
        "benchmark_name": "bench_planning", "source": source, "objects": args.objects,
        "ends_per_goal": ends * args.objects, "depth": args.depth, "beam": args.beam,
        "runs": runs, "chunk": args.chunk, "beam_chunk": args.beam_chunk,
        "numpy_goals_per_s": peer, "numpy_goals": n,
        "numpy_max_error_difference": agree,
    }  # fmt: skip
    figures = []
    for r in runs:
        g = r["goals"]
        figures += [
            Figure(f"planning: grid search of eq. 7, {g} goals, K={args.objects} (goals/s)",
                   f"{r['grid_goals_per_s']:.1f}",
                   f"NumPy {peer:.1f} (max error difference {agree:.1e})",
                   r["grid_goals_per_s"] / peer, device, r["grid_compile_s"]),
            Figure(f"planning: optax refinement, {g} goals (goals/s)",
                   f"{r['refine_goals_per_s']:.1f}", "none here", None, device,
                   r["refine_compile_s"]),
            Figure(f"planning: beam search of eq. 8, depth {args.depth} x {args.beam}, "
                   f"{r['beam_goals']} goals (goals/s)", f"{r['beam_goals_per_s']:.1f}",
                   "none here", None, device, r["beam_compile_s"]),
        ]  # fmt: skip
    return Report("bench_planning", payload, rows, figures)
