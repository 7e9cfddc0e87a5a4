"""The explore job: Stage I swipes on one object, re-runs of every grasp, the dataset.

It samples ``stage1.n`` swipes (world/sampler.py) and runs them (simulation.py: the run's
``backend``, in chunks of ``stage1.batch`` worlds), then re-runs every execution whose hand
closed, with the hand opening midway between target and end (``open`` = 0.75: the path
reaches the target at 0.5 and the end at 1.0), as the paper's footnote 3 does. The
perception pass renders what the range camera saw of every execution: ``visible`` at every
control step, ``feat_before`` and ``feat_after`` (``stage1.perceive: false`` leaves them
out, for tactile-only runs). The dataset's layout is the same whichever engine wrote it;
its sidecar says which ran and why.

``devjax explore`` and Stage I of ``devjax run`` read the same typed config (``RunConfig``:
``seed``, ``backend``, ``world``, ``camera``, ``perception`` and ``stage1``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from importlib import metadata

import jax
import numpy as np

from devjax.engine.batch import Batch, Swipes
from devjax.perception.tactile import Pattern, compact_batch, contact_pattern
from devjax.stages import dataset
from devjax.stages.config import RunConfig
from devjax.stages.grasp_outcomes import (
    grasp_outcomes,
    held_rate,
    motion_pattern,
    outcome_counts,
    pattern_agreement,
)
from devjax.stages.simulation import simulate
from devjax.world.objects import get_object
from devjax.world.sampler import sample_stage1

RELEASE_OPEN = 0.75
# The perception pass's depth noise draws from its own stream of the run's seed.
_PERCEPTION_STREAM = 1


def _versions() -> dict[str, str]:
    out = {}
    for pkg in ("devjax", "mujoco", "mujoco-mjx", "jax", "numpy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def stage1_swipes(cfg: RunConfig) -> Swipes:
    """The ``stage1.n`` first swipes: the sampler's parameters, the object resting at its
    placement on the table."""
    obj = get_object(cfg.stage1.object)
    n = cfg.stage1.n
    params, placement = sample_stage1(
        jax.random.key(cfg.seed), n, cfg.stage1.sampler, cfg.world.placement_area
    )
    origin = np.c_[placement, np.full(n, cfg.world.table_top + obj.half_height)]
    return Swipes(np.zeros(n, np.int32), params, origin.astype(np.float32))


def grasped(batch: Batch) -> np.ndarray:
    """(M,) rows of the executions whose hand closed and that did not diverge."""
    return np.flatnonzero((batch.rollouts.close >= 0) & ~batch.rollouts.diverged)


def release_reruns(first: Batch) -> Swipes | None:
    """Every grasp of the first pass again, opening the hand at RELEASE_OPEN (None if no
    swipe closed the hand)."""
    closed = grasped(first)
    if not len(closed):
        return None
    again = first.swipes.take(closed)
    return dataclasses.replace(
        again, params=again.params._replace(open=np.full(len(closed), RELEASE_OPEN, np.float32))
    )


def explore(
    cfg: RunConfig,
    *,
    nthread: int | None = None,
    progress: bool = False,
    log: Callable[[str], None] | None = None,
    swipes: Swipes | None = None,
) -> tuple[dict[str, np.ndarray], dict]:
    """Run Stage I's exploration of ``cfg``; returns (arrays, sidecar) of the dataset.

    ``progress`` shows a bar; ``log``, when given, gets a line every 10 s or so and after
    each pass (the first swipes, then the re-runs of grasps). ``swipes``: the first pass
    (None: ``stage1_swipes``, the sampler's; with ``stage1.explore: active`` the caller
    passes those its rounds chose, stages/stage1_active.py ``active_swipes``: that module
    runs this one, so it is called from above, run/stage1.py and the CLI)."""
    s1 = cfg.stage1
    obj = get_object(s1.object)
    if swipes is None and s1.explore == "active":
        raise ValueError("stage1.explore: active: the swipes are chosen in rounds by "
                         "stages/stage1_active.active_swipes; pass them as swipes=")  # fmt: skip
    swipes = stage1_swipes(cfg) if swipes is None else swipes
    n = len(swipes)
    key = jax.random.key(cfg.seed)
    run = simulate(
        cfg.world,
        [obj],
        swipes,
        backend=cfg.backend,
        batch=s1.batch,
        devices=cfg.devices,
        nthread=nthread,
        settle_steps=s1.settle_steps,
        then=release_reruns,
        camera=cfg.camera if s1.perceive else None,
        perception=cfg.perception,
        key=jax.random.fold_in(key, _PERCEPTION_STREAM),
        progress=progress,
        log=log,
    )
    batch, rolls = run.batch, run.batch.rollouts
    params = batch.executed_params
    closed = grasped(batch.take(slice(0, n)))
    arrays = {
        "init": params.init,
        "target": params.target,
        "end": params.end,
        "close": params.close,
        "open": params.open,
        "tactile": rolls.tactile,
        "tactile_compact": np.asarray(compact_batch(rolls.tactile, 4), np.int32),
        "obj_traj": rolls.obj_traj,
        "hand_traj": rolls.hand_traj,
        "obj_final": rolls.obj_final,
        "origin": batch.swipes.origin.astype(np.float32),
        "object": batch.swipes.object_index.astype(np.int32),
        "rerun_of": np.concatenate([np.full(n, -1, np.int32), closed.astype(np.int32)]),
        "pattern": contact_pattern(rolls.tactile),
        "diverged": rolls.diverged,
        **({} if run.seen is None else run.seen._asdict()),
    }
    meta = {
        "config": dataclasses.asdict(cfg),
        "seed": cfg.seed,
        "backend": run.backend,
        "backend_reason": run.backend_reason,
        "versions": _versions(),
        "objects": [obj.to_json()],
        "n_executions": int(len(rolls.diverged)),
        "perceived": s1.perceive,
        "elapsed_s": run.physics_s,
        "first_pass_s": run.first_pass_s,
        "swipes_per_s": len(rolls.diverged) / run.physics_s,
        "perception_s": run.perception_s,
    }
    return arrays, meta


def summary(arrays: dict[str, np.ndarray]) -> dict:
    """Counts of each contact pattern among executions that did not diverge; what became
    of the grasps by the object's motion relative to the hand (grasp_outcomes.py), the
    share of the reflex's own grasps held to the end, the patterns by that motion and
    how they agree with the touch bits'; and, when the dataset was
    perceived, the mean fraction of control steps the object was visible in executions
    of each pattern."""
    ok = ~arrays["diverged"]
    pats = arrays["pattern"][ok]
    counts = {p.name.lower(): int((pats == p).sum()) for p in Pattern}
    out = {"executions": int(ok.sum()), "diverged": int((~ok).sum()), "patterns": counts}
    outcomes = grasp_outcomes(arrays)
    out["grasp_outcomes"] = outcome_counts(outcomes)
    out["held_rate"] = held_rate(arrays, outcomes)
    motion = motion_pattern(arrays, outcomes)[ok]
    out["motion_patterns"] = {p.name.lower(): int((motion == p).sum()) for p in Pattern}
    out["pattern_agreement"] = pattern_agreement(pats, motion)
    if "visible" in arrays:
        vis = arrays["visible"][ok].mean(axis=1)
        out["visible_fraction"] = {
            p.name.lower(): float(vis[pats == p].mean()) if (pats == p).any() else None
            for p in Pattern
        }
    return out


def write(
    cfg: RunConfig, out_dir, *, nthread: int | None = None, progress: bool = False,
    swipes: Swipes | None = None,
) -> tuple[dict, dict]:  # fmt: skip
    """Explore (``swipes`` as ``explore`` takes them) and save the dataset into ``out_dir``
    (checked writable before any work)."""
    dataset.ensure_writable_dir(out_dir)
    arrays, meta = explore(cfg, nthread=nthread, progress=progress, swipes=swipes)
    meta["summary"] = summary(arrays)
    dataset.save(out_dir, arrays, meta)
    return arrays, meta
