"""Swipes per second and physics steps per second of the rollout engines.

  python benchmarks/bench_rollout.py --backend mjx|cpu [--batches 1024 4096 16384 65536]
      [--threads K] [--objects K] [--set iterations=6 --set max_contact_points=16 ...]
      [--tag NAME]

Stage I swipes on the 5 cm box (4 s simulated per swipe plus the settling time after it).
``--objects K`` (1-3) puts K - 1 more boxes on the table beside it (SECOND_OBJECTS, at
fixed spots 20 cm to either side of the placement area, where a swipe's hand and forearm
can reach them), so that a run measures what more objects cost each engine per step.
For each batch size: compile first (reported on its own: the MJX rollout's ahead-of-time
build, or the CPU engine's jitted controller), one warm-up run of the same shape, then one
timed run ending in ``block_until_ready`` (the engines return numpy arrays, which waits for
the device); the warm-up's own wall time is kept beside it. ``--no-warmup`` times the first
run after the build instead: on MJX the ahead-of-time build already holds the whole
executable, and at 65,536 worlds a warm-up is a minute of a card's time.
``--set`` overrides WorldConfig fields, for both engines alike.
MJX also reports device memory: the executable's own estimate (arguments + outputs +
temporaries) and, on GPU, the allocator's peak. Writes benchmarks/results/*.json and regenerates
RESULTS.md's summary.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from collections.abc import Iterator

import jax
import numpy as np

import _results  # benchmarks/ is on sys.path when a script in it runs
from devjax.engine import Swipes, make_engine
from devjax.perception import contact_pattern
from devjax.world import WorldConfig, get_object, sample_stage1
from devjax.world.placement import scene_qpos

# The boxes beside the swiped one in a scene of K objects, and where they stand (x, y).
SECOND_OBJECTS = (("box6", (0.05, 0.20)), ("box4", (-0.05, -0.20)))


def parse_settings(pairs: list[str]) -> dict:
    """``key=value`` strings into WorldConfig overrides (ints, floats, True/False, None or
    strings)."""
    fields = {f.name for f in dataclasses.fields(WorldConfig)}
    out = {}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        if not sep or key not in fields:
            raise SystemExit(f"--set wants key=value with a WorldConfig field, got {pair!r}")
        for cast in (int, float):
            try:
                out[key] = cast(raw)
                break
            except ValueError:
                continue
        else:
            words = {"None": None, "True": True, "False": False}
            out[key] = words.get(raw, raw)
    return out


def _memory(engine, n: int) -> dict:
    """Device memory of the MJX executable for n worlds (bytes)."""
    out = {}
    exe = next(iter(engine._compiled.values())) if len(engine._compiled) == 1 else None
    if exe is not None:
        try:
            ma = exe.memory_analysis()
            out["executable_bytes"] = int(
                ma.argument_size_in_bytes + ma.output_size_in_bytes + ma.temp_size_in_bytes
            )
        except Exception:  # noqa: BLE001 - not every backend implements it
            pass
    stats = jax.devices()[0].memory_stats() or {}
    if "peak_bytes_in_use" in stats:
        out["peak_bytes_in_use"] = int(stats["peak_bytes_in_use"])
    if "executable_bytes" in out:
        out["executable_bytes_per_1k_worlds"] = out["executable_bytes"] * 1000 / n
    return out


def bench(
    backend: str,
    batches: list[int],
    threads: int,
    settle: int,
    obj: str,
    over: dict,
    warmup: bool = True,
    objects: int = 1,
) -> Iterator[dict]:
    """One result row per batch size, yielded as soon as it is measured."""
    cfg = WorldConfig(**over)
    spec = get_object(obj)
    others = SECOND_OBJECTS[: objects - 1]
    scene = (spec, *(get_object(name) for name, _ in others))
    for n in batches:
        params, placement = sample_stage1(jax.random.key(n), n)
        origin = np.c_[placement, np.full(n, spec.half_height)]
        swipes = Swipes(np.zeros(n, int), params, origin)
        with make_engine(backend, cfg, [scene], batch=n, nthread=threads) as engine:
            if objects > 1:  # the same swipes, the other boxes where SECOND_OBJECTS puts them
                centres = np.concatenate(
                    [origin[:, None], np.tile([[*xy, np.nan] for _, xy in others], (n, 1, 1))],
                    axis=1,
                )
                start = scene_qpos(cfg, engine.models[0].qpos0, engine.index, scene, centres,
                                   origin + params.init)  # fmt: skip
                swipes = Swipes(swipes.object_index, params, origin, start=start)
            if backend == "mjx":
                compile_s = engine.compile(n, settle_steps=settle)
            else:
                compile_s = engine.warmup(n)
            first_s = None
            if warmup:  # same shape; timed too, to show what skipping it would have read
                t0 = time.perf_counter()
                engine.run(swipes, settle_steps=settle)
                first_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            out = engine.run(swipes, settle_steps=settle).rollouts
            wall = time.perf_counter() - t0
            mem = _memory(engine, n) if backend == "mjx" else {}
        steps = n * (cfg.n_control + settle) * cfg.substeps
        row = {
            "batch": n,
            "objects": objects,
            "wall_s": wall,
            "compile_s": compile_s,
            "warmed_up": warmup,
            "warmup_wall_s": first_s,
            "swipes_per_s": n / wall,
            "steps_per_s": steps / wall,
            "diverged": int(out.diverged.sum()),
            "patterns": np.bincount(contact_pattern(out.tactile), minlength=4).tolist(),
            **mem,
        }
        per_k = row.get("executable_bytes_per_1k_worlds")
        print(
            f"{backend:4s} K={objects} batch {n:6d}  {n / wall:8.1f} swipes/s  "
            f"{steps / wall / 1e3:9.1f} k steps/s  compile {compile_s:6.2f} s"
            + (f"  {per_k / 2**20:.0f} MiB/1k worlds" if per_k else "")
            + (f"  ({threads} threads)" if backend == "cpu" else "")
            + f"  patterns {row['patterns']}  diverged {row['diverged']}"
            + (f"  (warm-up run {first_s:.1f} s, timed {wall:.1f} s)" if warmup else ""),
            flush=True,
        )
        yield row


def header(backend: str, threads: int, settle: int, obj: str, over: dict) -> dict:
    """What the runs of one invocation share (the JSON's top level)."""
    cfg = WorldConfig(**over)
    return {
        "backend": backend,
        "device": jax.devices()[0].device_kind if backend == "mjx" else "cpu",
        "threads": threads if backend == "cpu" else None,
        "object": obj,
        "settings": over,
        "settle_steps": settle,
        "timestep": cfg.timestep,
        "substeps": cfg.substeps,
        "n_control": cfg.n_control,
        "runs": [],
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--backend", choices=["cpu", "mjx"], default="cpu")
    p.add_argument("--batches", type=int, nargs="+", default=[1024, 4096])
    p.add_argument("--threads", type=int, default=os.cpu_count())
    p.add_argument("--settle-steps", type=int, default=25)
    p.add_argument("--object", default="box5")
    p.add_argument(
        "--objects",
        type=int,
        default=1,
        choices=[1, 2, 3],
        help="objects in each world (the swiped one and K - 1 boxes beside it)",
    )
    p.add_argument("--set", action="append", default=[], help="WorldConfig override key=value")
    p.add_argument("--tag", default="", help="suffix for the results file name")
    p.add_argument("--no-warmup", action="store_true", help="time the first run after the build")
    p.add_argument("--no-write", action="store_true", help="print only")
    args = p.parse_args()
    over = parse_settings(args.set)
    label = ", ".join(f"{k}={v}" for k, v in over.items()) or "default settings"
    if args.objects > 1:
        label = f"K={args.objects} objects, {label}"
    name = f"bench_rollout-{args.backend}" + (f"-{args.tag}" if args.tag else "")
    res = header(args.backend, args.threads, args.settle_steps, args.object, over)
    res["objects"] = args.objects
    runs = bench(
        args.backend,
        args.batches,
        args.threads,
        args.settle_steps,
        args.object,
        over,
        warmup=not args.no_warmup,
        objects=args.objects,
    )
    # Each batch size is written as soon as it is measured: a run cut off by a time limit
    # keeps the sizes it finished (the JSON holds all of them so far).
    for row in runs:
        res["runs"].append(row)
        if not args.no_write:
            path = _results.write(name, res, _rows(args.backend, res, row, label))
            print(f"wrote {path}")


def _rows(backend: str, res: dict, r: dict, label: str) -> list[tuple[str, str, str]]:
    """The rows (figure, value, batch) of one batch size's run ``r`` (kept in its JSON)."""
    who = f"{res['threads']} threads" if backend == "cpu" else res["device"]
    batch = str(r["batch"])
    rows = [
        (f"{backend} swipes/s ({who}, {label})", f"{r['swipes_per_s']:.1f}", batch),
        (f"{backend} physics steps/s ({who}, {label})", f"{r['steps_per_s']:.3g}", batch),
        (f"{backend} compile s ({label})", f"{r['compile_s']:.1f}", batch),
    ]
    if "executable_bytes_per_1k_worlds" in r:
        per_k = r["executable_bytes_per_1k_worlds"] / 2**20
        rows.append((f"mjx device MiB per 1k worlds ({label})", f"{per_k:.0f}", batch))
    return rows


if __name__ == "__main__":
    main()
