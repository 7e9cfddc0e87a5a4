"""Swipes per second and physics steps per second of the rollout engines.

  devjax bench rollout [--backend auto|cpu|mjx|mjx-warp] [--worlds 256 | 4096 16384 65536]
      [--threads K] [--objects K] [--set iterations=6 --set max_contact_points=16 ...]
      [--tag NAME] [--no-warmup] [--no-peer]

Stage I swipes on the 5 cm box (4 s simulated per swipe plus the settling time after it).
``--objects K`` (1-4) puts K - 1 more boxes on the table beside it (SECOND_OBJECTS, at
fixed spots 20 cm to either side of the placement area, where a swipe's hand and forearm
can reach them, and a fourth 12 cm beyond its +x end), so that a run measures what more
objects cost each engine per step.
For each batch size: compile first (reported on its own: the MJX rollout's ahead-of-time
build, or the CPU engine's jitted controller), one warm-up run of the same shape, then one
timed run ending in ``block_until_ready`` (the engines return numpy arrays, which waits for
the device); the warm-up's own wall time is kept beside it. ``--no-warmup`` times the first
run after the build instead: on MJX the ahead-of-time build already holds the whole
executable, and at 65,536 worlds a warm-up is a minute of a card's time.
``--set`` overrides WorldConfig fields, for both engines alike.
MJX also reports device memory: the executable's own estimate (arguments + outputs +
temporaries) and, on GPU, the allocator's peak.

The peer, in the same run at the same worlds: for MJX, the CPU engine on ``--threads``
cores; for the CPU engine, bare MuJoCo C (``open_loop_c``: the controller's recorded
commands replayed open loop, all steps in a few ``mujoco.rollout`` calls), which is the
physics alone, so the ratio is what the closed loop (controller, touch, hand-over each
control interval) costs. Writes benchmarks/results/bench_rollout-*.json.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterator

import jax
import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from devjax.bench.results import Figure, Report
from devjax.engine import Swipes, make_engine
from devjax.perception import contact_pattern
from devjax.world import WorldConfig, get_object, sample_stage1
from devjax.world.placement import scene_qpos

# The boxes beside the swiped one in a scene of K objects, and where they stand (x, y).
SECOND_OBJECTS = (("box6", (0.05, 0.20)), ("box4", (-0.05, -0.20)), ("box8", (0.22, 0.0)))
CPU_PEER_WORLDS = 1024  # the most worlds MJX's CPU-engine peer runs (its rate is flat there)


def parse_settings(pairs: list[str]) -> dict:
    """``key=value`` strings into WorldConfig overrides (ints, floats, True/False, None or
    strings)."""
    fields = {f.name for f in dataclasses.fields(WorldConfig)}
    out = {}
    for pair in pairs:
        key, sep, raw = pair.partition("=")
        if not sep or key not in fields:
            raise ValueError(f"--set wants key=value with a WorldConfig field, got {pair!r}")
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
    warmup: bool | int = True,
    objects: int = 1,
    keep_engine: bool = False,
) -> Iterator[dict]:
    """One result row per batch size, yielded as soon as it is measured (``keep_engine``:
    the CPU engine, its controls recorded, in the row's ``_engine``, for the peer).
    ``warmup``: True, False, or the largest batch size that gets a warm-up run."""
    cfg = WorldConfig(**over)
    spec = get_object(obj)
    others = SECOND_OBJECTS[: objects - 1]
    scene = (spec, *(get_object(name) for name, _ in others))
    for n in batches:
        warm = warmup if isinstance(warmup, bool) else n <= warmup
        params, placement = sample_stage1(jax.random.key(n), n)
        origin = np.c_[placement, np.full(n, spec.half_height)]
        swipes = Swipes(np.zeros(n, int), params, origin)
        with make_engine(backend, cfg, [scene], batch=n, nthread=threads) as engine:
            engine.record_controls = keep_engine and backend == "cpu"
            if objects > 1:  # the same swipes, the other boxes where SECOND_OBJECTS puts them
                centres = np.concatenate(
                    [origin[:, None], np.tile([[*xy, np.nan] for _, xy in others], (n, 1, 1))],
                    axis=1,
                )
                start = scene_qpos(cfg, engine.models[0].qpos0, engine.index, scene, centres,
                                   origin + params.init)  # fmt: skip
                swipes = Swipes(swipes.object_index, params, origin, start=start)
            if backend != "cpu":  # the MJX engines build ahead of time
                compile_s = engine.compile(n, settle_steps=settle)
            else:
                compile_s = engine.warmup(n)
            first_s = None
            if warm:  # same shape; timed too, to show what skipping it would have read
                t0 = time.perf_counter()
                engine.run(swipes, settle_steps=settle)
                first_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            out = engine.run(swipes, settle_steps=settle).rollouts
            wall = time.perf_counter() - t0
            mem = _memory(engine, n) if backend != "cpu" else {}
            if backend == "mjx-warp":  # what MJWarp's buffers held, and were sized to
                mem["warp_buffer_peak_per_world"] = list(engine.buffer_peak)
                mem["warp_capacity_per_world"] = dataclasses.asdict(engine.capacity)
        steps = n * (cfg.n_control + settle) * cfg.substeps
        row = {
            "backend": backend,
            "batch": n,
            "objects": objects,
            "wall_s": wall,
            "compile_s": compile_s,
            "warmed_up": warm,
            "warmup_wall_s": first_s,
            "swipes_per_s": n / wall,
            "steps_per_s": steps / wall,
            "diverged": int(out.diverged.sum()),
            "patterns": np.bincount(contact_pattern(out.tactile), minlength=4).tolist(),
            **mem,
        }
        if keep_engine and backend == "cpu":
            row["_engine"] = engine  # closed, its recording kept
        yield row


def open_loop_c(engine, threads: int, steps_per_control: int, chunk: int = 25) -> dict:
    """The peer: the same worlds on bare MuJoCo C (``mujoco.rollout`` on ``threads``
    threads), replaying open loop the commands the CPU engine's controller gave in its last
    run (``record_controls``): the physics without the controller, the touch sensing and
    the per-interval hand-over. ``chunk`` control intervals a call (the states a call
    returns must fit in memory). Each call starts the solver's warm start afresh, as each
    of the engine's calls (one an interval) does: with ``chunk`` 1 the replay is the
    engine's physics step for step, with more its contacts drift apart in time (the same
    work, not the same trajectory). Returns the time, the rates and the final states."""
    rec = engine.recorded
    models, commands = rec["models"], rec["ctrl"]  # (n, T + settle, nu)
    n, intervals = commands.shape[:2]
    with mj_rollout.Rollout(nthread=threads) as pool:
        datas = [mujoco.MjData(models[0]) for _ in range(threads)]
        state0 = rec["state0"]
        t0 = time.perf_counter()
        for k in range(0, intervals, chunk):
            ctrl = np.repeat(commands[:, k : k + chunk], steps_per_control, axis=1)
            state, _ = pool.rollout(models, datas, state0, ctrl, nstep=ctrl.shape[1])
            state0 = state[:, -1]
        wall = time.perf_counter() - t0
    return {"wall_s": wall, "swipes_per_s": n / wall,
            "steps_per_s": n * intervals * steps_per_control / wall, "threads": threads,
            "chunk": chunk, "final_state": state0}  # fmt: skip


def peer_run(row: dict, threads: int, settle: int, obj: str, over: dict, objects: int) -> dict:
    """The peer of one measured row: MuJoCo C at the same worlds (the CPU engine for MJX,
    bare MuJoCo C open loop for the CPU engine)."""
    cfg = WorldConfig(**over)
    n = row["batch"]
    if row["backend"] != "cpu":  # its rate is flat beyond a thousand worlds or so
        m = min(n, CPU_PEER_WORLDS)
        cpu = next(bench("cpu", [m], threads, settle, obj, over, warmup=True, objects=objects))
        return {
            "peer": f"cpu engine at {m} worlds",
            **{k: cpu[k] for k in ("wall_s", "swipes_per_s", "steps_per_s")},
            "threads": threads,
        }
    peer = open_loop_c(row.pop("_engine"), threads, cfg.substeps)
    peer["final_state_finite"] = bool(np.isfinite(peer.pop("final_state")).all())
    return {"peer": "bare MuJoCo C, open loop", **peer}


def header(backend: str, threads: int, settle: int, obj: str, over: dict) -> dict:
    """What the runs of one invocation share (the JSON's top level)."""
    cfg = WorldConfig(**over)
    return {
        "backend": backend,
        "device": jax.devices()[0].device_kind if backend != "cpu" else "cpu",
        "threads": threads if backend == "cpu" else None,
        "object": obj,
        "settings": over,
        "settle_steps": settle,
        "timestep": cfg.timestep,
        "substeps": cfg.substeps,
        "n_control": cfg.n_control,
        "runs": [],
    }


def run(args) -> Report:
    from devjax.engine import resolve_backend

    backend = resolve_backend(args.backend)[0]
    over = parse_settings(args.set)
    label = ", ".join(f"{k}={v}" for k, v in over.items()) or "default settings"
    if args.objects > 1:
        label = f"K={args.objects} objects, {label}"
    name = f"bench_rollout-{backend}" + (f"-{args.tag}" if args.tag else "")
    res = header(backend, args.threads, args.settle_steps, args.object, over)
    res["objects"] = args.objects
    rows, figures = [], []
    for row in bench(backend, args.worlds, args.threads, args.settle_steps, args.object, over,
                     warmup=(not args.no_warmup if args.warmup_max is None
                             else args.warmup_max), objects=args.objects,
                     keep_engine=not args.no_peer):  # fmt: skip
        if not args.no_peer:
            row["peer"] = peer_run(row, args.threads, args.settle_steps, args.object, over,
                                   args.objects)  # fmt: skip
        row.pop("_engine", None)
        res["runs"].append(row)
        rows += _rows(backend, res, row, label)
        who = f"MuJoCo C, {args.threads} threads" if backend == "cpu" else res["device"]
        pr = row.get("peer")
        peer = ("skipped" if pr is None else
                f"{pr['peer']} ({pr['threads']} threads) {pr['swipes_per_s']:.1f}")  # fmt: skip
        figures.append(Figure(f"rollout: {backend} engine ({who}), {row['batch']} worlds, "
                              f"{label} (swipes/s)", f"{row['swipes_per_s']:.1f}", peer,
                              None if pr is None else row["swipes_per_s"] / pr["swipes_per_s"],
                              res["device"], row["compile_s"]))  # fmt: skip
    return Report(name, res, rows, figures)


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
