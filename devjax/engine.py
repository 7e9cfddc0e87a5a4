"""What every rollout engine shares: its output, its initial state, chunking, and the choice
of backend.

Two engines run the same world and the same controller (controller.py):

- ``cpu`` (engine_cpu.py): MuJoCo C, threaded, one control interval per ``rollout`` call;
- ``mjx`` (engine_mjx.py): MuJoCo MJX, ``jax.vmap`` over worlds and ``lax.scan`` over time,
  one jitted call per chunk of worlds.

``auto`` picks MJX where JAX sees an accelerator and the CPU engine otherwise.

Batching happens in one place: ``run_in_chunks`` cuts any number of swipes into chunks of
an engine's batch size and concatenates what they return; the engines only ever see one
chunk at a time.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import jax
import numpy as np

from devjax.objects import ObjectSpec
from devjax.swipe import SwipeParams, check_swipe_params, take_params
from devjax.world import WorldConfig, WorldIndex

BACKENDS = ("auto", "cpu", "mjx")


@dataclasses.dataclass(frozen=True)
class Rollouts:
    """What a batch of N swipes produced (numpy arrays, T = control steps).

    Rows of a diverged world are NaN (trajectories, final pose); its tactile row is what
    was sensed before it diverged and should not be used.

    Attributes:
      tactile: (N, T, 2) bool palm / finger contact in each control interval.
      obj_traj: (N, T, 7) float32 object position and quaternion after each interval.
      hand_traj: (N, T, 3) float32 reference-point position after each interval (the
        mount's qpos).
      flex_traj: (N, T, F) float32 finger and thumb joint angles after each interval
        (WorldIndex.flex_qpos order): with obj_traj and hand_traj, the whole pose, which
        perception renders the scene from.
      obj_final: (N, 7) float32 object pose after the settling time that follows the swipe.
      qpos_final: (N, nq) float32 the whole pose after the settling time.
      close: (N,) float32 trajectory fraction at which the hand closed, or -1.
      diverged: (N,) bool.
    """

    tactile: np.ndarray
    obj_traj: np.ndarray
    hand_traj: np.ndarray
    flex_traj: np.ndarray
    obj_final: np.ndarray
    qpos_final: np.ndarray
    close: np.ndarray
    diverged: np.ndarray

    @staticmethod
    def concatenate(parts: Sequence[Rollouts]) -> Rollouts:
        """The rollouts of several batches, in order."""
        fields = zip(*(dataclasses.astuple(p) for p in parts), strict=True)
        return Rollouts(*(np.concatenate(f) for f in fields))

    def quarantine(self) -> Rollouts:
        """The same rollouts with every diverged world's trajectories and poses set to NaN."""
        bad = self.diverged

        def nan_where_bad(a: np.ndarray) -> np.ndarray:
            return np.where(bad.reshape((-1,) + (1,) * (a.ndim - 1)), np.nan, a).astype(np.float32)

        names = ("obj_traj", "hand_traj", "flex_traj", "obj_final", "qpos_final")
        return dataclasses.replace(self, **{k: nan_where_bad(getattr(self, k)) for k in names})


def check_run_inputs(
    n_objects: int, object_index: np.ndarray, params: SwipeParams, origin: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Validated (object_index (N,) int64, origin (N, 3) float64); clear errors otherwise."""
    object_index = np.asarray(object_index)
    origin = np.asarray(origin, np.float64)
    if object_index.ndim != 1 or not np.issubdtype(object_index.dtype, np.integer):
        raise ValueError(f"object_index must be a 1-D integer array, got {object_index.dtype}")
    object_index = object_index.astype(np.int64)
    check_swipe_params(params)
    n = len(object_index)
    if origin.shape != (n, 3) or len(params.init) != n:
        raise ValueError(
            f"object_index, params and origin disagree on N: {n}, "
            f"{len(params.init)}, {origin.shape}"
        )
    if n and (object_index.min() < 0 or object_index.max() >= n_objects):
        raise ValueError("object_index out of range of the object table")
    if not np.isfinite(origin).all():
        raise ValueError("origin must be finite")
    return object_index, origin


def initial_qpos(
    qpos0: np.ndarray, index: WorldIndex, params: SwipeParams, origin: np.ndarray
) -> np.ndarray:
    """(N, nq) float64 start poses: reference point at origin + init, hand open, object
    upright at rest at origin.

    Args:
      qpos0: (nq,) the model's default pose (the same for every object: the object's part
        is overwritten).
      index: addresses into qpos.
      params: batched swipes (N).
      origin: (N, 3) object centres.
    """
    n = len(origin)
    q = np.tile(np.asarray(qpos0, np.float64), (n, 1))
    q[:, index.mount_qpos] = origin + np.asarray(params.init, np.float64)
    q[:, index.flex_qpos] = index.flex_open
    q[:, index.object_qpos : index.object_qpos + 3] = origin
    q[:, index.object_qpos + 3 : index.object_qpos + 7] = (1.0, 0.0, 0.0, 0.0)
    return q


def prepare_run(
    n_objects: int,
    qpos0: np.ndarray,
    index: WorldIndex,
    object_index: np.ndarray,
    params: SwipeParams,
    origin: np.ndarray,
    settle_steps: int,
    initial_qpos_hook: Callable[[np.ndarray], np.ndarray] | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What every engine's ``run`` does first: validate, then build the (N, nq) start poses
    (and apply the test hook). Returns (object_index, origin, qpos)."""
    object_index, origin = check_run_inputs(n_objects, object_index, params, origin)
    if settle_steps < 0:
        raise ValueError("settle_steps must be >= 0")
    qpos = initial_qpos(qpos0, index, params, origin)
    if initial_qpos_hook is not None:
        qpos = initial_qpos_hook(qpos)
    return object_index, origin, qpos


def run_in_chunks(
    run_chunk: Callable[[np.ndarray, SwipeParams, np.ndarray, np.ndarray], Rollouts],
    object_index: np.ndarray,
    params: SwipeParams,
    origin: np.ndarray,
    qpos: np.ndarray,
    chunk: int,
    progress: Callable[[int], None] | None = None,
) -> Rollouts:
    """Run N swipes as consecutive chunks of at most ``chunk`` worlds.

    Args:
      run_chunk: ``f(object_index, params, origin, qpos) -> Rollouts`` for one chunk.
      object_index, params, origin, qpos: (N, ...) inputs, already validated.
      chunk: the largest number of worlds given to ``run_chunk`` at once.
      progress: called with the number of swipes each finished chunk held.
    """
    if chunk < 1:
        raise ValueError(f"batch must be >= 1, got {chunk}")
    parts = []
    for start in range(0, len(object_index), chunk):
        rows = slice(start, start + chunk)
        parts.append(
            run_chunk(object_index[rows], take_params(params, rows), origin[rows], qpos[rows])
        )
        if progress is not None:
            progress(len(object_index[rows]))
    if not parts:
        raise ValueError("no swipes to run (N = 0)")
    return Rollouts.concatenate(parts)


def accelerator() -> str | None:
    """The platform of JAX's default device when it is an accelerator (gpu, tpu), else None."""
    platform = jax.default_backend()
    return None if platform == "cpu" else platform


def resolve_backend(backend: str) -> tuple[str, str]:
    """(engine name, why) for a requested backend: ``auto``, ``cpu`` or ``mjx``."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if backend != "auto":
        return backend, "requested"
    acc = accelerator()
    if acc is not None:
        return "mjx", f"auto: JAX sees an accelerator ({acc}: {jax.devices()[0].device_kind})"
    return "cpu", "auto: no accelerator visible to JAX, MuJoCo C on the CPU is faster there"


def make_engine(
    backend: str,
    cfg: WorldConfig,
    objects: Sequence[ObjectSpec],
    *,
    batch: int | None = None,
    nthread: int | None = None,
):
    """An engine of the named backend (``cpu`` or ``mjx``; resolve ``auto`` first).

    ``batch`` None keeps the engine's own default; ``nthread`` is for the CPU engine only."""
    kw = {} if batch is None else {"batch": batch}
    if backend == "cpu":
        from devjax.engine_cpu import CpuEngine

        return CpuEngine(cfg, objects, nthread=nthread, **kw)
    if backend == "mjx":
        from devjax.engine_mjx import MjxEngine

        return MjxEngine(cfg, objects, **kw)
    raise ValueError(f"make_engine needs backend 'cpu' or 'mjx', got {backend!r}")
