"""The perception pass on the CPU: observe.py's ``Observation`` of a batch of swipes, from
MuJoCo C ray casts (camera_mujoco.py) and the host execution of the image pipeline
(features_host.py), in chunks of worlds on worker processes.

It gives what ``Observer`` gives (the same frames, the same definition of the features and
of visibility, the same depth noise: each world's draws come from ``fold_in(key, row)``
split into the same per-frame keys) at a fraction of its cost on a CPU, where the JAX pass
is ray cast and filtered in XLA (benchmarks/RESULTS.md, "Perception"). The MJX engine keeps
``Observer``, on its device.

Visibility frames render only the pixels of the objects. The outcome of a visibility frame
depends on its ROI pixels only (points between ``roi_margin`` and ``roi_height`` above the
table top, within its edges, not the robot), and without depth noise those are pixels whose
first hit is a geom that can reach into the ROI: not the robot, and, if static, with its
top above the ROI's floor (``geoms_in_reach``; in today's world: the objects). Every other
pixel is left out of the frame (camera_mujoco.py's ``only``). With depth noise a table
pixel can be lifted into the ROI, and every pixel is rendered.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from functools import partial

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from devjax.engine.batch import Batch
from devjax.perception import features_host
from devjax.perception.camera import CameraConfig, RangeCamera, robot_geoms
from devjax.perception.camera_mujoco import MujocoRangeCamera
from devjax.perception.features import N_FEATURES, PerceptionConfig
from devjax.perception.observe import Observation, row_keys
from devjax.world.scene import Scene, WorldConfig, WorldIndex, build_model


def geoms_in_reach(model: mujoco.MjModel, world: WorldConfig, cfg: PerceptionConfig) -> np.ndarray:
    """(G,) bool the geoms whose surface may be a region-of-interest pixel: not the robot's,
    and either moving or static with its top above ``table_top + roi_margin`` (a horizontal
    plane's top is its height; a tilted plane reaches everywhere)."""
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    static = model.body_weldid[model.geom_bodyid] == 0
    top = np.full(model.ngeom, np.inf)
    for g in np.flatnonzero(static):
        R = data.geom_xmat[g].reshape(3, 3)
        z = data.geom_xpos[g, 2]
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
            top[g] = z if abs(R[2, 2]) > 1 - 1e-9 else np.inf
        else:
            centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
            top[g] = z + R[2] @ centre + np.abs(R[2]) @ half
    floor = world.table_top + cfg.roi_margin
    return ~robot_geoms(model) & (~static | (top > floor))


# The draws (and the keys they come from, observe.py) are jitted: one program a shape instead of a
# program for each of their array operations (the run's profile, docs/run-time.md); the
# same bits as eager (checked when they were jitted: keys, images and frames alike).
@partial(jax.jit, static_argnames=("frames", "rays_full", "rays_vis"))
def _noise_draws(keys, frames: int, rays_full: int, rays_vis: int):
    """observe.py's per-frame depth-noise draws of B worlds: keys (B,) -> full (B, 2, R),
    visibility (B, T, R') float32 (T = ``frames``)."""

    def one(key):
        k = jax.random.split(key, frames + 2)
        full = jax.vmap(lambda kk: jax.random.normal(kk, (rays_full,), jnp.float32))(k[:2])
        vis = jax.vmap(lambda kk: jax.random.normal(kk, (rays_vis,), jnp.float32))(k[2:])
        return full, vis

    return jax.vmap(one)(keys)


@partial(jax.jit, static_argnames=("rays",))
def _pose_noise(keys, rays: int):
    """(B, R) float32 standard normal depth-noise draws, one image per key."""
    return jax.vmap(lambda k: jax.random.normal(k, (rays,), jnp.float32))(keys)


class _Perceiver:
    """One process's renderer and image pipeline over worlds of the object table (its own
    scratch MjData: one caller at a time)."""

    def __init__(self, world, objects, camera, perception, visibility):
        self.world, self.perception, self.visibility = world, perception, visibility
        self.models = [build_model(world, o) for o in objects]
        self.datas = [mujoco.MjData(m) for m in self.models]
        self.index = WorldIndex.of(self.models[0], world)
        jax_camera = RangeCamera(camera, world, self.models[0])
        self.camera = MujocoRangeCamera(jax_camera, self.models[0])
        self.cfg = jax_camera.cfg
        self.in_reach = [geoms_in_reach(m, world, perception) for m in self.models]
        self.eye = np.asarray(jax_camera.origin, np.float32)
        self.dirs_full = jax_camera.directions()
        self.dirs_vis = jax_camera.directions(self.cfg.visibility_stride)

    def _poses(self, qpos_start, hand, flex, obj) -> np.ndarray:
        """(T, nq) whole poses of one world from its recorded parts (observe.py's)."""
        idx = self.index
        q = np.repeat(qpos_start[None], len(hand), axis=0)
        q[:, idx.mount_qpos] = hand
        q[:, idx.flex_qpos] = flex
        q[:, idx.object_qpos : idx.object_qpos + 7] = obj
        return q

    def worlds(self, object_index, q_start, q_final, hand, flex, obj, noise_full, noise_vis):
        """k worlds: features before and after (k, 2, 43), visibility (k, T) (None when
        not asked for). Arguments as ``CpuObserver.observe`` slices them: object_index (k,),
        q_start, q_final (k, nq), hand (k, T, 3), flex (k, T, F), obj (k, T, 7); the noise
        draws (k, 2, R) and (k, T, R') or None."""
        pc, world, stride = self.perception, self.world, self.cfg.visibility_stride
        k, T = hand.shape[:2]
        feats = np.zeros((k, 2, N_FEATURES), np.float32)
        vis = np.zeros((k, T), bool) if self.visibility else None
        for i, oi in enumerate(object_index):
            model, data = self.models[oi], self.datas[oi]
            nf = None if noise_full is None else noise_full[i]
            depth, _ = self.camera.render(model, data, np.stack([q_start[i], q_final[i]]), 1, nf)
            for j in range(2):
                feats[i, j] = features_host.image_features(depth[j], self.dirs_full, self.eye, pc,
                                                           world)[0]  # fmt: skip
            if vis is None:
                continue
            only = None if self.cfg.depth_noise > 0 else self.in_reach[oi]
            nv = None if noise_vis is None else noise_vis[i]
            frames = self._poses(q_start[i], hand[i], flex[i], obj[i])
            depth, _ = self.camera.render(model, data, frames, stride, nv, only)
            vis[i] = features_host.visibility(depth, self.dirs_vis, self.eye, pc, world)
        return feats, vis

    def images(self, object_index, qpos, noise):
        """(M, K, 43) features of the K = ``max_objects`` largest objects (largest first)
        of M whole poses: object_index (M,), qpos (M, nq), noise (M, R) or None."""
        out = np.zeros((len(qpos), self.perception.max_objects, N_FEATURES), np.float32)
        for i, oi in enumerate(object_index):
            nf = None if noise is None else noise[i : i + 1]
            depth, _ = self.camera.render(self.models[oi], self.datas[oi], qpos[i : i + 1], 1, nf)
            out[i] = features_host.image_features(depth[0], self.dirs_full, self.eye,
                                                  self.perception, self.world)  # fmt: skip
        return out


# Worker processes are shared by every CpuObserver of this process and started once: a
# worker starts in seconds (it imports JAX, MuJoCo and SciPy), longer than the paper's
# Stage I takes to perceive. Each keeps the perceivers of the last configurations it served.
_POOL: ProcessPoolExecutor | None = None
_POOL_SIZE = 0
_POOL_LOCK = threading.Lock()
_PERCEIVERS: dict[tuple, _Perceiver] = {}  # in a worker: by configuration
_KEEP = 4  # configurations a worker keeps


def _exit_with_parent() -> None:
    """A worker's initializer: end when the process that started it is gone. A run killed
    outright (SIGKILL, the OOM killer) cannot shut its pool down, and its workers, waiting
    on a queue nobody writes, would live on, holding its output pipes open
    (tests/test_integrity.py's kill tests found them)."""
    parent = os.getppid()

    def watch():
        while os.getppid() == parent:
            time.sleep(1.0)
        os._exit(0)

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()


def _worker_pool(workers: int) -> ProcessPoolExecutor:
    """The shared pool, (re)started with ``workers`` processes."""
    global _POOL, _POOL_SIZE
    with _POOL_LOCK:
        if _POOL is None or _POOL_SIZE != workers:
            if _POOL is not None:
                _POOL.shutdown()
            # spawn: JAX's threads and fork do not mix
            _POOL = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                        initializer=_exit_with_parent)  # fmt: skip
            _POOL_SIZE = workers
        return _POOL


