"""What Stage II and Stage III execute and see with: a primitive's Table I swipe, Stage
II.b's random ends, the camera of the executions.

- ``primitive_params``: n copies of a primitive's swipe (eq. 3: Stage I's ``init``, the
  cluster's mean ``target`` and ``end``, its ``close`` and ``open``).
- ``random_ends``: Stage II.b's ends, the target plus a horizontal offset of random
  direction and length, at a random height (the goal-emulation study draws its goals so).
- ``camera_of``: the camera with Stage II's tight self-filter (``stage2.self_padding``),
  which sees a held object where the hand carried it.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from devjax.perception.camera import CameraConfig
from devjax.stages.config import RunConfig
from devjax.world.swipe import SwipeParams


def primitive_params(p: dict, init, n: int) -> SwipeParams:
    """n copies of primitive p's swipe (eq. 3), starting at ``init``."""
    par = p["params"]

    def rows(v, width=None):
        a = np.asarray(v, np.float32)
        return np.broadcast_to(a, (n, width) if width else (n,)).copy()

    return SwipeParams(
        rows(init, 3), rows(par["target"], 3), rows(par["end"], 3), rows(par["close"]),
        rows(par["open"]),
    )  # fmt: skip


def random_ends(key, params: SwipeParams, cfg: RunConfig, reach=None) -> np.ndarray:
    """(N, 3) float32 Stage II.b's ends: the target plus a horizontal offset of uniform
    direction and length in ``reach`` (None: ``end_reach``), at a height uniform in
    ``end_height`` above the object's centre (or the primitive's own end height)."""
    n = len(params.end)
    k_dir, k_len, k_height = jax.random.split(key, 3)
    theta = np.asarray(jax.random.uniform(k_dir, (n,), maxval=2 * np.pi))
    lo, hi = cfg.stage2.end_reach if reach is None else reach
    reach = np.asarray(jax.random.uniform(k_len, (n,), minval=lo, maxval=hi))
    end = np.array(params.end, np.float32)
    end[:, 0] = params.target[:, 0] + reach * np.cos(theta)
    end[:, 1] = params.target[:, 1] + reach * np.sin(theta)
    if cfg.stage2.end_height is not None:
        lo, hi = cfg.stage2.end_height
        end[:, 2] = np.asarray(jax.random.uniform(k_height, (n,), minval=lo, maxval=hi))
    return end.astype(np.float32)


def camera_of(cfg: RunConfig) -> CameraConfig:
    """The camera Stage II perceives with."""
    if cfg.stage2.self_padding is None:
        return cfg.camera
    return dataclasses.replace(cfg.camera, self_padding=cfg.stage2.self_padding)
