"""The pause detector's sweep: boundary F1 of the motionese demonstrations against depth
noise, tremor and the speed threshold (the paper's motionese cue, Section III-D)."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from devjax.stages.config import RunConfig, Stage3Config
from devjax.stages.stage3.segmentation import boundary_f1
from devjax.stages.stage3.subgoals import segment
from devjax.stages.stage3.tasks import STREAM_SWEEP, Log, scene_runner, task_goal, task_placements
from devjax.stages.stage3.tutor import demonstrate
from devjax.stages.stage3.watch import watch
from devjax.world.objects import get_object


def pause_sweep(cfg: RunConfig, log: Log) -> list[dict]:
    """The pause detector against depth noise, tremor and speed threshold: ``sweep_demos``
    demonstrations of the last task's last kind (motionese) per (noise, tremor), rendered
    and segmented at each threshold; the mean boundary F1 and the pauses found."""
    s3 = cfg.stage3
    if s3.sweep_demos < 1:
        return []
    task = s3.tasks[-1]
    style = task.demos[-1].style
    scene = tuple(get_object(n) for n in task.objects)
    dt = 1.0 / s3.frame_rate
    rows = []
    for a, noise in enumerate(s3.sweep_noise):
        key = jax.random.fold_in(jax.random.fold_in(jax.random.key(cfg.seed), STREAM_SWEEP), a)
        demos, starts = [], []
        for tremor_i, tremor in enumerate(s3.sweep_tremor):
            for i in range(s3.sweep_demos):
                rng = np.random.default_rng((cfg.seed, STREAM_SWEEP, a, tremor_i, i))
                start = task_placements(cfg, task, rng)
                st = dataclasses.replace(style, tremor=tremor)
                demos.append(demonstrate(st, start[0], task_goal(task, start), dt, rng))
                starts.append(start)
        n = len(demos)
        with scene_runner(cfg, scene, key, depth_noise=noise) as runner:
            seen = watch(runner, np.zeros(n, np.int64), np.stack(starts), np.zeros(n, np.int64),
                         demos, require_seen=False)  # fmt: skip
        for threshold in s3.sweep_threshold:
            per = {tr: [] for tr in s3.sweep_tremor}
            found = {tr: [] for tr in s3.sweep_tremor}
            for j, (w, demo) in enumerate(zip(seen, demos, strict=True)):
                tremor = s3.sweep_tremor[j // s3.sweep_demos]
                try:
                    if w is None:  # the camera could not tell the objects apart at the start
                        raise ValueError("not seen")
                    seg = segment(w, threshold=threshold, min_pause_s=s3.pause_s,
                                  smooth_s=s3.smooth_s, move_min=s3.move_min)  # fmt: skip
                    per[tremor].append(boundary_f1(seg.pauses, demo.pauses, dt))
                    found[tremor].append(len(seg.pauses))
                except ValueError:
                    per[tremor].append(0.0)
                    found[tremor].append(0)
            for tremor in s3.sweep_tremor:
                rows.append({"depth_noise": noise, "tremor": tremor, "threshold": threshold,
                             "f1": float(np.mean(per[tremor])),
                             "pauses_found": float(np.mean(found[tremor])),
                             "true_pauses": style.pauses, "n": len(per[tremor])})  # fmt: skip
        log(f"stage 3: pause sweep: depth noise {noise} m done")
    return rows


def sweep_f1(rows: list[dict], s3: Stage3Config) -> float | None:
    hit = [r["f1"] for r in rows if r["depth_noise"] == s3.depth_noise
           and r["threshold"] == s3.speed_threshold
           and r["tremor"] == s3.tasks[-1].demos[-1].style.tremor]  # fmt: skip
    return float(hit[0]) if hit else None
