"""Goal emulation alone (eq. 7, no sequence): how close the planner's single step comes to
a goal it can reach, against the best an exhaustive simulation finds from the same start.
"""

from __future__ import annotations

import time

import jax
import numpy as np

from devjax.stages.config import RunConfig
from devjax.stages.primitives import random_ends
from devjax.stages.stage3.planner import Planner, best_step, refine
from devjax.stages.stage3.tasks import STREAM_EMULATION, Log, scene_runner
from devjax.world.objects import get_object
from devjax.world.swipe import SwipeParams


def emulation_study(cfg: RunConfig, planner: Planner, coarse: Planner, names, kinds, swipes,
                    log: Log):  # fmt: skip
    """Goal emulation alone (eq. 7) on held-out single-step goals: each goal is where a
    random execution (random primitive, Stage II.b's random end) left the first task's
    moved object from a random placement; the robot, reset to that placement, plans the
    step (the grid's choice and the refined one) and executes each; the exhaustive
    simulation runs every end of a coarse grid (``exhaustive``) of every primitive from the
    same start (``coarse``: the planner on that grid). Errors are the truth's (the object's
    final centre against the goal's)."""
    s3 = cfg.stage3
    m = s3.emulation_goals
    if m < 1:
        return []
    scene = (get_object(s3.tasks[0].objects[0]),)
    key = jax.random.fold_in(jax.random.key(cfg.seed), STREAM_EMULATION)
    rng = np.random.default_rng((cfg.seed, STREAM_EMULATION))
    half = 0.5 * np.asarray(cfg.world.placement_area)
    xy = rng.uniform(-0.5, 0.5, (m, 2)) * half  # the placement area's middle half
    centres = np.c_[xy, np.full(m, np.nan)][:, None]
    b = rng.integers(0, len(names), m)
    params = SwipeParams(*(np.asarray(f)[b] for f in swipes))
    params = params._replace(end=random_ends(jax.random.fold_in(key, 1), params, cfg))
    rows = []
    with scene_runner(cfg, scene, key) as runner:
        idx = np.zeros(m, np.int64)
        start = runner.reset(idx, centres)
        after, _ = runner.step(start, idx, [kinds[i] for i in b], params)
        centre = runner.index.objects_qpos[0] + np.arange(3)
        goal_true = after.qpos[:, centre]
        goal_seen = after.remembered()
        f0 = start.remembered()
        rest_z = f0[:, :, 3]
        grid, fine = [], []
        for i in range(m):
            s = best_step(planner, f0[i], goal_seen[i], np.int32(-1), rest_z[i])
            grid.append(jax.tree.map(np.asarray, s))
            r = refine(planner, s, f0[i], goal_seen[i], rest_z[i], np.int32(-1))
            fine.append(jax.tree.map(np.asarray, r))
        # Execute both choices, then every coarse end, from the same start.
        plans = grid + fine
        prim = np.array([int(p.primitive) for p in plans])
        ends = np.stack([p.end for p in plans])
        ex = np.asarray(coarse.ends)  # (B, E, 3)
        n_ends = ex.shape[1]
        all_b = np.repeat(np.arange(len(names)), n_ends)
        all_end = ex.reshape(-1, 3)
        rep = np.r_[np.tile(np.arange(m), 2), np.repeat(np.arange(m), len(all_b))]
        pb = np.r_[prim, np.tile(all_b, m)]
        pe = np.r_[ends, np.tile(all_end, (m, 1))].astype(np.float32)
        run_params = SwipeParams(*(np.asarray(f)[pb] for f in swipes))._replace(end=pe)
        t0 = time.perf_counter()
        done, _ = runner.step(start.take(rep), np.zeros(len(rep), np.int64),
                              [kinds[i] for i in pb], run_params)  # fmt: skip
        log(f"stage 3: goal emulation: {m} goals, {len(rep)} executions in "
            f"{time.perf_counter() - t0:.1f} s")  # fmt: skip
        err = np.linalg.norm(done.qpos[:, centre] - goal_true[rep], axis=1)
    ex_err = err[2 * m :].reshape(m, -1)
    moved = np.linalg.norm(goal_true - start.qpos[:, centre], axis=1)

    def choice(step, executed_cm):
        return {"primitive": names[int(step.primitive)], "end": step.end.round(4).tolist(),
                "predicted_cm": float(100 * step.error), "executed_cm": executed_cm}  # fmt: skip

    for i in range(m):
        best = int(np.argmin(ex_err[i]))
        rows.append({
            "goal_primitive": names[int(b[i])],
            "goal_displacement_cm": float(100 * moved[i]),
            "grid": choice(grid[i], float(100 * err[i])),
            "refined": choice(fine[i], float(100 * err[m + i])),
            "exhaustive": {"primitive": names[int(all_b[best])],
                           "end": all_end[best].round(4).tolist(),
                           "executed_cm": float(100 * ex_err[i, best])},
        })  # fmt: skip
    return rows


def emulation_summary(rows: list[dict]) -> dict:
    if not rows:
        return {}
    med = {
        f"{part}_{what}": float(np.median([r[part][what] for r in rows]))
        for part, what in (("grid", "executed_cm"), ("refined", "executed_cm"),
                           ("exhaustive", "executed_cm"), ("grid", "predicted_cm"),
                           ("refined", "predicted_cm"))
    }  # fmt: skip
    return {**med, "n": len(rows)}
