"""Throughput against device count: Stage I's exploration on the MJX engine, the JAX
perception pass, X-means and the SVM grid, each split over 1, 2, 4, ... devices
(kernels/sharding.py), the one-device figure in the same run.

  python benchmarks/bench_scaling.py [--devices 1 2 4] [--fake-cpu-devices 4]
      [--swipes 64] [--per-device 8] [--duration 4.0] [--perceive]
      [--xmeans 100000x16] [--svm 500] [--parts explore,xmeans,svm] [--tag NAME]

Exploration: the same ``--swipes`` (the total work) at every count, ``--per-device``
worlds a device a call (the same per-device batch: the chunk is per-device x devices);
compile on its own (``MjxEngine.compile``), then one warm-up run and one timed run. The
contact patterns at every count are compared with the first split count's (bit for bit
from two devices on) and with one device's (the agreement share). ``--perceive`` adds the
JAX perception pass of the same batch (full features and visibility frames).
X-means: N x D blobs, ``kmax`` 20, the points split (timed after a warm-up call). SVM grid:
the paper's 3 x 8 (C, gamma) grid with 5 folds on N samples of 43 features, the gammas
split. Efficiency: throughput at G devices / (G x one device's).

On a CPU, ``--fake-cpu-devices G`` makes JAX show G devices that share the same cores:
the figures then check the split (the same results, every device used), not speed. On a
host of several GPUs (``run_gpu.sh scaling``) they are the scaling. Writes
benchmarks/results/bench_scaling-*.json (and regenerates RESULTS.md's summary).
"""

from __future__ import annotations

import argparse
import time

import jax
import numpy as np


