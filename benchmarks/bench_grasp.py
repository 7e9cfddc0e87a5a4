"""What becomes of the grasps: per library object, Stage I's swipes and the grasp diagnosis
(devjax/stages/grasp_outcomes.py) of every execution.

  python benchmarks/bench_grasp.py [--n 2000] [--objects box5 ...] [--set key=value ...]
      [--tag NAME]

For each object: ``--n`` Stage I swipes (the paper configuration's sampler, every grasp
re-run opening the hand, no camera) on the run's backend, then the outcome of every
execution (no closure, never enclosed, dropped, held away from / against the palm,
released on command), the share of the reflex's own grasps (no opening commanded) that
keep the object in the hand to the end, and the contact patterns the touch bits give.
``--set`` overrides run config keys (``world.touch=...``, ``backend=mjx``) for every object.
Writes benchmarks/results/bench_grasp-*.json (and regenerates RESULTS.md's summary).
"""

from __future__ import annotations

import argparse
import time

import _results
import devjax
from devjax.stages.exploration import explore, summary
from devjax.world import LIBRARY

# An object is graspable when its smallest extent is at most this (m): the closed fingers
# wrap a 4-6 cm object onto the palm (devjax/world/objects.py).
GRASPABLE = 0.06


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--n", type=int, default=2000)
    p.add_argument("--objects", nargs="+", default=list(LIBRARY))
    p.add_argument("--config", default="configs/paper.yaml")
    p.add_argument("--set", action="append", default=[], help="run config key=value")
    p.add_argument("--tag", default="", help="names the JSON: bench_grasp-TAG-DATE-HOST.json")
    p.add_argument("--no-write", action="store_true")
    args = p.parse_args()
    per_object, rows = {}, []
    for name in args.objects:
        over = [f"stage1.object={name}", f"stage1.n={args.n}", "stage1.perceive=false"]
        cfg = devjax.load_config(args.config, [*over, *args.set])
        t0 = time.perf_counter()
        arrays, meta = explore(cfg)
        s = summary(arrays)
        per_object[name] = {
            "executions": s["executions"],
            "diverged": s["diverged"],
            "patterns": s["patterns"],
            "grasp_outcomes": s["grasp_outcomes"],
            "held_rate": s["held_rate"],
            "reflex_grasps": int(((arrays["close"] >= 0) & (arrays["open"] < 0)).sum()),
            "backend": meta["backend"],
            "extents": list(LIBRARY[name].extents),
            "graspable": min(LIBRARY[name].extents) <= GRASPABLE,
            "seconds": time.perf_counter() - t0,
        }
        rate = s["held_rate"]
        shown = "-" if rate is None else f"{100 * rate:.1f} %"
        print(f"{name:18s} held {shown:>7s} of {per_object[name]['reflex_grasps']:5d} reflex "
              f"grasps; outcomes {s['grasp_outcomes']}", flush=True)  # fmt: skip
        rows.append((f"held grasps, {name} (of the reflex's own grasps)", shown, str(args.n)))
    if not args.no_write:
        payload = {"n": args.n, "config": args.config, "set": args.set, "objects": per_object}
        name = "bench_grasp" + (f"-{args.tag}" if args.tag else "")
        path = _results.write(name, payload, rows)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
