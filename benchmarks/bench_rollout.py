"""Swipes per second and physics steps per second of the rollout engines.

  python benchmarks/bench_rollout.py --backend cpu [--batches 64 256 1024 4096] [--threads K]

Each batch size: the controller is compiled first (compile time reported on its own), then
one timed run of the whole batch of Stage I swipes on the 5 cm box (4 s simulated per swipe,
plus the settling time after it). Writes benchmarks/results/*.json and rows of RESULTS.md.
"""

from __future__ import annotations

import argparse
import os
import time

import jax
import numpy as np

import _results  # benchmarks/ is on sys.path when a script in it runs
from devjax.engine_cpu import CpuEngine
from devjax.objects import get_object
from devjax.sampler import sample_stage1
from devjax.world import WorldConfig


def bench_cpu(batches: list[int], threads: int, settle_steps: int, obj: str) -> dict:
    cfg = WorldConfig()
    spec = get_object(obj)
    rows = []
    with CpuEngine(cfg, [spec], nthread=threads) as engine:
        for n in batches:
            params, placement = sample_stage1(jax.random.key(n), n)
            origin = np.c_[placement, np.full(n, spec.half_height)]
            compile_s = engine.warmup(n)
            t0 = time.perf_counter()
            out = engine.run(np.zeros(n, int), params, origin, settle_steps=settle_steps)
            wall = time.perf_counter() - t0
            steps = n * (cfg.n_control + settle_steps) * cfg.substeps
            rows.append(
                {
                    "batch": n,
                    "wall_s": wall,
                    "compile_s": compile_s,
                    "swipes_per_s": n / wall,
                    "steps_per_s": steps / wall,
                    "diverged": int(out.diverged.sum()),
                }
            )
            print(
                f"cpu  batch {n:6d}  {n / wall:8.1f} swipes/s  {steps / wall / 1e3:8.1f} k steps/s"
                f"  compile {compile_s:.2f} s  ({threads} threads)",
                flush=True,
            )
    return {
        "backend": "cpu",
        "threads": threads,
        "object": obj,
        "settle_steps": settle_steps,
        "timestep": cfg.timestep,
        "substeps": cfg.substeps,
        "n_control": cfg.n_control,
        "runs": rows,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--backend", choices=["cpu"], default="cpu")
    p.add_argument("--batches", type=int, nargs="+", default=[64, 256, 1024, 4096])
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--settle-steps", type=int, default=25)
    p.add_argument("--object", default="box5")
    p.add_argument("--no-write", action="store_true", help="print only")
    args = p.parse_args()
    res = bench_cpu(args.batches, args.threads, args.settle_steps, args.object)
    if not args.no_write:
        rows = []
        for r in res["runs"]:
            rows.append(
                (
                    f"CPU engine swipes/s ({res['threads']} threads, {args.object})",
                    f"{r['swipes_per_s']:.1f}",
                    str(r["batch"]),
                )
            )
            rows.append(
                (
                    f"CPU engine physics steps/s ({res['threads']} threads)",
                    f"{r['steps_per_s']:.3g}",
                    str(r["batch"]),
                )
            )
        path = _results.write(f"bench_rollout-{args.backend}", res, rows)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
