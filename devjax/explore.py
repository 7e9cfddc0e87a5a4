"""The explore job: Stage I swipes on one object, re-runs of every grasp, the dataset.

It samples N swipes (sampler.py), runs them on an engine (engine.py: ``cpu``, ``mjx`` or
``auto``; the engine runs them in chunks of ``batch`` worlds), then re-runs every execution
whose hand closed, with the hand opening midway between target and end (``open`` = 0.75:
the path reaches the target at 0.5 and the end at 1.0), as the paper's footnote 3 does.
Then the perception pass (observe.py) renders what the range camera saw of every execution:
``visible`` at every control step, ``feat_before`` and ``feat_after`` (``perceive=False``
leaves them out, for tactile-only runs at scale on a CPU, where the pass costs ~10x the
physics). The dataset's layout is the same whichever engine wrote it; its sidecar says which
ran and why.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from importlib import metadata

import jax
import numpy as np

from devjax import dataset
from devjax.camera import CameraConfig, check_sees_table
from devjax.engine import BACKENDS, Rollouts, make_engine, resolve_backend
from devjax.objects import ObjectSpec, get_object
from devjax.observe import Observer
from devjax.perception import PerceptionConfig
from devjax.sampler import Stage1Sampler, sample_stage1
from devjax.swipe import stack_params, take_params
from devjax.tactile import Pattern, compact_batch, contact_pattern
from devjax.world import WorldConfig

RELEASE_OPEN = 0.75
# The perception pass's depth noise draws from its own stream of the run's seed.
_PERCEPTION_STREAM = 1


@dataclasses.dataclass(frozen=True)
class ExploreConfig:
    """Everything that decides an exploration dataset."""

    n: int = 64
    seed: int = 0
    object: str = "box5"
    backend: str = "auto"
    batch: int | None = None  # worlds per engine call; None: the engine's own default
    settle_steps: int = 25
    perceive: bool = True
    world: WorldConfig = dataclasses.field(default_factory=WorldConfig)
    sampler: Stage1Sampler = dataclasses.field(default_factory=Stage1Sampler)
    camera: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    perception: PerceptionConfig = dataclasses.field(default_factory=PerceptionConfig)

    def __post_init__(self) -> None:
        if isinstance(self.n, bool) or not isinstance(self.n, int) or self.n <= 0:
            raise ValueError(f"n must be a positive integer, got {self.n!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.backend!r}")
        if self.batch is not None and self.batch <= 0:
            raise ValueError(f"batch must be > 0, got {self.batch}")
        if self.settle_steps < 0:
            raise ValueError("settle_steps must be >= 0")
        if not isinstance(self.perceive, bool):
            raise ValueError(f"perceive must be true or false, got {self.perceive!r}")
        if self.perceive:
            check_sees_table(self.camera, self.world)
        get_object(self.object)  # unknown names fail here, before any work


def _versions() -> dict[str, str]:
    out = {}
    for pkg in ("devjax", "mujoco", "mujoco-mjx", "jax", "numpy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


class _ChunkLog:
    """Reports finished engine chunks: to the progress bar each time, and as a log line (swipes
    done, seconds since the first chunk started, compiles included) at most every ``every_s``
    seconds and whenever all swipes expected so far are done (the end of each pass), so that
    a run cut off by a time limit still says how fast it went."""

    def __init__(self, bar, log: Callable[[str], None] | None, every_s: float = 10.0):
        self.bar, self.log, self.every_s = bar, log, every_s
        self.t0 = self.last = time.perf_counter()
        self.done, self.total = 0, 0

    def expect(self, n: int) -> None:
        self.total += n
        if self.bar is not None:
            self.bar.total = self.total
            self.bar.refresh()

    def __call__(self, n: int) -> None:
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
        now = time.perf_counter()
        if self.log is not None and (now - self.last >= self.every_s or self.done == self.total):
            self.last = now
            self.log(f"explore: {self.done}/{self.total} swipes in {now - self.t0:.1f} s")


def explore(
    cfg: ExploreConfig,
    *,
    nthread: int | None = None,
    progress: bool = False,
    log: Callable[[str], None] | None = None,
) -> tuple[dict[str, np.ndarray], dict]:
    """Run the exploration described by ``cfg``; returns (arrays, sidecar) of the dataset.

    ``progress`` shows a bar; ``log``, when given, gets a line every 10 s or so and after
    each pass (the first swipes, then the re-runs of grasps)."""
    obj: ObjectSpec = get_object(cfg.object)
    key = jax.random.key(cfg.seed)
    params, placement = sample_stage1(key, cfg.n, cfg.sampler, cfg.world.placement_area)
    origin = np.c_[placement, np.full(cfg.n, cfg.world.table_top + obj.half_height)]
    origin = origin.astype(np.float32)
    objects = np.zeros(cfg.n, np.int32)

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.n, unit="swipe", desc="explore", leave=False)
    backend, why = resolve_backend(cfg.backend)
    t0 = time.perf_counter()
    with make_engine(backend, cfg.world, [obj], batch=cfg.batch, nthread=nthread) as engine:
        chunk_log = _ChunkLog(bar, log)
        chunk_log.expect(cfg.n)
        first = engine.run(
            objects, params, origin, settle_steps=cfg.settle_steps, progress=chunk_log
        )
        first_pass_s = time.perf_counter() - t0
        closed = np.flatnonzero((first.close >= 0) & ~first.diverged)
        rerun_params = take_params(params, closed)._replace(
            open=np.full(len(closed), RELEASE_OPEN, np.float32)
        )
        chunk_log.expect(len(closed))
        second = (
            engine.run(
                objects[closed],
                rerun_params,
                origin[closed],
                settle_steps=cfg.settle_steps,
                progress=chunk_log,
            )
            if len(closed)
            else None
        )
    elapsed = time.perf_counter() - t0
    if bar is not None:
        bar.close()

    first_params = params._replace(close=first.close)
    if second is None:
        all_params, rolls = first_params, first
    else:
        all_params = stack_params(first_params, rerun_params._replace(close=second.close))
        rolls = Rollouts.concatenate([first, second])
    all_origin = np.concatenate([origin, origin[closed]])
    all_objects = np.concatenate([objects, objects[closed]])

    seen, perception_s = {}, 0.0
    if cfg.perceive:
        t1 = time.perf_counter()
        obs = Observer(cfg.world, [obj], cfg.camera, cfg.perception).observe(
            all_objects,
            all_params,
            all_origin,
            rolls,
            jax.random.fold_in(key, _PERCEPTION_STREAM),
        )
        perception_s = time.perf_counter() - t1
        seen = obs._asdict()
    arrays = {
        "init": all_params.init,
        "target": all_params.target,
        "end": all_params.end,
        "close": all_params.close,
        "open": all_params.open,
        "tactile": rolls.tactile,
        "tactile_compact": np.asarray(compact_batch(rolls.tactile, 4), np.int32),
        "obj_traj": rolls.obj_traj,
        "hand_traj": rolls.hand_traj,
        "obj_final": rolls.obj_final,
        "origin": all_origin,
        "object": all_objects,
        "rerun_of": np.concatenate([np.full(cfg.n, -1, np.int32), closed.astype(np.int32)]),
        "pattern": contact_pattern(rolls.tactile),
        "diverged": rolls.diverged,
        **seen,
    }
    meta = {
        "config": dataclasses.asdict(cfg),
        "seed": cfg.seed,
        "backend": backend,
        "backend_reason": why,
        "versions": _versions(),
        "objects": [obj.to_json()],
        "n_executions": int(len(rolls.diverged)),
        "perceived": cfg.perceive,
        "elapsed_s": elapsed,
        "first_pass_s": first_pass_s,
        "swipes_per_s": len(rolls.diverged) / elapsed,
        "perception_s": perception_s,
    }
    return arrays, meta


def summary(arrays: dict[str, np.ndarray]) -> dict:
    """Counts of each contact pattern among executions that did not diverge and, when the
    dataset was perceived, the mean fraction of control steps the object was visible in
    executions of each pattern."""
    ok = ~arrays["diverged"]
    pats = arrays["pattern"][ok]
    counts = {p.name.lower(): int((pats == p).sum()) for p in Pattern}
    out = {"executions": int(ok.sum()), "diverged": int((~ok).sum()), "patterns": counts}
    if "visible" in arrays:
        vis = arrays["visible"][ok].mean(axis=1)
        out["visible_fraction"] = {
            p.name.lower(): float(vis[pats == p].mean()) if (pats == p).any() else None
            for p in Pattern
        }
    return out


def write(
    cfg: ExploreConfig, out_dir, *, nthread: int | None = None, progress: bool = False
) -> tuple[dict, dict]:
    """Explore and save the dataset into ``out_dir`` (checked writable before any work)."""
    dataset.ensure_writable_dir(out_dir)
    arrays, meta = explore(cfg, nthread=nthread, progress=progress)
    meta["summary"] = summary(arrays)
    dataset.save(out_dir, arrays, meta)
    return arrays, meta
