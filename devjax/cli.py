"""The ``devjax`` command line.

  devjax explore --n N --seed S --backend auto|cpu|mjx --object NAME --out DIR [--threads K]
      [--batch B] [--no-perception] [--quiet]

Entry points own process-wide settings: the JAX persistent compilation cache is switched on
here (``DEVJAX_JAX_CACHE`` or ~/.cache/devjax/jax), never at import.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from devjax.engine import BACKENDS


def _enable_compilation_cache() -> str:
    import jax

    path = os.environ.get("DEVJAX_JAX_CACHE", str(Path.home() / ".cache" / "devjax" / "jax"))
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    return path


def _explore(args: argparse.Namespace) -> int:
    from devjax import explore as ex
    from devjax.objects import LIBRARY

    try:
        cfg = ex.ExploreConfig(
            n=args.n,
            seed=args.seed,
            object=args.object,
            backend=args.backend,
            batch=args.batch,
            perceive=not args.no_perception,
        )
        arrays, meta = ex.write(cfg, args.out, nthread=args.threads, progress=not args.quiet)
    except ValueError as e:
        print(f"devjax explore: error: {e}", file=sys.stderr)
        return 2
    s = meta["summary"]
    obj = LIBRARY[args.object]
    print(
        f"explored {s['executions'] + s['diverged']} executions ({args.n} swipes + "
        f"{s['executions'] + s['diverged'] - args.n} re-runs opening the hand) of "
        f"{obj.name} ({obj.shape}, {obj.pose}) on backend {meta['backend']} "
        f"({meta['backend_reason']})"
    )
    vis = s.get("visible_fraction")
    for name, count in s["patterns"].items():
        share = count / max(s["executions"], 1)
        seen = "" if not vis or vis[name] is None else f"  object visible {vis[name]:6.1%} of steps"
        print(f"  {name:<9} {count:6d}  {share:6.1%}{seen}")
    print(f"  diverged  {s['diverged']:6d}  (flagged, excluded above)")
    if meta["perceived"]:
        print(f"perception (range camera, 43-D features): {meta['perception_s']:.1f} s")
    print(
        f"{meta['swipes_per_s']:.1f} swipes/s ({meta['elapsed_s']:.1f} s); "
        f"dataset: {Path(args.out) / 'explore.npz'}"
    )
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="devjax", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    e = sub.add_parser("explore", help="run Stage I swipes on one object and save the dataset")
    e.add_argument("--n", type=int, default=64, help="swipes (re-runs of grasps come on top)")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument(
        "--backend",
        default="auto",
        choices=BACKENDS,
        help="physics engine: mjx (MuJoCo MJX), cpu (MuJoCo C) or auto (mjx where JAX sees "
        "an accelerator, else cpu)",
    )
    e.add_argument("--object", default="box5", help="object name from the library")
    e.add_argument("--out", required=True, help="output folder for explore.npz/json")
    e.add_argument("--threads", type=int, default=None, help="CPU threads (default: all)")
    e.add_argument(
        "--batch",
        type=int,
        default=None,
        help="worlds per engine call (default: cpu 1024, mjx 4096)",
    )
    e.add_argument(
        "--no-perception",
        action="store_true",
        help="skip the range camera (no visible, feat_before, feat_after in the dataset)",
    )
    e.add_argument("--quiet", action="store_true", help="no progress bar")
    e.set_defaults(func=_explore)
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    _enable_compilation_cache()
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
