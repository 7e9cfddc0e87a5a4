"""How the hand senses touch, the same on every engine: by proximity (default) or by force.

The tactile reading is two bits per control step, palm and fingers (thumb included), as
in the paper (Section III-A.1).

- ``proximity`` (``world.touch``, the default). The paper's palm sensors failed, and it
  emulated touch by comparing the object's position with the palm's and the fingers'. Here
  a zone reads 1 when the object's surface is within ``world.touch_distance`` of the zone's
  surface at the end of the control step; the palm's zone is the central part of its
  inner face (``world.hand.palm_pad``), the fingers' their whole phalanges. The poses come
  from MuJoCo itself, frame sensors of every zone geom in the object's body frame
  (world/scene.py), read from the last physics step of the interval by both engines; the
  distance is kernels/distance.py's,
  between the zone's primitive (the palm's pad, each phalanx's capsule) and the object's
  (box, sphere, or the cylinder that its prism mesh approximates).
- ``force``: a zone reads 1 when its largest contact normal force with the object over
  the interval's physics steps exceeds ``world.tactile_threshold``; the palm's zone is
  then the whole palm geom.

A world of K objects (world/scene.py) senses each zone against every object: a zone reads
1 when any object is near it (or pushes on it hard enough). Everything here is for one
world; the engines vmap it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from jax import Array

from devjax.world.objects import ObjectSpec
from devjax.world.scene import WorldIndex
from kernels.distance import BOX, CAPSULE, Shape, make_shape, quat_to_mat, shape_distance

# Sample spacing along the palm pad's edges and the phalanges' axes (m). It bounds the
# distance's excess where two edges cross (kernels/distance.py) by
# sqrt((d + r)^2 + (s/2)^2) - (d + r) at distance d from a zone of radius r: 0.3 mm at
# the 5 mm touch distance for the pad's edges (r = 0, s = 3 mm) and for a phalanx's axis
# (r = 9 mm, s = 6 mm). The objects carry only their vertices (boxes), centre (spheres)
# and rims (cylinders, at OBJECT_SPACING), which is enough against densely sampled zones.
PAD_SPACING = 0.003
PHALANX_SPACING = 0.006
OBJECT_SPACING = 0.01


class ZoneShapes(NamedTuple):
    """The hand's tactile zones as primitives (arrays, shared by every world).

    Fields:
      palm: the palm's pad, a flat box on its inner face (unbatched Shape, in a frame
        parallel to the palm geom's).
      palm_centre: (3,) float32 the pad's centre in the palm geom's frame.
      phalanges: the F phalanges' capsules (a Shape stacked over F).
    """

    palm: Shape
    palm_centre: Array
    phalanges: Shape


class ObjectShapes(NamedTuple):
    """Objects as primitives, stacked over N (an object table, or one row per world), and,
    for scenes (``scene_shapes``), over each world's K objects.

    Fields:
      shape: Shape stacked over N (and K), samples padded to a common count.
      rot: (N, 3, 3) or (N, K, 3, 3) float32 the shape's axes in the object's body frame.
    """

    shape: Shape
    rot: Array

    def take(self, rows: np.ndarray) -> ObjectShapes:
        """The rows ``rows`` (N',) int of the table."""
        rows = jnp.asarray(rows)
        return jax.tree.map(lambda a: a[rows], self)

    def common_kind(self) -> int | None:
        """The one shape kind of every row as a Python int (the distance then traces one
        formula), or None if the rows mix kinds."""
        kinds = np.unique(np.asarray(self.shape.kind))
        return int(kinds[0]) if len(kinds) == 1 else None


def zone_shapes(
    model: mujoco.MjModel, index: WorldIndex, palm_pad: tuple[float, float]
) -> ZoneShapes:
    """The zones' primitives from the compiled model's geoms: the central ``palm_pad``
    fractions (x, y) of the palm box's inner face (+z, the side that faces the object),
    and the phalanx capsules."""
    palm, *phalanges = (int(g) for g in index.zone_geoms)
    if model.geom_type[palm] != mujoco.mjtGeom.mjGEOM_BOX:
        raise ValueError("the palm zone must be a box geom")
    if any(model.geom_type[g] != mujoco.mjtGeom.mjGEOM_CAPSULE for g in phalanges):
        raise ValueError("every phalanx zone must be a capsule geom")
    caps = [make_shape("capsule", model.geom_size[g], PHALANX_SPACING) for g in phalanges]
    n = max(len(c.points) for c in caps)
    caps = [make_shape("capsule", model.geom_size[g], PHALANX_SPACING, n) for g in phalanges]
    half = np.asarray(model.geom_size[palm], np.float64)
    pad = (palm_pad[0] * half[0], palm_pad[1] * half[1], 0.0)
    return ZoneShapes(
        palm=make_shape("box", pad, PAD_SPACING),
        palm_centre=jnp.asarray([0.0, 0.0, half[2]], jnp.float32),
        phalanges=jax.tree.map(lambda *a: jnp.stack(a), *caps),
    )


def _primitive(obj: ObjectSpec) -> tuple[str, tuple[float, ...]]:
    if obj.shape == "box":
        return "box", tuple(0.5 * s for s in obj.size)
    if obj.shape == "sphere":
        return "sphere", (0.5 * obj.size[0],)
    return "cylinder", (0.5 * obj.size[0], 0.5 * obj.size[1])


def object_shapes(objects: Sequence[ObjectSpec]) -> ObjectShapes:
    """An object table's primitives, in the order of ``objects``.

    A cylinder is its own shape, not the prism of ``world.prism_sides`` that the physics
    collides with: the prism's faces lie within 1 % of the radius of it
    (world/scene.py circumscribes it so), well under a millimetre for the library's sizes.
    """
    prims = [_primitive(o) for o in objects]
    n = max(len(make_shape(k, s, OBJECT_SPACING, None, edges=False).points) for k, s in prims)
    shapes = [make_shape(k, s, OBJECT_SPACING, n, edges=False) for k, s in prims]
    rots = []
    for o in objects:
        r = np.zeros(9)
        mujoco.mju_quat2Mat(r, np.asarray(o.quat, np.float64))
        rots.append(r.reshape(3, 3))
    return ObjectShapes(
        jax.tree.map(lambda *a: jnp.stack(a), *shapes), jnp.asarray(np.stack(rots), jnp.float32)
    )


def scene_shapes(scenes: Sequence[Sequence[ObjectSpec]]) -> ObjectShapes:
    """A table of scenes' primitives, (n_scenes, K, ...): ``object_shapes`` of every
    object, one padding for all. Every scene holds the same number K of objects."""
    k = {len(s) for s in scenes}
    if len(k) != 1:
        raise ValueError(f"every scene of a table must hold the same number of objects, got {k}")
    (k,) = k
    flat = object_shapes([o for s in scenes for o in s])
    return jax.tree.map(lambda a: a.reshape(len(scenes), k, *a.shape[1:]), flat)


def zone_distances(
    zones: ZoneShapes, obj: Shape, obj_rot: Array, zone_pos: Array, zone_quat: Array
) -> Array:
    """(1 + F,) distance from each zone (palm, then the phalanges) to the object, metres
    (negative: penetrating).

    Args:
      zones: the hand's zones; obj: this world's object (unbatched) and obj_rot (3, 3) its
        axes in its body frame.
      zone_pos: (1 + F, 3) each zone geom's position in the object's body frame;
        zone_quat: (1 + F, 4) its orientation (w, x, y, z) there (the frame sensors).
    """
    # Into the object's shape frame: p_shape = R^T p_body.
    pos = zone_pos @ obj_rot
    rot = jnp.einsum("ji,zjk->zik", obj_rot, jax.vmap(quat_to_mat)(zone_quat))
    # The zones' kinds are known here: bound as Python ints, each traces one formula.
    pad = pos[0] + rot[0] @ zones.palm_centre
    palm = shape_distance(zones.palm._replace(kind=BOX), pad, rot[0], obj)

    def phalanx(size, points, radius, p, r):
        return shape_distance(Shape(CAPSULE, size, points, radius), p, r, obj)

    ph = zones.phalanges
    phalanges = jax.vmap(phalanx)(ph.size, ph.points, ph.radius, pos[1:], rot[1:])
    return jnp.concatenate([palm[None], phalanges])


def proximity_touch(
    zones: ZoneShapes,
    obj: Shape,
    obj_rot: Array,
    sensordata: Array,
    pos_adr: Array,
    quat_adr: Array,
    distance: float,
    kind: int | None = None,
) -> tuple[Array, Array, Array]:
    """Is any of the world's K objects within ``distance`` of the palm, of any phalanx, by
    the frame sensors in ``sensordata`` (nsensordata,)?

    Args:
      obj: the K objects (a Shape stacked over K); obj_rot: (K, 3, 3) their axes.
      pos_adr, quat_adr: (K, 1 + F) sensor addresses (WorldIndex.zone_pos_sensors /
        zone_quat_sensors).
      kind: the objects' one shape kind when the caller knows it statically (one formula
        is traced; ``ObjectShapes.common_kind``), else None.

    Returns:
      palm () bool, finger () bool, near (K,) bool: each object within ``distance`` of
      some zone (the objects the hand touches).
    """
    pos = sensordata[pos_adr[..., None] + jnp.arange(3)]  # (K, 1 + F, 3)
    quat = sensordata[quat_adr[..., None] + jnp.arange(4)]

    def one(obj_kind, size, points, radius, rot, p, q):
        o = Shape(obj_kind if kind is None else kind, size, points, radius)
        return zone_distances(zones, o, rot, p, q)

    args = (obj.kind, obj.size, obj.points, obj.radius, obj_rot, pos, quat)
    if pos.shape[0] == 1:  # one object: the one-world computation as it always was traced
        d = one(*(a[0] for a in args))[None]
    else:
        d = jax.vmap(one)(*args)  # (K, 1 + F)
    return d[:, 0].min() <= distance, d[:, 1:].min() <= distance, d.min(axis=1) <= distance
