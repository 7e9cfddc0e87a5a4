"""The perception pass: what the robot's range camera saw during a batch of swipes.

Both engines record the whole pose after every control interval (``Rollouts``: obj_traj,
hand_traj, flex_traj) and after the settling time (qpos_final), and the ``Batch`` they
return carries the start poses. From those this pass rebuilds every frame's geom poses
with ``mjx.kinematics``, renders them (camera.py) and runs the image pipeline
(features.py), on JAX's default device:

- ``feat_before`` (N, 43): full-resolution features of the object at the start pose, before
  the hand moves;
- ``feat_after`` (N, 43): the same once the scene is still (after the settling time);
- ``visible`` (N, T) bool: at every control step, from an image at the visibility
  resolution (``CameraConfig.visibility_stride``).

It is a separate pass rather than part of the physics scan, so that the two engines give the
same dataset through the same code (the CPU engine's poses are rendered on JAX's CPU), and
so that its cost is a number of its own (devjax bench perception). One world's
object is its image's largest component (``image_features`` slot 0).

Batching: ``observe`` cuts N worlds into chunks of ``batch`` (padded as the MJX engine pads,
one compiled function per object group and chunk size); inside a chunk the frames are
rendered ``frames_per_step`` at a time (``lax.map`` with a batch size), which bounds the
memory of the ray casts (every ray is tested against every geom) whatever the chunk.

Depth noise: each world's key is ``fold_in(key, row)`` of its row in the whole run (or,
given a batch of keys, its own: observe_cpu.py ``row_keys``), so the result does not depend
on the chunking. Diverged worlds come back not visible with NaN
features.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.sharding import PartitionSpec

from devjax.engine.batch import Batch
from devjax.perception.camera import CameraConfig, Frame, RangeCamera
from devjax.perception.features import N_FEATURES, PerceptionConfig, image_features, visibility
from devjax.world.mjx_models import ModelTable, gather_model, padded_size
from devjax.world.scene import Scene, WorldConfig, WorldIndex, build_model
from kernels import sharding


# Jitted: one program a shape instead of one for each array operation (the run's profile,
# docs/run-time.md); the same bits as eager.
@jax.jit
def _keys_of(key, rows):
    """(B,) keys ``fold_in(key, row)`` of the rows (B,)."""
    return jax.vmap(lambda i: jax.random.fold_in(key, i))(rows)


def row_keys(key, rows):
    """(B,) the depth-noise keys of the rows (B,): ``fold_in(key, row)`` of one key, or
    ``key[rows]`` of a batch of keys, one a world (a caller that batches several runs'
    worlds in one call keeps each world's noise its own run's: stages/stage2/active.py)."""
    typed = jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key)
    if key.ndim == (1 if typed else 2):
        return key[jnp.asarray(rows)]
    return _keys_of(key, jnp.asarray(rows))


class Observation(NamedTuple):
    """What the camera saw of N swipes (numpy arrays).

    Fields:
      visible: (N, T) bool the object is visible after each control interval (None when the
        observer was asked for the features alone).
      feat_before: (N, 43) float32 features at the start pose.
      feat_after: (N, 43) float32 features after the settling time.
    """

    visible: np.ndarray
    feat_before: np.ndarray
    feat_after: np.ndarray

    @classmethod
    def blank(cls, n: int, T: int) -> Observation:
        """N swipes of T steps to fill in: nothing visible, zero features."""
        return cls(
            visible=np.zeros((n, T), bool),
            feat_before=np.zeros((n, N_FEATURES), np.float32),
            feat_after=np.zeros((n, N_FEATURES), np.float32),
        )

    def finished(self, diverged: np.ndarray, visibility: bool) -> Observation:
        """Diverged worlds (N,) made not visible with NaN features (in place), and
        ``visible`` None unless the visibility frames were rendered."""
        self.visible[diverged] = False
        self.feat_before[diverged] = np.nan
        self.feat_after[diverged] = np.nan
        return self if visibility else self._replace(visible=None)


@dataclasses.dataclass(frozen=True)
class _ObserveStatic:
    """What the traced pass treats as constant (a jit static argument)."""

    camera: CameraConfig
    perception: PerceptionConfig
    world: WorldConfig
    mount_qpos: tuple[int, ...]
    flex_qpos: tuple[int, ...]
    object_qpos: int
    full_frames_per_step: int
    visibility_frames_per_step: int
    visibility: bool = True  # render the T visibility frames (Stage II needs only f before/after)


def _poses(st: _ObserveStatic, qpos0: Array, hand: Array, flex: Array, obj: Array) -> Array:
    """(..., nq) whole poses from the recorded parts: hand (..., 3), flex (..., F),
    obj (..., 7); every other coordinate as in ``qpos0`` (broadcastable to (..., nq))."""
    q = jnp.broadcast_to(qpos0, hand.shape[:-1] + qpos0.shape[-1:])
    q = q.at[..., jnp.array(st.mount_qpos)].set(hand)
    q = q.at[..., jnp.array(st.flex_qpos)].set(flex)
    return q.at[..., st.object_qpos : st.object_qpos + 7].set(obj)


@partial(jax.jit, static_argnames=("st", "cam", "treedef", "varying", "mesh"))
def _observe_chunk(
    st: _ObserveStatic,
    cam: RangeCamera,
    treedef,
    varying,
    shared,
    stacked,
    data,
    member: Array,
    qpos_start: Array,
    hand: Array,
    flex: Array,
    obj: Array,
    qpos_final: Array,
    key_data: Array,
    mesh=None,
):
    """B worlds of one object group.

    Args:
      shared, stacked, data: the group's model leaves and mjx.Data (mjx_models.ModelGroup).
      member: (B,) int32 each world's row in ``stacked``.
      qpos_start, qpos_final: (B, nq); hand (B, T, 3), flex (B, T, F), obj (B, T, 7).
      key_data: (B, 2) uint32, the worlds' PRNG keys (``jax.random.key_data``).
      mesh: None, or a mesh of G devices (B a multiple of G): each device renders its
        B / G worlds on its own (``shard_map``).

    Returns:
      visible (B, T) bool (all False when ``st.visibility`` is off), feat_before (B, 43),
      feat_after (B, 43).
    """
    args = (shared, stacked, data, member, qpos_start, hand, flex, obj, qpos_final, key_data)

    def worlds(shared, stacked, data, *batched):
        return _observe_worlds(st, cam, treedef, varying, shared, stacked, data, *batched)

    if mesh is None:
        return worlds(*args)
    # Frames never need another device's: no collective (check_vma off as in the engine:
    # MJX's kinematics mixes per-world and constant values).
    row, whole = PartitionSpec(sharding.AXIS), PartitionSpec()
    return jax.shard_map(worlds, mesh=mesh, in_specs=(whole,) * 3 + (row,) * 7,
                         out_specs=row, check_vma=False)(*args)  # fmt: skip


def _observe_worlds(st, cam, treedef, varying, shared, stacked, data, member, qpos_start,
                    hand, flex, obj, qpos_final, key_data):  # fmt: skip
    """``_observe_chunk`` on the worlds one device holds."""
    from devjax._mjx import mjx

    B, T = hand.shape[:2]
    keys = jax.random.wrap_key_data(key_data)
    traj = _poses(st, qpos_start[:, None, :], hand, flex, obj)

    def frame_of(row, q):  # -> (mjx.Model, Frame)
        m = gather_model(treedef, varying, shared, stacked, row)
        d = mjx.kinematics(m, data.replace(qpos=jnp.nan_to_num(q).astype(data.qpos.dtype)))
        return m, Frame(d.geom_xpos, d.geom_xmat)

    full_dirs = jnp.asarray(cam.directions())
    vis_dirs = jnp.asarray(cam.directions(st.camera.visibility_stride))
    eye = jnp.asarray(cam.origin)
    noisy = st.camera.depth_noise > 0

    def full(args):
        row, q, key = args
        m, frame = frame_of(row, q)
        depth, _ = cam.render(m, frame, key if noisy else None)
        return image_features(depth, full_dirs, eye, st.perception, st.world)[0][0]

    def seen(args):
        row, q, key = args
        m, frame = frame_of(row, q)
        depth, _ = cam.render(m, frame, key if noisy else None, st.camera.visibility_stride)
        return visibility(depth, vis_dirs, eye, st.perception, st.world)

    # Keys: 0 before, 1 after, 2 + t the frame after interval t.
    frame_keys = jax.vmap(lambda k: jax.random.split(k, T + 2))(keys)
    rows2 = jnp.repeat(member, 2)
    q2 = jnp.stack([qpos_start, qpos_final], axis=1).reshape(2 * B, -1)
    feats = jax.lax.map(
        full, (rows2, q2, frame_keys[:, :2].reshape(2 * B)), batch_size=st.full_frames_per_step
    ).reshape(B, 2, N_FEATURES)
    if not st.visibility:
        return jnp.zeros((B, T), bool), feats[:, 0], feats[:, 1]
    visible = jax.lax.map(
        seen,
        (jnp.repeat(member, T), traj.reshape(B * T, -1), frame_keys[:, 2:].reshape(B * T)),
        batch_size=st.visibility_frames_per_step,
    ).reshape(B, T)
    return visible, feats[:, 0], feats[:, 1]


class Observer:
    """Renders and perceives batches of recorded swipes.

    Args:
      world: the world the swipes ran in.
      objects: the object table the rollouts' ``object_index`` refers to.
      camera, perception: the camera and the image pipeline.
      batch: worlds per jitted call and device (None: 1024 on an accelerator, 16 on the
        CPU).
      full_frames_per_step, visibility_frames_per_step: frames rendered at once inside a
        call (None: 64 and 2048 on an accelerator, 4 and 64 on the CPU); the memory of a
        call grows with these (every ray is tested against every geom: some GB at these
        sizes on a GPU), not with ``batch``.
      visibility: render the T visibility frames of every swipe; False gives the features
        before and after alone (``visible`` None), at 2 frames a swipe instead of T + 2.
      devices: how many of JAX's devices a chunk's worlds are split over (1 by default,
        None: all; kernels/sharding.py).
    """

    def __init__(
        self,
        world: WorldConfig,
        objects: Sequence[Scene],
        camera: CameraConfig | None = None,
        perception: PerceptionConfig | None = None,
        *,
        batch: int | None = None,
        full_frames_per_step: int | None = None,
        visibility_frames_per_step: int | None = None,
        visibility: bool = True,
        devices: int | None = 1,
    ):
        if not objects:
            raise ValueError("the observer needs at least one object")
        on_cpu = jax.default_backend() == "cpu"
        self.world = world
        self.objects = tuple(objects)
        per_device = int(batch or (16 if on_cpu else 1024))
        if per_device < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        self.models = [build_model(world, o) for o in self.objects]
        self.index = WorldIndex.of(self.models[0], world)
        self.camera = RangeCamera(camera or CameraConfig(), world, self.models[0])
        self._table = ModelTable(self.models)
        mesh = sharding.mesh(devices)
        self.mesh = mesh if sharding.split(mesh) else None
        self.batch = per_device * mesh.size
        if self.mesh is not None:  # the models on every device once
            self._table.replicate(self.mesh)
        idx = self.index
        self._static = _ObserveStatic(
            camera=self.camera.cfg,
            perception=perception or PerceptionConfig(),
            world=world,
            mount_qpos=tuple(int(i) for i in idx.mount_qpos),
            flex_qpos=tuple(int(i) for i in idx.flex_qpos),
            object_qpos=idx.object_qpos,
            full_frames_per_step=int(full_frames_per_step or (4 if on_cpu else 64)),
            visibility_frames_per_step=int(visibility_frames_per_step or (64 if on_cpu else 2048)),
            visibility=bool(visibility),
        )

    def observe(self, batch: Batch, key: Array) -> Observation:
        """What the camera saw of the N swipes of ``batch``.

        Args:
          batch: swipes an engine ran on the same world and object table.
          key: PRNG key for depth noise.
        """
        batch.swipes.check_objects(len(self.objects))
        if self._static.visibility and self.index.n_objects > 1:
            raise ValueError(
                "visibility frames need every object's trajectory, which a batch records for "
                "the acted-on object only: observe scenes of several objects with "
                "visibility=False"
            )
        object_index, rollouts = batch.swipes.object_index, batch.rollouts
        n = len(batch)
        keys = np.asarray(jax.random.key_data(row_keys(key, np.arange(n))))
        T = rollouts.hand_traj.shape[1]
        out = Observation.blank(n, T)
        for start in range(0, n, self.batch):
            rows = np.arange(start, min(n, start + self.batch))
            self._chunk(object_index, batch.qpos_start, rollouts, keys, rows, out)
        return out.finished(rollouts.diverged, self._static.visibility)

    def _chunk(self, object_index, qpos_start, rollouts, keys, rows, out) -> None:
        groups = self._table.group_of[object_index[rows]]
        for g in np.unique(groups):
            mine = rows[groups == g]
            size = sharding.padded(padded_size(len(mine), self.batch), self.mesh)
            pad = np.concatenate([mine, np.full(size - len(mine), mine[0])])
            group = self._table.groups[g]

            def f32(a, pad=pad):
                return np.asarray(np.nan_to_num(a[pad]), np.float32)

            batched = (
                np.asarray(self._table.row_of[object_index[pad]], np.int32),
                f32(qpos_start),
                f32(rollouts.hand_traj),
                f32(rollouts.flex_traj),
                f32(rollouts.obj_traj),
                f32(rollouts.qpos_final),
                keys[pad],
            )
            batched = (tuple(jnp.asarray(a) for a in batched) if self.mesh is None
                       else sharding.rows_tree(batched, self.mesh))  # fmt: skip
            vis, before, after = _observe_chunk(
                self._static, self.camera, group.treedef, group.varying, group.shared,
                group.stacked, group.data, *batched, mesh=self.mesh,
            )  # fmt: skip
            k = len(mine)
            out.visible[mine] = sharding.gathered(vis)[:k]
            out.feat_before[mine] = sharding.gathered(before)[:k]
            out.feat_after[mine] = sharding.gathered(after)[:k]
