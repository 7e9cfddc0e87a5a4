"""The ``devjax`` command line.

  devjax explore --out DIR [--config CONFIG] [--n N] [--seed S] [--backend auto|cpu|mjx|mjx-warp]
      [--object NAME] [--threads K] [--batch B] [--no-perception] [--quiet] [key=value ...]
  devjax run [CONFIG] [--out DIR] [--stages 1,2,3] [--resume] [--force] [--distributed]
      [--profile] [key=value ...]
  devjax sweep SWEEP [--out DIR] [--stages 1,2,3] [--resume] [--force] [--reuse RUN]
      [--executor local|ray] [--address ADDR] [--workers N] [key=value ...]
  devjax view RUN_DIR [--web] [--web-port P] [--grpc-port P] [--bind ADDR]
  devjax check RUN_DIR
  devjax bench [rollout|perception|xmeans|svm|planning|acquisition|all]
      [--backend auto|cpu|mjx|mjx-warp] [--worlds N ...] [--results DIR] [--no-write]
      [the benchmark's options]

``--record`` (run, sweep) writes a rerun recording of the run, ``recording.rrd``, which
``devjax view`` opens.

Entry points own process-wide settings: the JAX persistent compilation cache is switched on
here (``DEVJAX_JAX_CACHE`` or ~/.cache/devjax/jax), never at import. This module imports
only the standard library at import time, so that ``--help`` answers at once; each command
imports what it runs.
"""

from __future__ import annotations

import argparse
import os
import sys
from contextlib import nullcontext
from pathlib import Path

BACKENDS = "auto, cpu, mjx or mjx-warp"  # the config checks the value (stages/config.py)


def _enable_compilation_cache() -> str:
    import jax

    path = os.environ.get("DEVJAX_JAX_CACHE", str(Path.home() / ".cache" / "devjax" / "jax"))
    jax.config.update("jax_compilation_cache_dir", path)
    # Every program, however quick to compile: a run compiles about a thousand, most of them
    # small (one array operation outside jit, per shape), and together they were a third
    # of a cold run's time, all of it again in a warm run under the 0.5 s floor this had
    # (docs/measured-choices.md).
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    return path


