"""MJX against the CPU engine on the same swipes: agreement, speed and their ratio, per
physics setting.

  python benchmarks/bench_parity.py --n 4096 --threads 16 [--engine mjx|mjx-warp] \
      --variant "full:" --variant "cap16:max_contact_points=16" ...

``--engine`` picks MJX's implementation: ``mjx`` (JAX, the default) or ``mjx-warp`` (MuJoCo
Warp; the JSON's name gets ``-mjx-warp``).

For each variant (a label and WorldConfig overrides, given to both engines alike; MuJoCo C
ignores the MJX contact budget), on the same N Stage I swipes of the 5 cm box:

- the contact pattern of each execution on both engines, their agreement and confusion;
- final object positions: the median distance between engines over executions that are
  not chaotic. An execution is chaotic when moving the object's start by 0.1 mm along x
  changes the CPU engine's own final position by more than 1 cm or its pattern: there,
  the difference between engines says nothing about either;
- swipes/s of both, timed after compile and a warm-up run of the same shape, and the ratio.

Writes benchmarks/results/bench_parity-*.json (and regenerates RESULTS.md's summary).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import jax
import numpy as np

import _results
from devjax.bench.rollout import parse_settings
from devjax.engine import CpuEngine, Swipes, make_engine
from devjax.perception import contact_pattern
from devjax.world import WorldConfig, get_object, sample_stage1

_MJX_ONLY = ("max_contact_points", "max_geom_pairs")
PERTURB = 1e-4  # m, the object's start, for the chaos test
CHAOS = 0.01  # m


WARMUP = True


def _timed(run):
    if WARMUP:
        run()  # warm-up of the same shape
    t0 = time.perf_counter()
    out = run()
    return out, time.perf_counter() - t0


def cpu_reference(cfg, spec, params, origin, threads, settle):
    n = len(origin)
    swipes = Swipes(np.zeros(n, int), params, origin)
    with CpuEngine(cfg, [spec], nthread=threads, batch=n) as eng:
        eng.warmup(n)
        out, wall = _timed(lambda: eng.run(swipes, settle_steps=settle).rollouts)
        oq = eng.index.object_qpos

        def nudge(q):
            q = q.copy()
            q[:, oq] += PERTURB
            return q

        nudged = eng.run(swipes, settle_steps=settle, initial_qpos_hook=nudge).rollouts
    moved = np.linalg.norm(nudged.obj_final[:, :3] - out.obj_final[:, :3], axis=1)
    chaotic = (moved > CHAOS) | (contact_pattern(nudged.tactile) != contact_pattern(out.tactile))
    return out, wall, chaotic | out.diverged | nudged.diverged


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=4096)
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--settle-steps", type=int, default=25)
    p.add_argument("--object", default="box5")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--variant", action="append", default=[], help="label:key=val,key=val")
    p.add_argument("--engine", default="mjx", choices=("mjx", "mjx-warp"))
    p.add_argument("--no-write", action="store_true")
    p.add_argument(
        "--no-warmup",
        action="store_true",
        help="time the first run after compile (for MJX on a CPU, where a run takes minutes)",
    )
    args = p.parse_args()
    global WARMUP
    WARMUP = not args.no_warmup
    variants = args.variant or ["default:"]
    spec = get_object(args.object)
    n, settle = args.n, args.settle_steps
    params, placement = sample_stage1(jax.random.key(args.seed), n)
    origin = np.c_[placement, np.full(n, spec.half_height)]
    swipes = Swipes(np.zeros(n, int), params, origin)
    refs: dict = {}
    results, rows = [], []
    for v in variants:
        label, _, spec_s = v.partition(":")
        over = parse_settings([s for s in spec_s.split(",") if s])
        cfg = WorldConfig(**over)
        c_key = tuple(sorted((k, x) for k, x in over.items() if k not in _MJX_ONLY))
        if c_key not in refs:
            c_cfg = dataclasses.replace(cfg, **{k: None for k in _MJX_ONLY})
            refs[c_key] = cpu_reference(c_cfg, spec, params, origin, args.threads, settle)
        cpu, cpu_wall, chaotic = refs[c_key]
        eng = make_engine(args.engine, cfg, [spec], batch=n)
        compile_s = eng.compile(n, settle_steps=settle)
        mjx, mjx_wall = _timed(lambda eng=eng: eng.run(swipes, settle_steps=settle).rollouts)
        pc, pm = contact_pattern(cpu.tactile), contact_pattern(mjx.tactile)
        ok = ~cpu.diverged & ~mjx.diverged
        calm = ok & ~chaotic
        dist = np.linalg.norm(mjx.obj_final[:, :3] - cpu.obj_final[:, :3], axis=1)
        confusion = np.zeros((4, 4), int)
        np.add.at(confusion, (pc[ok], pm[ok]), 1)
        res = {
            "label": label,
            "settings": over,
            "n": n,
            "agreement": float((pc[ok] == pm[ok]).mean()),
            "confusion_cpu_rows_mjx_cols": confusion.tolist(),
            "fractions_cpu": (np.bincount(pc[ok], minlength=4) / ok.sum()).tolist(),
            "fractions_mjx": (np.bincount(pm[ok], minlength=4) / ok.sum()).tolist(),
            "non_chaotic": int(calm.sum()),
            "median_final_distance_non_chaotic_m": float(np.median(dist[calm])),
            "p90_final_distance_non_chaotic_m": float(np.percentile(dist[calm], 90)),
            "diverged_cpu": int(cpu.diverged.sum()),
            "diverged_mjx": int(mjx.diverged.sum()),
            "mjx_swipes_per_s": n / mjx_wall,
            "cpu_swipes_per_s": n / cpu_wall,
            "ratio_mjx_over_cpu": cpu_wall / mjx_wall,
            "mjx_compile_s": compile_s,
            "cpu_threads": args.threads,
            "engine": args.engine,
        }
        results.append(res)
        frac = [np.round(res[k], 3).tolist() for k in ("fractions_cpu", "fractions_mjx")]
        print(
            f"{label:14s} agree {res['agreement']:6.1%}  median |dx| "
            f"{1e3 * res['median_final_distance_non_chaotic_m']:5.2f} mm ({res['non_chaotic']} "
            f"calm)  mjx {res['mjx_swipes_per_s']:7.1f}/s  cpu {res['cpu_swipes_per_s']:7.1f}/s  "
            f"x{res['ratio_mjx_over_cpu']:.2f}  compile {compile_s:5.1f} s  "
            f"fractions cpu {frac[0]} mjx {frac[1]}",
            flush=True,
        )
        lab = ", ".join(f"{k}={x}" for k, x in over.items()) or "default settings"
        rows += [
            (f"MJX-CPU pattern agreement ({lab})", f"{res['agreement']:.1%}", str(n)),
            (
                f"MJX-CPU median final-position distance, non-chaotic ({lab})",
                f"{1e3 * res['median_final_distance_non_chaotic_m']:.2f} mm",
                str(n),
            ),
            (f"MJX swipes/s ({lab})", f"{res['mjx_swipes_per_s']:.1f}", str(n)),
            (
                f"CPU engine swipes/s, {args.threads} threads ({lab})",
                f"{res['cpu_swipes_per_s']:.1f}",
                str(n),
            ),
            (f"MJX / CPU engine speed ratio ({lab})", f"{res['ratio_mjx_over_cpu']:.2f}", str(n)),
        ]
    if not args.no_write:
        path = _results.write(
            "bench_parity" + ("" if args.engine == "mjx" else f"-{args.engine}"),
            {"device": jax.devices()[0].device_kind, "object": args.object, "variants": results},
            rows,
        )
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
