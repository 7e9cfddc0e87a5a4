"""The reference CPU engine: batches of swipes on MuJoCo C, on every core.

Each control interval is one call of ``mujoco.rollout`` over all worlds of a batch (its
thread pool steps ``substeps`` physics steps per world, in C, without the GIL); between
calls the shared controller (controller.py), vmapped and jitted, reads the tactile sensors
and sets the next commands. Worlds with different objects run in one batch: rollout takes
one MjModel per world.

A world whose state becomes non-finite, or that MuJoCo resets after a bad acceleration
(its clock jumps back), is flagged ``diverged``: it is restarted at rest so that it keeps
the batch's timing, its trajectories and final pose come back NaN, and it never stops the
batch.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from devjax.engine.batch import Rollouts, Swipes
from devjax.engine.chunks import MAX_SPEED, Engine, object_table
from devjax.engine.controller import controller_config, controller_step, initial_state
from devjax.engine.touch import ObjectShapes, proximity_touch, scene_shapes, zone_shapes
from devjax.world.scene import Scene, WorldConfig, WorldIndex, build_model, scene_objects
from devjax.world.swipe import SwipeParams

_STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


@jax.jit
def _initial_batch(hand_closed):
    return jax.vmap(initial_state)(hand_closed)


@jax.jit(static_argnums=0)
def _control_batch(ccfg, state, palm, finger, params, origin):
    return jax.vmap(controller_step, in_axes=(None, 0, 0, 0, 0, 0))(
        ccfg, state, palm, finger, params, origin
    )


@jax.jit(static_argnums=(5, 6))
def _proximity_batch(zones, objects: ObjectShapes, sensordata, pos_adr, quat_adr, distance, kind):
    """(palm, finger) (n,) bool and near (n, K) bool; ``kind``: the objects' one shape kind,
    or None (mixed)."""

    def world(shape, rot, sd):
        return proximity_touch(zones, shape, rot, sd, pos_adr, quat_adr, distance, kind)

    return jax.vmap(world)(objects.shape, objects.rot, sensordata)


def _state_offsets(model: mujoco.MjModel) -> tuple[int, int, int]:
    """Offsets of time, qpos and qvel inside a full-physics state vector."""
    t = 0
    q = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_TIME)
    v = q + model.nq
    return t, q, v


class CpuEngine(Engine):
    """Runs batches of swipes on MuJoCo C. Build once per world config; reuse for many calls.

    Args:
      cfg: the world.
      objects: the object table (objects, or scenes of K objects); ``run`` refers to it
        by index.
      nthread: worker threads (default: every core).
      batch: the most worlds stepped at once (larger runs go in chunks of this many).
    """

    name = "cpu"

    def __init__(
        self,
        cfg: WorldConfig,
        objects: Sequence[Scene],
        nthread: int | None = None,
        batch: int = 1024,
    ):
        self.cfg = cfg
        self.objects = object_table(objects)
        self.nthread = int(nthread or os.cpu_count() or 1)
        if self.nthread < 1:
            raise ValueError(f"nthread must be >= 1, got {nthread}")
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        self.batch = int(batch)
        self.models = [build_model(cfg, o) for o in self.objects]
        self.index = WorldIndex.of(self.models[0], cfg)
        # One MjData per thread for each object's model (see ``_run_chunk``).
        self._datas = [[mujoco.MjData(m) for _ in range(self.nthread)] for m in self.models]
        self._scratch = [mujoco.MjData(m) for m in self.models]  # for building states
        self._pool = mj_rollout.Rollout(nthread=self.nthread)
        self._ccfg = controller_config(cfg)
        if cfg.touch == "proximity":
            self._zones = zone_shapes(self.models[0], self.index, cfg.hand.palm_pad)
            self._object_shapes = scene_shapes([scene_objects(o) for o in self.objects])

    # With ``record_controls`` set, each chunk leaves its initial states (n, nstate) and
    # the command of every control interval (n, T + settle, nu) in ``recorded``: what an
    # open-loop replay on bare MuJoCo C needs (devjax bench rollout's peer). Off in runs.
    record_controls = False
    recorded: dict | None = None

    def close(self) -> None:
        self._pool.close()

    def warmup(self, n: int) -> float:
        """Compile the batched controller (and the proximity sensing) for batches of n
        worlds; returns the seconds taken."""
        t0 = time.perf_counter()
        params = SwipeParams(*(jnp.zeros((n, 3)),) * 3, jnp.full(n, -1.0), jnp.full(n, -1.0))
        cstate = _initial_batch(jnp.zeros(n, bool))
        no = jnp.zeros(n, bool)
        jax.block_until_ready(_control_batch(self._ccfg, cstate, no, no, params, jnp.zeros((n, 3))))
        if self.cfg.touch == "proximity":
            idx = self.index
            shapes = self._object_shapes.take(np.zeros(n, int))
            jax.block_until_ready(
                _proximity_batch(
                    self._zones,
                    shapes,
                    jnp.zeros((n, self.models[0].nsensordata), jnp.float32),
                    jnp.asarray(idx.zone_pos_sensors),
                    jnp.asarray(idx.zone_quat_sensors),
                    float(self.cfg.touch_distance),
                    shapes.common_kind(),
                )
            )
        return time.perf_counter() - t0

    def _initial_states(self, object_index: np.ndarray, qpos: np.ndarray) -> np.ndarray:
        """(N, nstate) full-physics states at rest in the poses ``qpos`` (N, nq)."""
        out = []
        for n, oi in enumerate(object_index):
            m = self.models[oi]
            d = self._scratch[oi]
            mujoco.mj_resetData(m, d)
            d.qpos[:] = qpos[n]
            state = np.empty(mujoco.mj_stateSize(m, _STATE_SPEC))
            mujoco.mj_getState(m, d, state, _STATE_SPEC)
            out.append(state)
        return np.stack(out)

    def _run_chunk(self, swipes: Swipes, qpos: np.ndarray, settle_steps: int) -> Rollouts:
        """One chunk of n worlds, stepped together."""
        object_index, params, origin = swipes.object_index, swipes.params, swipes.origin
        n = len(object_index)
        cfg, idx = self.cfg, self.index
        T, S = cfg.n_control, cfg.substeps
        m0 = self.models[0]
        t_off, q_off, v_off = _state_offsets(m0)
        # rollout takes one MjData per thread, which must suit every model it steps: worlds
        # are grouped by object, one rollout call per object and control interval. (Grouping
        # by model signature, which a box and a turned box share, is not enough: MuJoCo
        # 3.17's rollout stepped a turned box with a plain box's MjData to NaN at once.)
        groups = []
        for oi in dict.fromkeys(object_index.tolist()):
            rows = np.flatnonzero(object_index == oi)
            groups.append((rows, [self.models[oi]] * len(rows), self._datas[oi]))

        state = self._initial_states(object_index, qpos)
        nstate = state.shape[1]
        commands = [] if self.record_controls else None
        if commands is not None:
            self.recorded = {"state0": state.copy(), "models": [self.models[i] for i in
                                                                 object_index]}  # fmt: skip
        ctrl = np.zeros((n, S, m0.nu))
        step_state = np.empty((n, S, nstate))
        step_sensor = np.empty((n, S, m0.nsensordata))

        jparams = SwipeParams(*(jnp.asarray(f, jnp.float32) for f in params))
        jorigin = jnp.asarray(origin, jnp.float32)
        cstate = _initial_batch(jnp.asarray(swipes.hand_closed))
        palm = np.zeros(n, bool)
        finger = np.zeros(n, bool)

        tactile = np.zeros((n, T, 2), bool)
        obj_traj = np.zeros((n, T, 7), np.float32)
        hand_traj = np.zeros((n, T, 3), np.float32)
        flex_traj = np.zeros((n, T, len(idx.flex_qpos)), np.float32)
        diverged = np.zeros(n, bool)
        flex_span = idx.flex_closed - idx.flex_open
        # The acted-on object's pose in each world's state vector (n, 7).
        obj_q = (
            np.arange(n)[:, None],
            q_off + idx.objects_qpos[swipes.actor][:, None] + np.arange(7),
        )
        mount_q = q_off + idx.mount_qpos
        flex_q = q_off + idx.flex_qpos
        thr = cfg.tactile_threshold
        if cfg.touch == "proximity":
            shapes = self._object_shapes.take(object_index)
            kind = shapes.common_kind()
            pos_adr = jnp.asarray(idx.zone_pos_sensors)
            quat_adr = jnp.asarray(idx.zone_quat_sensors)

        for k in range(T + settle_steps):
            if k < T:
                cmd, cstate = _control_batch(
                    self._ccfg, cstate, jnp.asarray(palm), jnp.asarray(finger), jparams, jorigin
                )
                # Zero-order hold: the same command for every substep of the interval.
                ctrl[:, :, idx.mount_ctrl] = np.asarray(cmd.mount)[:, None]
                ctrl[:, :, idx.flex_ctrl] = (
                    idx.flex_open + np.asarray(cmd.flex)[:, None, None] * flex_span
                )
            if commands is not None:
                commands.append(ctrl[:, 0].copy())
            for rows, models, datas in groups:
                if len(groups) == 1:  # the common case: write straight into the buffers
                    g_state, g_sensor, g_in, g_ctrl = step_state, step_sensor, state, ctrl
                else:
                    g_state = np.empty((len(rows), S, nstate))
                    g_sensor = np.empty((len(rows), S, m0.nsensordata))
                    g_in, g_ctrl = state[rows], ctrl[rows]
                # skip_checks: shapes are fixed above; rollout then needs its output buffers.
                self._pool.rollout(
                    models,
                    datas,
                    g_in,
                    g_ctrl,
                    nstep=S,
                    state=g_state,
                    sensordata=g_sensor,
                    skip_checks=True,
                )
                if len(groups) > 1:
                    step_state[rows], step_sensor[rows] = g_state, g_sensor
            state = step_state[:, -1].copy()
            expected_t = (k + 1) * cfg.control_dt
            bad = ~np.isfinite(state).all(axis=1) | (np.abs(state[:, t_off] - expected_t) > 1e-6)
            bad |= np.abs(state[:, v_off : v_off + m0.nv]).max(axis=1) > MAX_SPEED
            newly = bad & ~diverged
            diverged |= bad
            if newly.any():
                # Restart the world from its last good pose with its clock in step, so that it
                # keeps the batch's timing; its outputs from here on are NaN.
                state[newly] = np.nan_to_num(state[newly], nan=0.0, posinf=0.0, neginf=0.0)
                state[newly, t_off] = expected_t
                state[newly, v_off : v_off + m0.nv] = 0.0
            if k < T:
                if cfg.touch == "force":  # against any object, over the interval
                    force_palm = step_sensor[:, :, idx.palm_sensor].max(axis=(1, 2))
                    force_finger = step_sensor[:, :, idx.finger_sensors].max(axis=(1, 2, 3))
                    palm = force_palm > thr
                    finger = force_finger > thr
                else:  # the poses after the interval's last physics step
                    palm, finger, _ = _proximity_batch(
                        self._zones,
                        shapes,
                        jnp.asarray(step_sensor[:, -1], jnp.float32),
                        pos_adr,
                        quat_adr,
                        float(cfg.touch_distance),
                        kind,
                    )
                    palm, finger = np.asarray(palm), np.asarray(finger)
                tactile[:, k, 0] = palm
                tactile[:, k, 1] = finger
                obj_traj[:, k] = state[obj_q]
                hand_traj[:, k] = state[:, mount_q]
                flex_traj[:, k] = state[:, flex_q]

        if commands is not None:
            self.recorded["ctrl"] = np.stack(commands, axis=1)
        # What touches the hand at the end: the last physics step's sensors.
        last = step_sensor[:, -1]
        if cfg.touch == "force":
            zone_force = np.concatenate(
                [last[:, idx.palm_sensor][:, :, None], last[:, idx.finger_sensors]], axis=2
            )
            touching = zone_force.max(axis=2) > thr
        else:
            touching = np.asarray(
                _proximity_batch(
                    self._zones, shapes, jnp.asarray(last, jnp.float32), pos_adr, quat_adr,
                    float(cfg.touch_distance), kind,
                )[2]
            )  # fmt: skip
        return Rollouts(
            tactile=tactile,
            obj_traj=obj_traj,
            hand_traj=hand_traj,
            flex_traj=flex_traj,
            obj_final=state[obj_q].astype(np.float32),
            qpos_final=state[:, q_off : q_off + m0.nq].astype(np.float32),
            close=np.asarray(cstate.close_frac, np.float32),
            diverged=diverged,
            hand_closed=np.asarray(cstate.closed & ~cstate.opened),
            touching=touching & ~diverged[:, None],
        ).quarantine()
