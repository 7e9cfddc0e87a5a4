"""What physics settings do to the contact patterns: every library object, the CPU engine.

  python benchmarks/bench_settings.py [--n 256] [--threads K]
      [--setting "label:key=val,key=val" ...] [--objects box5 sphere5 ...]

A speed setting (fewer solver iterations, a longer timestep, a smaller contact budget) is
only worth its speed if the tactile patterns stay what they were. For each setting this runs
the same ``n`` Stage I swipes (eq. (1) sampler, seed 0) on each object with MuJoCo C and
counts the four patterns (no-touch, push, grasp, release) and the diverged worlds; the first
setting is the reference, and each other one reports its largest change of any pattern count
on any object. Objects in sorted name order, swipes drawn once for all of them. ``--setting``
takes WorldConfig overrides as bench_rollout's ``--set`` does. Writes
benchmarks/results/bench_settings-*.json (and regenerates RESULTS.md's summary).
"""

from __future__ import annotations

import argparse
import os

import jax
import numpy as np

import _results
from devjax.bench.rollout import parse_settings
from devjax.engine import Swipes, make_engine
from devjax.perception import contact_pattern
from devjax.world import LIBRARY, WorldConfig, get_object, sample_stage1

DEFAULT_SETTINGS = [
    "50/50:iterations=50,ls_iterations=50",
    "6/8:iterations=6,ls_iterations=8",
    "6/4:iterations=6,ls_iterations=4",
    "6/4 dt 4 ms:iterations=6,ls_iterations=4,timestep=0.004",
]


def patterns_per_object(over: dict, names: list[str], n: int, threads: int) -> dict:
    """{object: ([no-touch, push, grasp, release], diverged)} under one setting."""
    specs = [get_object(name) for name in names]
    params, placement = sample_stage1(jax.random.key(0), n * len(names))
    obj = np.repeat(np.arange(len(names)), n)
    origin = np.c_[placement, np.array([s.half_height for s in specs])[obj]]
    with make_engine("cpu", WorldConfig(**over), specs, batch=4096, nthread=threads) as engine:
        out = engine.run(Swipes(obj, params, origin), settle_steps=25).rollouts
    pattern = contact_pattern(out.tactile)
    return {
        name: (
            np.bincount(pattern[obj == i], minlength=4).tolist(),
            int(out.diverged[obj == i].sum()),
        )
        for i, name in enumerate(names)
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=256, help="swipes per object")
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--setting", action="append", default=[])
    p.add_argument("--objects", nargs="+", default=sorted(LIBRARY))
    p.add_argument("--no-write", action="store_true")
    args = p.parse_args()
    settings = []
    for spec in args.setting or DEFAULT_SETTINGS:
        label, _, pairs = spec.partition(":")
        settings.append((label, parse_settings([s for s in pairs.split(",") if s])))
    runs, rows = [], []
    for label, over in settings:
        per = patterns_per_object(over, args.objects, args.n, args.threads)
        total = np.sum([c for c, _ in per.values()], axis=0).tolist()
        diverged = sum(d for _, d in per.values())
        run = {"label": label, "settings": over, "per_object": per, "total": total,
               "diverged": diverged}  # fmt: skip
        if runs:
            ref = runs[0]["per_object"]
            change = {k: int(np.abs(np.subtract(per[k][0], ref[k][0])).max()) for k in per}
            worst = max(change, key=change.get)
            run["largest_change"] = {"object": worst, "count": change[worst]}
        runs.append(run)
        print(f"{label:14s} total {total}  diverged {diverged}"
              + (f"  largest change {run['largest_change']['count']} of {args.n} "
                 f"({run['largest_change']['object']})" if "largest_change" in run else ""),
              flush=True)  # fmt: skip
        what = f"{len(args.objects)} objects x {args.n} swipes"
        rows.append((f"CPU engine patterns, no-touch/push/grasp/release ({label}; {what})",
                     " / ".join(map(str, total)) + f", {diverged} diverged",
                     str(args.n * len(args.objects))))  # fmt: skip
        if "largest_change" in run:
            lc = run["largest_change"]
            rows.append((f"largest per-object change of a pattern count, {label} against "
                         f"{runs[0]['label']} (of {args.n})", f"{lc['count']} ({lc['object']})",
                         str(args.n * len(args.objects))))  # fmt: skip
    if not args.no_write:
        payload = {"n_per_object": args.n, "runs": runs}
        path = _results.write("bench_settings", payload, rows)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
