"""Placing a scene's objects: the whole start pose of a world of K objects, and the check
that the objects given do not overlap.

A one-object world's start pose is built by the engine from the swipe (engine/batch.py's
``start_poses``). A scene's is the caller's: where each object stands, and where the hand
is (``scene_qpos``). Overlapping objects would be pushed apart by the solver at the first
step, a violent start that no swipe caused, so ``check_overlaps`` refuses them.
"""

from __future__ import annotations

import mujoco
import numpy as np

from devjax.world.scene import Scene, WorldConfig, WorldIndex, scene_objects

# Two objects (or an object and the table) that interpenetrate deeper than this, metres,
# overlap. MuJoCo's contacts of resting objects penetrate by well under a millimetre.
OVERLAP_TOL = 0.001


def scene_qpos(
    world: WorldConfig,
    qpos0: np.ndarray,
    index: WorldIndex,
    scene: Scene,
    centres: np.ndarray,
    hand: np.ndarray,
) -> np.ndarray:
    """(N, nq) float64 whole start poses: every object upright (its library pose and yaw)
    at rest with its centre at ``centres``, the hand open with its reference point at
    ``hand``.

    Args:
      world: the world (its table top).
      qpos0: (nq,) the scene model's default pose.
      index: the world's addresses (K objects).
      scene: the world's objects (for their resting height when ``centres`` gives z as NaN).
      centres: (N, K, 3) object centres, world frame; a NaN z puts the object on the table.
      hand: (N, 3) reference-point positions.
    """
    objs = scene_objects(scene)
    centres = np.array(centres, np.float64)
    hand = np.asarray(hand, np.float64)
    k = index.n_objects
    if centres.ndim != 3 or centres.shape[1:] != (k, 3):
        raise ValueError(
            f"centres must be (N, {k}, 3) for a world of {k} objects, got {centres.shape}"
        )
    if len(objs) != k:
        raise ValueError(f"the scene holds {len(objs)} objects, the world {k}")
    n = len(centres)
    if hand.shape != (n, 3):
        raise ValueError(f"hand must be ({n}, 3), got {hand.shape}")
    for j, o in enumerate(objs):
        on_table = np.isnan(centres[:, j, 2])
        centres[on_table, j, 2] = world.table_top + o.half_height
    if not (np.isfinite(centres).all() and np.isfinite(hand).all()):
        raise ValueError("centres and hand must be finite (z may be NaN: on the table)")
    q = np.tile(np.asarray(qpos0, np.float64), (n, 1))
    for j in range(k):
        a = int(index.objects_qpos[j])
        q[:, a : a + 3] = centres[:, j]
        q[:, a + 3 : a + 7] = (1.0, 0.0, 0.0, 0.0)
    q[:, index.mount_qpos] = hand
    q[:, index.flex_qpos] = index.flex_open
    return q


def overlaps(
    model: mujoco.MjModel,
    index: WorldIndex,
    qpos: np.ndarray,
    tol: float = OVERLAP_TOL,
    data: mujoco.MjData | None = None,
) -> list[tuple[str, str, float]]:
    """The overlapping pairs of one pose (nq,): (name, name, depth m) for every pair of
    objects, or an object and the table, that penetrate deeper than ``tol``. ``data``: a
    scratch MjData of ``model`` to reuse (many poses: check_overlaps)."""
    data = mujoco.MjData(model) if data is None else data
    data.qpos[:] = qpos
    # Only the contacts are read: the geoms' poses and collision detection, not a whole
    # mj_forward (the same contacts, at a fraction of the cost over a demonstration's poses).
    mujoco.mj_kinematics(model, data)
    mujoco.mj_collision(model, data)
    con = data.contact
    g1, g2, dist = con.geom1[: data.ncon], con.geom2[: data.ncon], con.dist[: data.ncon]
    objects = np.asarray(index.object_geoms, int)
    table = model.geom("table").id
    ours = np.isin(g1, objects) | np.isin(g2, objects)
    allowed = np.isin(g1, [*objects, table]) & np.isin(g2, [*objects, table])
    out = []
    for i in np.flatnonzero(ours & allowed & (dist < -tol)):
        a, b = sorted((int(g1[i]), int(g2[i])))
        out.append((model.geom(a).name, model.geom(b).name, float(-dist[i])))
    return out


def check_overlaps(
    model: mujoco.MjModel, index: WorldIndex, qpos: np.ndarray, tol: float = OVERLAP_TOL
) -> None:
    """ValueError naming the first pose (row of ``qpos`` (N, nq)) whose objects overlap each
    other or the table, with the pair and the depth."""
    data = mujoco.MjData(model)
    for i, q in enumerate(np.atleast_2d(qpos)):
        bad = overlaps(model, index, q, tol, data)
        if bad:
            a, b, depth = bad[0]
            raise ValueError(
                f"start pose {i}: {a} and {b} overlap by {1000 * depth:.1f} mm "
                f"(objects must be placed apart and on the table)"
            )