def _explore(counts, swipes_n, per_device, duration, perceive, log):
    from devjax.engine import MjxEngine, Swipes
    from devjax.perception import CameraConfig, Observer, contact_pattern
    from devjax.world import WorldConfig, get_object, sample_stage1

    world = WorldConfig(duration=duration)
    box = [get_object("box5")]
    params, placement = sample_stage1(jax.random.key(0), swipes_n)
    origin = np.c_[placement, np.full(swipes_n, box[0].half_height)]
    swipes = Swipes(np.zeros(swipes_n, int), params, origin)
    rows, patterns = [], {}
    for g in counts:
        engine = MjxEngine(world, box, batch=per_device, devices=g)
        compile_s = engine.compile(engine.batch)
        t0 = time.perf_counter()
        engine.run(swipes)
        warm_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        batch = engine.run(swipes)  # numpy out: the devices are done when it returns
        wall = time.perf_counter() - t0
        patterns[g] = contact_pattern(batch.rollouts.tactile)
        row = {"devices": g, "per_device": per_device, "chunk": engine.batch,
               "compile_s": compile_s, "warmup_s": warm_s, "wall_s": wall,
               "swipes_per_s": swipes_n / wall}  # fmt: skip
        if perceive:
            observer = Observer(world, box, CameraConfig(), batch=per_device, devices=g)
            t0 = time.perf_counter()
            observer.observe(batch, jax.random.key(1))
            row["perception_first_s"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            observer.observe(batch, jax.random.key(1))
            row["perception_s"] = time.perf_counter() - t0
            row["perceived_swipes_per_s"] = swipes_n / row["perception_s"]
        rows.append(row)
        log(f"explore: {g} device(s): {row['swipes_per_s']:.1f} swipes/s "
            f"(compile {compile_s:.1f} s)")  # fmt: skip
    split = [g for g in counts if g > 1]
    for row in rows:
        g = row["devices"]
        if split:
            row["patterns_equal_first_split"] = bool(
                np.array_equal(patterns[g], patterns[split[0]])
            )
        if 1 in patterns:
            row["pattern_agreement_with_one"] = float((patterns[g] == patterns[1]).mean())
    return rows


def _xmeans(counts, n, d, log):
    from kernels import sharding, xmeans

    rng = np.random.default_rng(0)
    centres = rng.uniform(-10, 10, (8, d))
    X = (centres[rng.integers(0, 8, n)] + rng.normal(0, 1, (n, d))).astype(np.float32)
    rows, labels = [], {}
    for g in counts:
        mesh = sharding.mesh(g)
        t0 = time.perf_counter()
        xmeans(X, jax.random.key(0), kmax=20, mesh=mesh).labels.block_until_ready()
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = xmeans(X, jax.random.key(0), kmax=20, mesh=mesh)
        res.labels.block_until_ready()
        wall = time.perf_counter() - t0
        labels[g] = np.asarray(res.labels)
        same = bool(np.array_equal(labels[g], labels[counts[0]]))
        rows.append({"devices": g, "n": n, "d": d, "first_s": first, "wall_s": wall,
                     "k": int(res.n_clusters), "labels_equal_first": same})  # fmt: skip
        log(f"xmeans: {g} device(s): {wall:.3f} s (k {int(res.n_clusters)})")
    return rows


def _svm(counts, n, log):
    from kernels import grid_search_cv, sharding

    rng = np.random.default_rng(1)
    X = rng.normal(0, 1, (n, 43)).astype(np.float32)
    y = (X[:, 0] + 0.5 * X[:, 1] ** 2 - 0.3 * X[:, 2] > 0.4).astype(np.int32)
    grid = {"Cs": [1.0, 10.0, 100.0], "gammas": list(np.geomspace(1e-3, 1.0, 8))}
    rows, scores = [], {}
    for g in counts:
        mesh = sharding.mesh(g)
        t0 = time.perf_counter()
        grid_search_cv(X, y, mesh=mesh, **grid).scores.block_until_ready()
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        res = grid_search_cv(X, y, mesh=mesh, **grid)
        res.scores.block_until_ready()
        wall = time.perf_counter() - t0
        scores[g] = np.asarray(res.scores)
        same = bool(np.array_equal(scores[g], scores[counts[0]]))
        rows.append({"devices": g, "n": n, "first_s": first, "wall_s": wall,
                     "scores_equal_first": same})  # fmt: skip
        log(f"svm grid: {g} device(s): {wall:.2f} s")
    return rows


def _efficiency(rows, rate) -> None:
    """Each row's throughput against G x the one-device row's (in place)."""
    one = next((r for r in rows if r["devices"] == 1), None)
    for r in rows:
        r["efficiency"] = None if one is None else rate(r) / (r["devices"] * rate(one))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--devices", type=int, nargs="+", default=None,
                    help="device counts (default: 1 and the powers of two up to all)")  # fmt: skip
    ap.add_argument("--fake-cpu-devices", type=int, default=None,
                    help="show JAX this many CPU devices (before it starts)")  # fmt: skip
    ap.add_argument("--swipes", type=int, default=64)
    ap.add_argument("--per-device", type=int, default=8)
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--perceive", action="store_true")
    ap.add_argument("--xmeans", default="100000x16", help="N x D of X-means' points")
    ap.add_argument("--svm", type=int, default=500, help="samples of the SVM grid")
    ap.add_argument("--parts", default="explore,xmeans,svm")
    ap.add_argument("--tag", default="")
    args = ap.parse_args()
    if args.fake_cpu_devices:  # an entry point's setting, before JAX's backend starts
        jax.config.update("jax_platforms", "cpu")
        jax.config.update("jax_num_cpu_devices", args.fake_cpu_devices)
    import _results

    have = len(jax.devices())
    counts = args.devices or [1, *(2**i for i in range(1, 8) if 2**i <= have)]
    parts = set(args.parts.split(","))
    payload = {"devices_seen": have, "platform": jax.devices()[0].platform,
               "device_kind": jax.devices()[0].device_kind,
               "fake_cpu_devices": args.fake_cpu_devices}  # fmt: skip
    rows = []
    if "explore" in parts:
        ex = _explore(counts, args.swipes, args.per_device, args.duration, args.perceive, print)
        _efficiency(ex, lambda r: r["swipes_per_s"])
        payload["explore"] = {"swipes": args.swipes, "duration_s": args.duration, "runs": ex}
        rows += [(f"exploration swipes/s, {r['devices']} device(s)", f"{r['swipes_per_s']:.2f}",
                  f"efficiency {r['efficiency']:.2f}" if r["efficiency"] else "")
                 for r in ex]  # fmt: skip
    if "xmeans" in parts:
        n, d = (int(v) for v in args.xmeans.lower().split("x"))
        xm = _xmeans(counts, n, d, print)
        _efficiency(xm, lambda r: 1.0 / r["wall_s"])
        payload["xmeans"] = xm
        rows += [(f"X-means s, {r['devices']} device(s)", f"{r['wall_s']:.3f}", "") for r in xm]
    if "svm" in parts:
        sv = _svm(counts, args.svm, print)
        _efficiency(sv, lambda r: 1.0 / r["wall_s"])
        payload["svm"] = sv
        rows += [(f"SVM grid s, {r['devices']} device(s)", f"{r['wall_s']:.2f}", "") for r in sv]
    for r in rows:
        print(*r)
    name = "bench_scaling" + (f"-{args.tag}" if args.tag else "")
    print(f"wrote {_results.write(name, payload, rows)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
