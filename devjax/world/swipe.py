"""The swipe action: swipe(init, target, end, close, open) (paper Section III-A.3).

``init``, ``target`` and ``end`` are offsets (metres) from the object's centre at the start of
the swipe, measured at the hand's reference point (the centre of the palm surface). The path
is minimum-jerk init -> target -> end over the swipe's duration (4 s), as two segments that
meet at rest at the target halfway through. ``close`` and ``open`` are fractions of the
trajectory in [0, 1] at which the hand closes or opens, or -1 for "never"; the grasp reflex
(controller.py) can close the hand earlier than ``close``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jax import Array

from kernels import minjerk_via

# How far (metres, per axis) any swipe offset may reach from the object: the hand's mount
# travel around the placement area. Stage I uses far less.
MAX_OFFSET = 0.5


class SwipeParams(NamedTuple):
    """One swipe (unbatched shapes; a batch adds a leading N axis to every field).

    Fields:
      init: (3,) float32 offset of the start point.
      target: (3,) float32 offset of the via point reached at half time.
      end: (3,) float32 offset of the end point.
      close: () float32 fraction at which the hand closes, or -1.
      open: () float32 fraction at which the hand opens, or -1.
    """

    init: Array
    target: Array
    end: Array
    close: Array
    open: Array


def swipe_point(params: SwipeParams, origin: Array, u: Array) -> Array:
    """Reference-point position of the swipe at trajectory fraction u.

    Args:
      params: one swipe.
      origin: (3,) object centre at the start of the swipe (world frame).
      u: () trajectory fraction in [0, 1].

    Returns:
      (3,) world position.
    """
    return origin + minjerk_via(params.init, params.target, params.end, u)


def as_swipe_params(init, target, end, close, open) -> SwipeParams:  # noqa: A002
    """Batched SwipeParams (leading axis N) from array-likes, validated; see check_swipe_params."""
    init, target, end = (np.atleast_2d(np.asarray(a, np.float32)) for a in (init, target, end))
    close, open = (np.atleast_1d(np.asarray(a, np.float32)) for a in (close, open))  # noqa: A001
    params = SwipeParams(init, target, end, close, open)
    check_swipe_params(params)
    return params


def check_swipe_params(params: SwipeParams) -> None:
    """Raise ValueError naming the field and the first bad row of a batch of swipes.

    Offsets must be finite with every component within +-MAX_OFFSET; close and open must be
    -1 or in [0, 1]; all fields must agree on the batch size N.
    """
    n = None
    for name in ("init", "target", "end"):
        a = np.asarray(getattr(params, name))
        if a.ndim != 2 or a.shape[1] != 3:
            raise ValueError(f"swipe.{name} must have shape (N, 3), got {a.shape}")
        n = a.shape[0] if n is None else n
        if a.shape[0] != n:
            raise ValueError(f"swipe.{name} has {a.shape[0]} rows, expected {n}")
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            raise ValueError(
                f"swipe.{name}[{int(np.argmax(bad))}] is not finite: {a[np.argmax(bad)].tolist()}"
            )
        bad = (np.abs(a) > MAX_OFFSET).any(axis=1)
        if bad.any():
            raise ValueError(
                f"swipe.{name}[{int(np.argmax(bad))}] = {a[np.argmax(bad)].tolist()} "
                f"is out of range: each offset must be within +-{MAX_OFFSET} m"
            )
    for name in ("close", "open"):
        a = np.asarray(getattr(params, name))
        if a.shape != (n,):
            raise ValueError(f"swipe.{name} must have shape ({n},), got {a.shape}")
        ok = np.isfinite(a) & ((a == -1.0) | ((a >= 0.0) & (a <= 1.0)))
        if not ok.all():
            i = int(np.argmax(~ok))
            raise ValueError(
                f"swipe.{name}[{i}] = {float(a[i])} is out of range: "
                f"it must be -1 (never) or in [0, 1]"
            )
    if n == 0:
        raise ValueError("a swipe batch needs at least one swipe")


def stack_params(*batches: SwipeParams) -> SwipeParams:
    """Concatenate batches of swipes along N."""
    return SwipeParams(*(np.concatenate(f) for f in zip(*batches, strict=True)))


def take_params(params: SwipeParams, rows) -> SwipeParams:
    """Rows of a batch of swipes."""
    return SwipeParams(*(np.asarray(f)[rows] for f in params))


def mirror_x(init: Array) -> Array:
    """init mirrored in x about the object centre: (x, y, z) -> (-x, y, z) (paper eq. 1)."""
    return jnp.asarray(init) * jnp.array([-1.0, 1.0, 1.0], dtype=jnp.float32)
