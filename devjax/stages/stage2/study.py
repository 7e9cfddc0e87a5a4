"""The Fig. 13 study: the effect predictors of grasp and push on one box at the table's
centre, for end directions all around and at each of ``study_heights`` (the vertical axis:
a grasp lifts what it carries), beside what the physics did with those ends."""

from __future__ import annotations

import jax
import numpy as np

from devjax.stages.config import RunConfig
from devjax.stages.predictors import Predictors
from devjax.stages.primitives import primitive_params
from devjax.stages.stage2.trials import execute
from devjax.world.objects import get_object


def study(cfg: RunConfig, executed: list[dict], predictors: Predictors, key) -> dict:
    """The Fig. 13 study: for grasp and push, ends all around on the study object at the
    table's centre; the predicted and the measured displacement of each."""
    s2 = cfg.stage2
    names = [p["name"] for p in executed]
    chosen = [b for b in ("grasp", "push") if b in names and b in predictors.effect]
    if not chosen:
        return {}
    obj = get_object(s2.study_object)
    theta = 2 * np.pi * np.arange(s2.study_directions) / s2.study_directions
    heights = s2.study_heights if s2.study_heights is not None else (np.nan,)
    grid = np.meshgrid(theta, np.asarray(s2.study_reaches), np.asarray(heights, float))
    th, rr, hh = (a.ravel() for a in grid)
    n = len(th)
    out = {}
    for i, b in enumerate(chosen):
        p = executed[names.index(b)]
        params = primitive_params(p, cfg.stage1.sampler.init, n)
        end = params.end.copy()
        end[:, 0] = params.target[:, 0] + rr * np.cos(th)
        end[:, 1] = params.target[:, 1] + rr * np.sin(th)
        end[:, 2] = np.where(np.isnan(hh), end[:, 2], hh)
        params = params._replace(end=end)
        origin = np.tile([0.0, 0.0, cfg.world.table_top + obj.half_height], (n, 1))
        arrays = execute(cfg, [obj], np.zeros(n, np.int32), np.zeros(n, np.int32), params,
                         origin.astype(np.float32), jax.random.fold_in(key, i))  # fmt: skip
        fb = np.nan_to_num(arrays["feat_before"])
        pred = np.asarray(predictors.eff(b, fb, end))
        measured = arrays["feat_after"][:, 1:4] - arrays["feat_before"][:, 1:4]
        seen = arrays["feat_after"][:, 0] > 0.5
        offset = end[:, :2] - params.target[:, :2]
        out[b] = {
            "theta_deg": np.degrees(th).round(2).tolist(),
            "reach": rr.round(4).tolist(),
            "end_height": end[:, 2].round(4).tolist(),
            "end_offset": offset.round(4).tolist(),
            "predicted": pred[:, 1:4].round(4).tolist(),
            "measured": np.where(seen[:, None], measured, np.nan).round(4).tolist(),
            "start": arrays["feat_before"][:, 1:4].round(4).tolist(),
            "predicted_afforded": np.asarray(predictors.aff(b, fb)).tolist(),
            "predicted_follow": follow_end(pred[:, 1:3], offset),
            "measured_follow": follow_end(measured[seen, :2], offset[seen]),
        }
    return out


def follow_end(moves: np.ndarray, offset: np.ndarray) -> dict | None:
    """How displacements (M, 2) follow the end offsets (M, 2) they were made with, about
    their mean (the part every end shares, such as the push on the way to the target):
    ``cos`` the mean cosine between a displacement's deviation and its offset's direction
    (1: carried along the end), ``gain`` the deviations' mean length over the offsets' (1:
    carried as far as the hand went, 0: the same whatever the end), ``mean`` the shared
    part (m)."""
    if len(moves) < 3:
        return None
    dev = moves - moves.mean(0)
    norm = np.linalg.norm(dev, axis=1)
    reach = np.linalg.norm(offset, axis=1)
    cos = (dev * offset).sum(1) / np.maximum(norm * reach, 1e-12)
    return {
        "cos": float(cos.mean()),
        "gain": float(norm.mean() / max(reach.mean(), 1e-12)),
        "mean": moves.mean(0).round(4).tolist(),
    }
