"""The batched MJX engine: thousands of swipes at once, one jitted call per chunk of worlds.

It runs either of MJX's implementations of the physics (``impl``): ``jax`` (backend
``mjx``) or MuJoCo Warp (``warp``, backend ``mjx-warp``; engine/warp.py says what differs).
Everything here but the Data's buffers and the overflow check is the same for both.

One world's swipe is a pure function (``_swipe``): a ``lax.scan`` over the T control steps,
each running the shared controller (controller.py) and then ``substeps`` physics steps of
``mjx.step`` (another scan) under a zero-order hold, exactly as the CPU engine does with
MuJoCo C. ``jax.vmap`` maps it over the worlds of a chunk; that is the only batching in
this file (chunks come from chunks.Engine.run).

Objects of many kinds in one run: the object table's models are grouped by structure
(world/mjx_models.py), one compiled rollout per group (all boxes share one, all spheres
another, ...). A run with mixed objects makes one call per group present, its worlds
padded to the chunk size.

Shapes are fixed per chunk: a chunk of fewer than ``batch`` worlds is padded (with copies
of its first world) to the next power of two, at least 8. The engine compiles ahead of
time, once per (object group, padded size, settling time), and keeps the executables: a
second call with a new batch of the same size never recompiles (``compile_count`` says how
many it has built), and ``compile`` does it explicitly so that compile time is measured on
its own.

Divergence is handled as on the CPU engine: after every control interval a world whose
state is non-finite or whose speed exceeds 1e3 is flagged ``diverged`` and held at rest
in its last finite pose from then on (its physics can no longer produce NaNs that would
keep the batch's solver iterating); its trajectories and final pose come back NaN.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Sequence
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.sharding import PartitionSpec

from devjax.engine.batch import Rollouts, Swipes
from devjax.engine.chunks import MAX_SPEED, Engine, object_table
from devjax.engine.controller import (
    ControllerConfig,
    controller_config,
    controller_step,
    initial_state,
)
from devjax.engine.touch import proximity_touch, scene_shapes, zone_shapes
from devjax.engine.warp import (
    MAX_CAPACITY,
    Capacity,
    capacity_bits,
    overflow_names,
    require_warp,
)
from devjax.world.mjx_models import ModelTable, gather_model, padded_size
from devjax.world.scene import Scene, WorldConfig, WorldIndex, build_model, scene_objects
from devjax.world.swipe import SwipeParams, take_params
from kernels import sharding

# On JAX's CPU backend larger chunks hung after compilation (docs/measured-choices.md,
# "Engines"), so chunks there are at most this size: MJX on a CPU is for tests and parity.
CPU_MAX_BATCH = 32

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class _RolloutStatic:
    """Everything the traced rollout treats as a constant (hashable: a jit static arg)."""

    ccfg: ControllerConfig
    substeps: int
    settle_steps: int
    touch: str  # "proximity" or "force" (world.touch)
    threshold: float  # N, force touch
    touch_distance: float  # m, proximity touch
    mount_qpos: tuple[int, ...]
    objects_qpos: tuple[int, ...]  # (K,)
    mount_ctrl: tuple[int, ...]
    flex_ctrl: tuple[int, ...]
    flex_qpos: tuple[int, ...]
    flex_open: tuple[float, ...]
    flex_closed: tuple[float, ...]
    palm_sensor: tuple[int, ...]  # (K,)
    finger_sensors: tuple[tuple[int, ...], ...]  # (K, F)
    zone_pos_sensors: tuple[tuple[int, ...], ...]  # (K, 1 + F)
    zone_quat_sensors: tuple[tuple[int, ...], ...]
    # The object group's one shape kind (kernels.distance): the distance traces one formula.
    object_kind: int | None = None
    impl: str = "jax"  # MJX's implementation: "jax" or "warp"
    capacity_bits: int = 0  # warp: the overflow bits that mean a buffer ran out


def _buffer_use(st: _RolloutStatic, d) -> Array:
    """(2,) int32 what MJWarp's buffers hold after a step: the contacts in the call's pool
    (every world's, ``nacon``) and this world's constraint rows (``nefc``); zeros for MJX's
    JAX implementation, which has no such buffers."""
    if st.impl != "warp":
        return jnp.zeros(2, jnp.int32)
    return jnp.stack([d._impl.nacon.reshape(()), d._impl.nefc.reshape(())]).astype(jnp.int32)


def _step_interval(st: _RolloutStatic, m, d, diverged: Array, use: Array):
    """``substeps`` physics steps under the current ctrl; with force touch, the largest palm
    and finger forces sensed over them (-inf otherwise); the divergence check and, for a
    diverged world, the restart at rest; the most MJWarp's buffers held (``_buffer_use``).

    Shapes (one world): diverged (), forces () each, use (2,) int32.
    """
    from devjax._mjx import mjx

    def substep(carry, _):
        d, palm, finger, use = carry
        d = mjx.step(m, d)
        if st.touch == "force":  # against any object
            palm = jnp.maximum(palm, d.sensordata[jnp.array(st.palm_sensor)].max())
            finger = jnp.maximum(finger, d.sensordata[jnp.array(st.finger_sensors)].max())
        return (d, palm, finger, jnp.maximum(use, _buffer_use(st, d))), None

    start = d
    with jax.named_scope("physics"):
        inf = jnp.float32(-jnp.inf)
        (d, palm, finger, use), _ = jax.lax.scan(
            substep, (d, inf, inf, use), None, length=st.substeps
        )
    bad = ~(jnp.isfinite(d.qpos).all() & jnp.isfinite(d.qvel).all())
    bad |= jnp.abs(d.qvel).max() > MAX_SPEED
    diverged = diverged | bad
    # A diverged world restarts at rest from its last finite pose at the start of the
    # interval, every interval from now on: it stays finite and still.
    rest_q = jnp.nan_to_num(start.qpos, nan=0.0, posinf=0.0, neginf=0.0)
    d = d.replace(
        qpos=jnp.where(diverged, rest_q, d.qpos),
        qvel=jnp.where(diverged, 0.0, d.qvel),
        qacc_warmstart=jnp.where(diverged, 0.0, d.qacc_warmstart),
    )
    return d, palm, finger, diverged, use


def _touching(st: _RolloutStatic, zones, shape, d) -> Array:
    """(K,) bool each object touches the hand in the state ``d`` (its last physics step)."""
    if st.touch == "force":
        sd = d.sensordata
        palm = sd[jnp.array(st.palm_sensor)]
        return jnp.maximum(palm, sd[jnp.array(st.finger_sensors)].max(axis=1)) > st.threshold
    return proximity_touch(
        zones, shape.shape, shape.rot, d.sensordata, jnp.array(st.zone_pos_sensors),
        jnp.array(st.zone_quat_sensors), st.touch_distance, st.object_kind,
    )[2]  # fmt: skip


def _swipe(
    st: _RolloutStatic, m, d0, zones, shape, qpos: Array, params: SwipeParams, origin,
    actor, hand_closed,
):  # fmt: skip
    """One world's swipe and settling time.

    Args:
      m: this world's mjx.Model.
      d0: an mjx.Data of the model's structure (its state is replaced).
      zones: the hand's tactile zones (touch.ZoneShapes); shape: this world's K objects
        (touch.ObjectShapes, unbatched; proximity touch reads them).
      qpos: (nq,) start pose; params: one swipe; origin: (3,) the acted-on object's centre;
      actor: () int32 which object it is; hand_closed: () bool the hand starts closed.

    Returns:
      tactile (T, 2) bool, obj_traj (T, 7), hand_traj (T, 3), flex_traj (T, F),
      obj_final (7,), qpos_final (nq,), close (), diverged (), hand_closed () bool,
      touching (K,) bool (Rollouts' order); then overflow () int32, the capacity bits of
      MJWarp's overflow mask set during the swipe, and use (2,) int32, the most its
      buffers held (``_buffer_use``; both 0 for ``jax``).
    """
    d = d0.replace(
        qpos=qpos.astype(d0.qpos.dtype),
        qvel=jnp.zeros_like(d0.qvel),
        qacc_warmstart=jnp.zeros_like(d0.qacc_warmstart),
        ctrl=jnp.zeros_like(d0.ctrl),
        time=jnp.zeros_like(d0.time),
    )
    if st.impl == "warp":  # MJWarp ORs into the mask and never clears it: start clean
        d = d.tree_replace({"_impl.overflow": jnp.zeros_like(d0._impl.overflow)})
    mount_q = jnp.array(st.mount_qpos)
    obj_at = jnp.array(st.objects_qpos)[actor]

    def obj_pose(q):
        return jax.lax.dynamic_slice(q, (obj_at,), (7,))

    flex_q = jnp.array(st.flex_qpos)
    flex_open = jnp.array(st.flex_open, jnp.float32)
    flex_span = jnp.array(st.flex_closed, jnp.float32) - flex_open

    def control(carry, _):
        d, cstate, palm, finger, diverged, use = carry
        with jax.named_scope("controller"):
            cmd, cstate = controller_step(st.ccfg, cstate, palm, finger, params, origin)
            ctrl = d.ctrl.at[jnp.array(st.mount_ctrl)].set(cmd.mount)
            ctrl = ctrl.at[jnp.array(st.flex_ctrl)].set(flex_open + cmd.flex * flex_span)
        d, f_palm, f_finger, diverged, use = _step_interval(
            st, m, d.replace(ctrl=ctrl), diverged, use
        )
        if st.touch == "force":
            palm = f_palm > st.threshold
            finger = f_finger > st.threshold
        else:  # the poses after the interval's last physics step, as on the CPU engine
            with jax.named_scope("touch"):
                palm, finger, _ = proximity_touch(
                    zones,
                    shape.shape,
                    shape.rot,
                    d.sensordata,
                    jnp.array(st.zone_pos_sensors),
                    jnp.array(st.zone_quat_sensors),
                    st.touch_distance,
                    st.object_kind,
                )
        out = (jnp.stack([palm, finger]), obj_pose(d.qpos), d.qpos[mount_q], d.qpos[flex_q])
        return (d, cstate, palm, finger, diverged, use), out

    no = jnp.zeros((), bool)
    carry = (d, initial_state(hand_closed), no, no, no, jnp.zeros(2, jnp.int32))
    carry, (tactile, obj_traj, hand_traj, flex_traj) = jax.lax.scan(
        control, carry, None, length=st.ccfg.n_control
    )
    d, cstate, _, _, diverged, use = carry

    def settle(carry, _):  # the hand holds its last command while the scene comes to rest
        d, diverged, use = carry
        d, _, _, diverged, use = _step_interval(st, m, d, diverged, use)
        return (d, diverged, use), None

    (d, diverged, use), _ = jax.lax.scan(settle, (d, diverged, use), None, length=st.settle_steps)
    if st.impl == "warp":
        overflow = (d._impl.overflow & st.capacity_bits).astype(jnp.int32).reshape(())
    else:
        overflow = jnp.zeros((), jnp.int32)
    return (
        tactile,
        obj_traj,
        hand_traj,
        flex_traj,
        obj_pose(d.qpos),
        d.qpos,
        cstate.close_frac,
        diverged,
        cstate.closed & ~cstate.opened,
        _touching(st, zones, shape, d) & ~diverged,
        overflow,
        use,
    )


@partial(jax.jit, static_argnames=("st", "treedef", "varying", "mesh"))
def _rollout_chunk(
    st, treedef, varying, shared, stacked, data, zones, shapes, member, qpos, params, origin,
    actor, hand_closed, mesh=None,
):  # fmt: skip
    """B worlds of one object group (B = the chunk's padded size).

    Args:
      shared, stacked: the group's model leaves (mjx_models.ModelGroup); data: its mjx.Data.
      zones: touch.ZoneShapes; shapes: touch.ObjectShapes stacked over the B worlds.
      member: (B,) int32 row of each world's object in ``stacked``.
      qpos: (B, nq); params: batched swipes (B); origin: (B, 3); actor: (B,) int32;
      hand_closed: (B,) bool.
      mesh: None, or a mesh of G devices (B a multiple of G): each device runs its B / G
        worlds on its own (``shard_map``), the model on every device.
    """

    def worlds(shared, stacked, data, zones, *batched):
        def world(i, shape, q, p, o, a, c):
            m = gather_model(treedef, varying, shared, stacked, i)
            return _swipe(st, m, data, zones, shape, q, p, o, a, c)

        return jax.vmap(world)(*batched)

    args = (shared, stacked, data, zones, member, shapes, qpos, params, origin, actor, hand_closed)
    if mesh is None:
        return worlds(*args)
    # Worlds never talk to each other: no collective, and the solver's while loops stop on
    # each device when its own worlds have converged (one sharded vmap would wait for all).
    # check_vma off: MJX's solver mixes per-world and constant values in lax.cond branches,
    # which the varying-axes check rejects although no value crosses devices.
    row, whole = PartitionSpec(sharding.AXIS), PartitionSpec()
    return jax.shard_map(worlds, mesh=mesh, in_specs=(whole,) * 4 + (row,) * 7,
                         out_specs=row, check_vma=False)(*args)  # fmt: skip


class MjxEngine(Engine):
    """Runs batches of swipes on MuJoCo MJX on JAX's devices, in MJX's JAX implementation
    (``impl="jax"``, backend ``mjx``) or MuJoCo Warp's (``impl="warp"``, backend
    ``mjx-warp``; needs NVIDIA Warp, the ``[warp]`` extra).

    Args:
      cfg: the world (the same physics options as the CPU engine gets).
      objects: the object table (objects, or scenes of K objects); ``run`` refers to it by
        index.
      batch: worlds per jitted call and device (at most ``CPU_MAX_BATCH`` on JAX's CPU
        backend); larger runs go in chunks of ``batch`` x devices worlds.
      devices: how many of JAX's devices a chunk's worlds are split over (1 by default,
        None: all; kernels/sharding.py). At one ``batch``, two or more devices give the
        same rollouts bit for bit whatever their count; one device (an unsplit program)
        the same up to float rounding, which contact can amplify (docs/scale.md).
      impl: ``jax`` or ``warp``.
      capacity: ``warp`` only, MJWarp's contact and constraint buffers per world (None:
        ``Capacity()``); doubled, and the chunk run again, when a chunk overflows them.
    """

    def __init__(self, cfg: WorldConfig, objects: Sequence[Scene], batch: int = 4096,
                 devices: int | None = 1, impl: str = "jax",
                 capacity: Capacity | None = None):  # fmt: skip
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        if impl not in ("jax", "warp"):
            raise ValueError(f"impl must be 'jax' or 'warp', got {impl!r}")
        if capacity is not None and impl != "warp":
            raise ValueError("capacity sizes MJWarp's buffers: it needs impl='warp'")
        if impl == "warp":
            require_warp()
        self.impl = impl
        self.name = "mjx" if impl == "jax" else "mjx-warp"
        self.capacity = (capacity or Capacity()) if impl == "warp" else None
        # warp: the most MJWarp's buffers held so far, per world: (contacts in the pool
        # over the worlds that share it, constraint rows of the fullest world).
        self.buffer_peak: tuple[float, int] = (0.0, 0)
        self.cfg = cfg
        self.objects = object_table(objects)
        mesh = sharding.mesh(devices)
        self.mesh = mesh if sharding.split(mesh) else None
        self.devices = mesh.size
        per_device = int(batch)
        if jax.default_backend() == "cpu":
            per_device = min(per_device, CPU_MAX_BATCH)
        self.batch = per_device * self.devices  # a chunk: the engine's unit of work
        self.models = [build_model(cfg, o) for o in self.objects]
        self.index = WorldIndex.of(self.models[0], cfg)
        try:
            self._table = ModelTable(self.models, impl=impl)
        except NotImplementedError as e:  # MJX (either implementation) names what it lacks
            raise NotImplementedError(f"backend {self.name!r} cannot run this world: {e}") from e
        idx = self.index
        self._static = _RolloutStatic(
            ccfg=controller_config(cfg),
            substeps=cfg.substeps,
            settle_steps=0,
            touch=cfg.touch,
            threshold=float(cfg.tactile_threshold),
            touch_distance=float(cfg.touch_distance),
            mount_qpos=tuple(int(i) for i in idx.mount_qpos),
            objects_qpos=tuple(int(i) for i in idx.objects_qpos),
            mount_ctrl=tuple(int(i) for i in idx.mount_ctrl),
            flex_ctrl=tuple(int(i) for i in idx.flex_ctrl),
            flex_qpos=tuple(int(i) for i in idx.flex_qpos),
            flex_open=tuple(float(x) for x in idx.flex_open),
            flex_closed=tuple(float(x) for x in idx.flex_closed),
            palm_sensor=tuple(int(i) for i in idx.palm_sensor),
            finger_sensors=tuple(tuple(int(i) for i in r) for r in idx.finger_sensors),
            zone_pos_sensors=tuple(tuple(int(i) for i in r) for r in idx.zone_pos_sensors),
            zone_quat_sensors=tuple(tuple(int(i) for i in r) for r in idx.zone_quat_sensors),
            impl=impl,
            capacity_bits=capacity_bits() if impl == "warp" else 0,
        )
        # Force touch never reads them, but one signature serves both sensings.
        self._zones = zone_shapes(self.models[0], idx, cfg.hand.palm_pad)
        self._object_shapes = scene_shapes([scene_objects(o) for o in self.objects])
        if self.mesh is not None:  # the model on every device once, not at every call
            self._zones = sharding.replicated_tree(self._zones, self.mesh)
            self._table.replicate(self.mesh)
        self._compiled: dict = {}

    @property
    def n_groups(self) -> int:
        """How many compiled rollouts the object table needs (one per model structure)."""
        return len(self._table)

    def compile(self, n: int, *, settle_steps: int = 25, object_index: int = 0) -> float:
        """Build (or find) the executable for chunks of ``n`` worlds of one object's group;
        returns the seconds it took (tracing, lowering and XLA compilation; ~0 if built)."""
        t0 = time.perf_counter()
        g = int(self._table.group_of[object_index])
        self._executable(self._static_for(g, settle_steps), g, self._size(n))
        return time.perf_counter() - t0

    def _size(self, n: int) -> int:
        """A chunk of ``n`` worlds' padded size: a multiple of the device count."""
        return sharding.padded(padded_size(n, self.batch), self.mesh)

    @property
    def compile_count(self) -> int:
        """How many rollout executables this engine has compiled so far."""
        return len(self._compiled)

    def _static_for(self, g: int, settle_steps: int) -> _RolloutStatic:
        """The rollout's constants for object group ``g``."""
        rows = np.flatnonzero(self._table.group_of == g)
        kind = self._object_shapes.take(rows).common_kind()
        return dataclasses.replace(self._static, settle_steps=int(settle_steps), object_kind=kind)

    def _data(self, g: int, size: int):
        """The mjx.Data a chunk of ``size`` worlds of group ``g`` starts from (for ``warp``,
        its buffers sized for one device's share at the current capacity)."""
        if self.impl == "jax":
            return self._table.data(g)
        cap = self.capacity
        return self._table.data(g, size // self.devices, cap.contacts, cap.constraints)

    def _executable(self, st: _RolloutStatic, g: int, size: int):
        key = (st, g, size, self.capacity)
        if key not in self._compiled:
            group = self._table.groups[g]
            rows = {} if self.mesh is None else {"sharding": sharding.row_spec(self.mesh)}

            def f32(shape, dtype):  # a batched argument: its rows split over the devices
                return jax.ShapeDtypeStruct(shape, dtype, **rows)

            params = SwipeParams(
                *(f32((size, 3), jnp.float32),) * 3,
                f32((size,), jnp.float32),
                f32((size,), jnp.float32),
            )
            shapes = jax.tree.map(lambda a: f32((size, *a.shape[1:]), a.dtype), self._object_shapes)
            self._compiled[key] = _rollout_chunk.lower(
                st,
                group.treedef,
                group.varying,
                group.shared,
                group.stacked,
                self._data(g, size),
                self._zones,
                shapes,
                f32((size,), jnp.int32),
                f32((size, self.models[0].nq), jnp.float32),
                params,
                f32((size, 3), jnp.float32),
                f32((size,), jnp.int32),
                f32((size,), jnp.bool_),
                mesh=self.mesh,
            ).compile()
        return self._compiled[key]

    def _run_chunk(self, swipes: Swipes, qpos: np.ndarray, settle_steps: int) -> Rollouts:
        """One chunk of at most ``batch`` worlds: one padded jitted call per object group."""
        st = self._static
        object_index, params, origin = swipes.object_index, swipes.params, swipes.origin
        n = len(object_index)
        T = st.ccfg.n_control
        out = Rollouts(
            tactile=np.zeros((n, T, 2), bool),
            obj_traj=np.zeros((n, T, 7), np.float32),
            hand_traj=np.zeros((n, T, 3), np.float32),
            flex_traj=np.zeros((n, T, len(st.flex_qpos)), np.float32),
            obj_final=np.zeros((n, 7), np.float32),
            qpos_final=np.zeros((n, self.models[0].nq), np.float32),
            close=np.zeros(n, np.float32),
            diverged=np.zeros(n, bool),
            hand_closed=np.zeros(n, bool),
            touching=np.zeros((n, self.index.n_objects), bool),
        )
        groups = self._table.group_of[object_index]
        for g in np.unique(groups):
            rows = np.flatnonzero(groups == g)
            size = self._size(len(rows))
            pad = np.concatenate([rows, np.full(size - len(rows), rows[0])])
            group = self._table.groups[g]
            p = take_params(params, pad)
            batched = (
                self._object_shapes.take(object_index[pad]),
                np.asarray(self._table.row_of[object_index[pad]], np.int32),
                np.asarray(qpos[pad], np.float32),
                SwipeParams(*(np.asarray(f, np.float32) for f in p)),
                np.asarray(origin[pad], np.float32),
                np.asarray(swipes.actor[pad], np.int32),
                np.asarray(swipes.hand_closed[pad], bool),
            )
            batched = (jax.tree.map(jnp.asarray, batched) if self.mesh is None
                       else sharding.rows_tree(batched, self.mesh))  # fmt: skip
            st_g = self._static_for(int(g), settle_steps)
            while True:
                res = self._executable(st_g, int(g), size)(
                    group.shared, group.stacked, self._data(int(g), size), self._zones, *batched
                )
                *res, overflow, use = res
                overflow = np.asarray(sharding.gathered(overflow))[: len(rows)]
                if not overflow.any():
                    break
                self._grow(overflow)
            if self.impl == "warp":  # the pool is one device's share of the chunk's worlds
                use = np.asarray(sharding.gathered(use)).max(axis=0)
                contacts, constraints = use[0] / (size // self.devices), int(use[1])
                self.buffer_peak = (max(self.buffer_peak[0], contacts),
                                    max(self.buffer_peak[1], constraints))  # fmt: skip
            for field, value in zip(dataclasses.fields(Rollouts), res, strict=True):
                getattr(out, field.name)[rows] = sharding.gathered(value)[: len(rows)]
        return out.quarantine()

    def _grow(self, overflow: np.ndarray) -> None:
        """After a chunk that ran out of MJWarp's buffers (``overflow`` (n,) int32 each
        world's capacity bits): double the capacity, or raise past ``MAX_CAPACITY``."""
        names = overflow_names(int(np.bitwise_or.reduce(overflow)))
        grown = self.capacity.doubled()
        if grown.contacts > MAX_CAPACITY.contacts or grown.constraints > MAX_CAPACITY.constraints:
            raise RuntimeError(
                f"MJWarp's buffers overflowed ({', '.join(names)}) in "
                f"{int((overflow != 0).sum())} worlds at {self.capacity}, the most this engine "
                "allows: the world makes more contacts than a swipe should"
            )
        log.warning("mjx-warp: %s in %d of %d worlds at %s; running the chunk again at %s",
                    ", ".join(names), int((overflow != 0).sum()), len(overflow), self.capacity,
                    grown)  # fmt: skip
        self.capacity = grown