def _explore(args: argparse.Namespace) -> int:
    """Stage I's exploration alone, through the same typed config as ``devjax run``: the
    flags are shorthands for the config keys ``stage1.n``, ``seed``, ``backend``,
    ``stage1.object``, ``stage1.batch`` and ``stage1.perceive``."""
    from devjax.run import config
    from devjax.stages import exploration as ex
    from devjax.stages.config import RunConfig
    from devjax.world.objects import get_object

    flags = [
        ("stage1.n", args.n),
        ("seed", args.seed),
        ("backend", args.backend),
        ("stage1.object", args.object),
        ("stage1.batch", args.batch),
        ("stage1.perceive", False if args.no_perception else None),
    ]
    overrides = [f"{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in flags
                 if v is not None]  # fmt: skip
    try:
        cfg = config.load(RunConfig, args.config, [*overrides, *args.overrides])
        swipes = None
        if cfg.stage1.explore == "active":
            from devjax.stages.stage1_active import active_swipes

            swipes, _ = active_swipes(cfg, log=None if args.quiet else print)
        arrays, meta = ex.write(cfg, args.out, nthread=args.threads, progress=not args.quiet,
                                swipes=swipes)  # fmt: skip
    except ValueError as e:
        print(f"devjax explore: error: {e}", file=sys.stderr)
        return 2
    n = cfg.stage1.n
    s = meta["summary"]
    obj = get_object(cfg.stage1.object)
    print(
        f"explored {s['executions'] + s['diverged']} executions ({n} swipes + "
        f"{s['executions'] + s['diverged'] - n} re-runs opening the hand) of "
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


DEFAULT_CONFIG = Path("configs/paper.yaml")


def _run(args: argparse.Namespace) -> int:
    from devjax.run import config, pipeline
    from devjax.stages.config import RunConfig

    path, overrides = args.config, list(args.overrides)
    if path is not None and "=" in path:  # no config named: the first word is an override
        path, overrides = None, [path, *overrides]
    if path is None and DEFAULT_CONFIG.exists():
        path = str(DEFAULT_CONFIG)
    scratch = None
    try:
        stages = _stages(args.stages)
        out = args.out or str(Path("runs") / (Path(path).stem if path else "default"))
        if args.distributed:  # every host's devices, unless the run names a count
            from devjax.run import distributed

            index, count = distributed.initialize()
            if not any(o.startswith("devices=") for o in overrides):
                overrides.append("devices=null")
            print(f"devjax run: process {index} of {count}")
            if index:
                out = scratch = distributed.out_dir(out, index)
        cfg = config.load(RunConfig, path, overrides)
        print(f"devjax run: config {path or '(built-in defaults)'}, run directory {out}")
        prof = None
        if args.profile:
            from devjax.run.profile import RunProfile

            prof = RunProfile()
        with prof or nullcontext():
            summaries = pipeline.run(cfg, out, stages=stages, resume=args.resume,
                                     force=args.force, progress=not args.quiet,
                                     profile=prof)  # fmt: skip
        if prof is not None:
            from devjax.run.profile import lines

            print("\n".join(lines(prof.write(out))))
            print(f"profile: {Path(out) / 'profile.json'}, {Path(out) / 'profile.pstats'}")
    except ValueError as e:
        print(f"devjax run: error: {e}", file=sys.stderr)
        return 2

    finally:
        if scratch is not None:
            import shutil

            shutil.rmtree(scratch, ignore_errors=True)
    if not args.quiet and scratch is None:  # process 0's run directory holds the stages
        from devjax.run.headline import headline

        print("\n".join(["", *headline(out, summaries), ""]))
    print(f"report: {Path(out) / 'report.md'}")
    return 0


def _bench(args: argparse.Namespace) -> int:
    """One benchmark, or all of them with their defaults: the table of figures and peers, and
    a JSON file each (devjax/bench)."""
    import time

    os.environ.setdefault("MUJOCO_GL", "egl")  # the perception bench's OpenGL peer, headless
    from devjax import bench
    from devjax.bench import options
    from devjax.bench.results import table, write

    names = bench.BENCHES if args.bench == "all" else (args.bench,)
    t0 = time.perf_counter()
    figures = []
    for name in names:
        mod = bench.module(name)
        opts = args
        if args.bench == "all":  # the benchmark's own defaults, and the shared options
            sub = argparse.ArgumentParser()
            options.add_arguments(name, sub)
            opts = sub.parse_args([])
            opts.backend = args.backend
            if args.worlds and hasattr(opts, "worlds"):
                opts.worlds = args.worlds
            elif args.worlds and hasattr(opts, "swipes"):
                opts.swipes = args.worlds[0]
        t1 = time.perf_counter()
        try:
            rep = mod.run(opts)
        except ValueError as e:
            print(f"devjax bench {name}: error: {e}", file=sys.stderr)
            return 2
        figures += rep.figures
        cmd = " ".join(["devjax", *args.argv])
        path = None if args.no_write else write(rep.name, rep.payload, rep.rows, args.results,
                                                cmd)  # fmt: skip
        where = f" -> {path}" if path else ""
        print(f"bench {name}: {time.perf_counter() - t1:.1f} s{where}", flush=True)
    print("\n".join(["", *table(figures), ""]))
    print(f"devjax bench {args.bench}: {time.perf_counter() - t0:.0f} s")
    return 0


def _check(args: argparse.Namespace) -> int:
    """Verify a run directory: 0 intact, 1 damaged (each damaged file named), 2 not one."""
    from devjax.run.check import check
    from devjax.run.rundir import RunDirError

    try:
        lines, ok = check(args.run_dir)
    except RunDirError as e:
        print(f"devjax check: error: {e}", file=sys.stderr)
        return 2
    for line in lines:
        print(line)
    print(f"{args.run_dir}: {'intact' if ok else 'DAMAGED'}")
    return 0 if ok else 1


def _view(args: argparse.Namespace) -> int:
    from devjax.record import viewer

    try:
        return viewer.view(args.run_dir, web=args.web, web_port=args.web_port,
                           grpc_port=args.grpc_port, bind=args.bind)  # fmt: skip
    except ValueError as e:
        print(f"devjax view: {e}", file=sys.stderr)
        return 2


def _stages(text: str) -> list[int]:
    try:
        return [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise ValueError(f"--stages must be like 1,2,3, got {text!r}") from None


def _sweep(args: argparse.Namespace) -> int:
    from devjax.run import sweep

    out = args.out or str(Path("runs") / Path(args.sweep).stem)
    try:
        path = sweep.sweep(
            args.sweep,
            out,
            stages=tuple(_stages(args.stages)),
            resume=args.resume,
            force=args.force,
            extra=tuple(args.overrides),
            progress=not args.quiet,
            reuse=args.reuse,
            executor=args.executor,
            address=args.address,
            workers=args.workers,
        )
    except ValueError as e:
        print(f"devjax sweep: error: {e}", file=sys.stderr)
        return 2
    print(f"summary: {path}")
    return 0


def _run_options(p: argparse.ArgumentParser, out_help: str) -> None:
    """The options ``run`` and ``sweep`` share."""
    p.add_argument("overrides", nargs="*", help="key.path=value config overrides")
    p.add_argument("--out", default=None, help=out_help)
    p.add_argument(
        "--stages",
        default="1,2,3",
        help="stages to run, e.g. 1 or 1,2; 4 is the teaching study, 5 the exploration study",
    )
    p.add_argument("--resume", action="store_true", help="skip stages already complete")
    p.add_argument("--force", action="store_true", help="replace another config's run")
    p.add_argument(
        "--quiet",
        action="store_true",
        help="no progress bar (run: nor what the stages found, at the end)",
    )
    p.add_argument("--record", action="store_true", help="write a rerun recording, "
                   "recording.rrd (record.enabled=true; see `devjax view`)")  # fmt: skip


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="devjax", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    e = sub.add_parser("explore", help="run Stage I swipes on one object and save the dataset")
    e.add_argument("overrides", nargs="*", help="key.path=value config overrides")
    e.add_argument("--out", required=True, help="output folder for explore.npz/json")
    e.add_argument("--config", default=None, help="YAML config (default: built-in defaults)")
    e.add_argument("--n", type=int, default=None, help="swipes, stage1.n (default 64; "
                   "re-runs of grasps come on top)")  # fmt: skip
    e.add_argument("--seed", type=int, default=None, help="seed (default 0)")
    e.add_argument(
        "--backend",
        default=None,
        help=f"physics engine, {BACKENDS}: mjx (MuJoCo MJX), mjx-warp (MJX's MuJoCo Warp "
        "implementation: pip install '.[warp]'), cpu (MuJoCo C) or auto (where JAX sees "
        "an accelerator, mjx-warp if Warp is installed, else mjx; cpu without one; the "
        "default)",
    )
    e.add_argument("--object", default=None, help="stage1.object, a library name (box5)")
    e.add_argument("--threads", type=int, default=None, help="CPU threads (default: all)")
    e.add_argument(
        "--batch",
        type=int,
        default=None,
        help="worlds per engine call, stage1.batch (default: cpu 1024, mjx 4096)",
    )
    e.add_argument(
        "--no-perception",
        action="store_true",
        help="skip the range camera (no visible, feat_before, feat_after in the dataset)",
    )
    e.add_argument("--quiet", action="store_true", help="no progress bar")
    e.set_defaults(func=_explore)

    r = sub.add_parser("run", help="run the stages of a config into a run directory")
    r.add_argument(
        "config", nargs="?", default=None, help="YAML config (default: configs/paper.yaml)"
    )
    _run_options(r, "run directory (default: runs/<config name>)")
    r.add_argument("--distributed", action="store_true", help="one run over several hosts "
                   "(jax.distributed.initialize; devices=null unless given): "
                   "devjax/run/distributed.py, docs/scale.md")  # fmt: skip
    r.add_argument("--profile", action="store_true", help="where the time went: "
                   "profile.json (compiles, physics, XLA, fitting...) and profile.pstats "
                   "in the run directory (devjax/run/profile.py)")  # fmt: skip
    r.set_defaults(func=_run)

    w = sub.add_parser("sweep", help="one run per point of a grid of overrides, one CSV")
    w.add_argument("sweep", help="sweep YAML (base, set, grid or points)")
    _run_options(w, "sweep directory (default: runs/<sweep name>)")
    w.add_argument("--reuse", default=None, help="a run directory whose complete stages a "
                   "point copies where it would compute the same (e.g. stages 1-2 of a "
                   "teaching sweep)")  # fmt: skip
    w.add_argument("--executor", default="local", help="local (this process, one point "
                   "after another) or ray (a Ray task a point: run/executors.py)")  # fmt: skip
    w.add_argument("--address", default=None, help="with --executor ray: a running Ray "
                   "cluster's address (default: start a local instance)")  # fmt: skip
    w.add_argument("--workers", type=int, default=None, help="with --executor ray: points "
                   "at once on the local instance (default: every core)")  # fmt: skip
    w.set_defaults(func=_sweep)

    v = sub.add_parser("view", help="open a run's recording in the rerun viewer")
    v.add_argument("run_dir", help="a run directory with recording.rrd (devjax run --record)")
    v.add_argument("--web", action="store_true", help="serve the web viewer instead of "
                   "opening the native one (for a machine without a display)")  # fmt: skip
    v.add_argument("--web-port", type=int, default=9090, help="the web viewer's HTTP port")
    v.add_argument("--grpc-port", type=int, default=9876, help="the recording's gRPC port")
    v.add_argument("--bind", default="127.0.0.1", help="address to serve on (0.0.0.0: all)")
    v.set_defaults(func=_view)

    b = sub.add_parser("bench", help="the figures of merit beside their peers, on this "
                       "machine (devjax/bench)")  # fmt: skip
    kinds = b.add_subparsers(dest="bench", required=True)
    from devjax.bench import BENCHES, HELP, options

    for name in ("all", *BENCHES):
        k = kinds.add_parser(name, help=HELP[name])
        k.add_argument("--backend", default="auto", help=f"physics engine, {BACKENDS}")
        k.add_argument("--results", default="benchmarks/results", help="where the JSON "
                       "goes (in a clone: RESULTS.md's summary follows)")  # fmt: skip
        k.add_argument("--no-write", action="store_true", help="print only")
        if name == "all":
            k.add_argument("--worlds", type=int, nargs="+", default=None,
                           help="worlds for rollout (and swipes for perception)")  # fmt: skip
        else:
            options.add_arguments(name, k)
        k.set_defaults(func=_bench)

    c = sub.add_parser("check", help="verify a run directory's artifacts against its records")
    c.add_argument("run_dir", help="a run directory (devjax run --out)")
    c.set_defaults(func=_check)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    # Overrides may come anywhere among the options (argparse's intermixed parsing does not
    # work with subcommands): take the leftover key=value words as overrides.
    args, rest = parser.parse_known_args(argv)
    extra = [w for w in rest if "=" in w and not w.startswith("-")]
    if len(extra) != len(rest) or (extra and not hasattr(args, "overrides")):
        parser.error(f"unrecognized arguments: {' '.join(w for w in rest if w not in extra)}")
    if extra:
        args.overrides = [*args.overrides, *extra]
    args.argv = list(sys.argv[1:] if argv is None else argv)  # as typed (bench records it)
    if getattr(args, "record", False):
        args.overrides = [*args.overrides, "record.enabled=true"]
    if args.command not in ("view", "check", "bench"):  # those need no JAX, or time compiles
        _enable_compilation_cache()
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