def stop_workers() -> None:
    """Stop the CPU perception's worker processes (the next pass starts new ones)."""
    global _POOL
    with _POOL_LOCK:
        if _POOL is not None:
            _POOL.shutdown()
            _POOL = None


def _work(config: tuple, method: str, *args):
    """A worker's chunk of worlds (``_Perceiver.worlds`` or ``.images``) under ``config``."""
    if config not in _PERCEIVERS:
        while len(_PERCEIVERS) >= _KEEP:
            _PERCEIVERS.pop(next(iter(_PERCEIVERS)))
        _PERCEIVERS[config] = _Perceiver(*config)
    return getattr(_PERCEIVERS[config], method)(*args)


class CpuObserver:
    """Renders and perceives batches of recorded swipes on the CPU (``Observer``'s interface).

    Worlds go in chunks to worker processes, each with its own models and camera: MuJoCo
    C's ray casts would run in threads (it releases the GIL), but the image pipeline is
    many small NumPy operations, which hold it. The workers are started at the first pass
    that needs them and shared by every observer of the process (``stop_workers`` stops
    them); a pass of fewer than two chunks runs in this process.

    Args:
      world, objects, camera, perception, visibility: as ``Observer``.
      workers: processes (None: one per core; 1: always in this process).
      chunk: worlds a worker takes at a time (their noise draws, 1.5 MB a world at the
        default camera, travel with them).
    """

    def __init__(
        self,
        world: WorldConfig,
        objects: Sequence[Scene],
        camera: CameraConfig | None = None,
        perception: PerceptionConfig | None = None,
        *,
        workers: int | None = None,
        visibility: bool = True,
        chunk: int = 8,
    ):
        if not objects:
            raise ValueError("the observer needs at least one object")
        self.workers = int(workers or os.cpu_count() or 1)
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        if chunk < 1:
            raise ValueError(f"chunk must be >= 1, got {chunk}")
        self.objects = tuple(objects)
        self.visibility = bool(visibility)
        self.chunk = int(chunk)
        self._args = (world, self.objects, camera or CameraConfig(),
                      perception or PerceptionConfig(), self.visibility)  # fmt: skip
        self._here = _Perceiver(*self._args)  # also checks the camera sees the table
        self.cfg = self._here.cfg
        self.index = self._here.index

    def _submit(self, pool: ProcessPoolExecutor | None, method: str, *args) -> Future:
        if pool is None:
            done = Future()
            done.set_result(getattr(self._here, method)(*args))
            return done
        return pool.submit(_work, self._args, method, *args)

    def observe(self, batch: Batch, key: jax.Array) -> Observation:
        """What the camera saw of the N swipes of ``batch`` (as ``Observer.observe``)."""
        batch.swipes.check_objects(len(self.objects))
        if self.visibility and self.index.n_objects > 1:
            raise ValueError(
                "visibility frames need every object's trajectory, which a batch records for "
                "the acted-on object only: observe scenes of several objects with "
                "visibility=False, or their poses with perceive_poses"
            )
        object_index, rollouts = batch.swipes.object_index, batch.rollouts
        n, T = len(batch), rollouts.hand_traj.shape[1]
        out = Observation.blank(n, T)

        # observe.py renders float32 poses with NaN as 0 (a diverged world's are NaN).
        def f32(a):
            return np.nan_to_num(np.asarray(a, np.float32)).astype(np.float64)

        q_start, q_final = f32(batch.qpos_start), f32(rollouts.qpos_final)
        hand, flex, obj = f32(rollouts.hand_traj), f32(rollouts.flex_traj), f32(rollouts.obj_traj)
        noisy = self.cfg.depth_noise > 0
        r_full = len(self._here.dirs_full.reshape(-1, 3))
        r_vis = len(self._here.dirs_vis.reshape(-1, 3))
        pool = _worker_pool(self.workers) if self.workers > 1 and n >= 2 * self.chunk else None
        jobs = []
        for start in range(0, n, self.chunk):
            rows = np.arange(start, min(n, start + self.chunk))
            nf = nv = None
            if noisy:
                keys = row_keys(key, rows)
                nf, nv = (np.asarray(a) for a in _noise_draws(keys, T, r_full, r_vis))
            args = (object_index[rows], q_start[rows], q_final[rows], hand[rows], flex[rows],
                    obj[rows], nf, nv)  # fmt: skip
            jobs.append((rows, self._submit(pool, "worlds", *args)))
        for rows, job in jobs:
            feats, vis = job.result()
            out.feat_before[rows], out.feat_after[rows] = feats[:, 0], feats[:, 1]
            if vis is not None:
                out.visible[rows] = vis
        return out.finished(rollouts.diverged, self.visibility)

    def perceive_poses(self, object_index: np.ndarray, qpos: np.ndarray, key: jax.Array):
        """(M, K, 43) float32 the K = ``perception.max_objects`` largest objects the camera
        sees (largest first; empty slots zero) in M whole poses of worlds of the object
        table: object_index (M,), qpos (M, nq). The depth noise of pose m is drawn from
        ``fold_in(key, m)``. A scene's objects come back in image order, not identity:
        ``tracking.track_frames`` keeps identities over a sequence of images."""
        object_index = np.asarray(object_index, np.int64)
        qpos = np.nan_to_num(np.asarray(qpos, np.float32)).astype(np.float64)
        if qpos.ndim != 2 or len(qpos) != len(object_index):
            raise ValueError(f"qpos must be (M, nq) with M = {len(object_index)}, got {qpos.shape}")
        if len(object_index) and (
            object_index.min() < 0 or object_index.max() >= len(self.objects)
        ):
            raise ValueError("object_index out of range of the object table")
        m = len(qpos)
        r_full = len(self._here.dirs_full.reshape(-1, 3))
        pool = _worker_pool(self.workers) if self.workers > 1 and m >= 2 * self.chunk else None
        jobs = []
        for start in range(0, m, self.chunk):
            rows = np.arange(start, min(m, start + self.chunk))
            noise = None
            if self.cfg.depth_noise > 0:
                keys = row_keys(key, rows)
                noise = np.asarray(_pose_noise(keys, r_full))
            jobs.append((rows, self._submit(pool, "images", object_index[rows], qpos[rows], noise)))
        out = np.zeros((m, self._here.perception.max_objects, N_FEATURES), np.float32)
        for rows, job in jobs:
            out[rows] = job.result()
        return out
