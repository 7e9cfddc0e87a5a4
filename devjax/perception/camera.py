"""The simulated range camera: an SR-4000-like time-of-flight camera beside the robot,
looking down at the table, rendered by ray casting in JAX.

Each pixel is one ray from the camera centre; the rays are equiangular-ish (a pinhole with
a pixel pitch of tan(resolution)), 176 x 144 at 0.23 degrees as the paper's SR-4000. Depth
is the distance to the first geom the ray meets, from ``mujoco.mjx.ray`` (MJX's own ray
intersection: planes, spheres, capsules, boxes and convex meshes), ``jax.vmap``-ed over the
pixels, so it runs on the MJX engine's device and, given geom poses from MuJoCo C, beside the
CPU engine. A pixel whose first hit is part of the robot (palm, fingers, thumb, forearm) is
no data: the robot knows where its body is and removes it, and what it hides stays hidden.
As the self-filters of real robots do, the body model is padded (``self_padding``): a
pixel whose point lies within that distance of the robot's surface is removed too. That
takes away the edges of the hand that calibration (here: the depth noise) would smear into
the scene, and it is what makes an object held in the closed hand invisible, while a box
being pushed by the fingertips stays in view (the default's measurement:
docs/measured-choices.md, "Perception").
Optional depth noise is Gaussian along the ray (the SR-4000's 1 cm: ``depth_noise=0.01``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from jax import Array

from devjax._mjx import mjx
from devjax.world.scene import WorldConfig
from kernels.precision import PRECISION

NO_HIT = -1.0
# As plain ints: NumPy compares an array with a MuJoCo enum object element by element.
_BOX, _CAPSULE = int(mujoco.mjtGeom.mjGEOM_BOX), int(mujoco.mjtGeom.mjGEOM_CAPSULE)


@dataclasses.dataclass(frozen=True)
class CameraConfig:
    """Where the camera is and what it delivers. Lengths in metres, world frame.

    Attributes:
      width, height: pixels (the SR-4000's 176 x 144).
      resolution_deg: angle between neighbouring pixels (0.23).
      position: the camera centre: on the robot's side (-x, behind the hand's start) and
        above the table (the paper's Fig. 2).
      look_at: the point the optical axis passes through (the placement area's centre).
      depth_noise: standard deviation of Gaussian range noise, m (0: none; SR-4000: 0.01).
      visibility_stride: visibility at every control step uses every stride-th pixel in
        each direction (4: 44 x 36 rays) to keep the per-step cost down.
      self_padding: pixels whose point is within this distance of the robot's surface are
        removed with the robot (m; 0: only the robot's own pixels).
    """

    width: int = 176
    height: int = 144
    resolution_deg: float = 0.23
    position: tuple[float, float, float] = (-0.55, 0.0, 0.50)
    look_at: tuple[float, float, float] = (0.0, 0.0, 0.0)
    depth_noise: float = 0.0
    visibility_stride: int = 4
    self_padding: float = 0.025

    def __post_init__(self) -> None:
        for name in ("width", "height", "visibility_stride"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"camera.{name} must be a positive integer, got {v!r}")
        if not 0.0 < self.resolution_deg < 180.0 / max(self.width, self.height):
            raise ValueError(
                f"camera.resolution_deg must be in (0, {180.0 / max(self.width, self.height):.3g})"
                f" for a {self.width} x {self.height} image (width x height), got"
                f" {self.resolution_deg}"
            )
        if not self.depth_noise >= 0:
            raise ValueError(f"camera.depth_noise must be >= 0, got {self.depth_noise}")
        if not self.self_padding >= 0:
            raise ValueError(f"camera.self_padding must be >= 0, got {self.self_padding}")
        axis = np.subtract(self.look_at, self.position)
        if not np.linalg.norm(axis) > 0:
            raise ValueError("camera.look_at must differ from camera.position")
        if np.linalg.norm(np.cross(axis, (0.0, 0.0, 1.0))) < 1e-9:
            raise ValueError("camera.look_at must not be straight below the camera (no 'right')")


class Frame(NamedTuple):
    """Geom poses a frame is rendered from: geom_xpos (G, 3), geom_xmat (G, 3, 3), as in
    ``mjx.Data`` (``mjx.ray`` reads only these two fields)."""

    geom_xpos: Array
    geom_xmat: Array


def ray_directions(cfg: CameraConfig, stride: int = 1) -> np.ndarray:
    """(H', W', 3) unit ray directions in the world frame; row 0 is the top of the image,
    column 0 its left. ``stride`` keeps every stride-th pixel (centred subsampling)."""
    fwd = np.subtract(cfg.look_at, cfg.position).astype(np.float64)
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    pitch = math.tan(math.radians(cfg.resolution_deg))
    cols = (np.arange(cfg.width)[stride // 2 :: stride] - 0.5 * (cfg.width - 1)) * pitch
    rows = (np.arange(cfg.height)[stride // 2 :: stride] - 0.5 * (cfg.height - 1)) * pitch
    d = fwd + cols[None, :, None] * right + rows[:, None, None] * down
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def robot_geoms(model: mujoco.MjModel) -> np.ndarray:
    """(G,) bool: geoms of the robot (the palm body and everything below it, and the mount)."""
    body = model.body("palm").id
    mine = np.zeros(model.nbody, bool)
    for b in range(model.nbody):
        a = b
        while a > 0 and a != body:
            a = model.body_parentid[a]
        mine[b] = a == body or model.body(b).name == "mount"
    return mine[model.geom_bodyid]


_SELF_SHAPES = (
    mujoco.mjtGeom.mjGEOM_BOX,
    mujoco.mjtGeom.mjGEOM_CAPSULE,
    mujoco.mjtGeom.mjGEOM_SPHERE,
)


def distance_to_geoms(points: Array, frame: Frame, geoms: np.ndarray, types: np.ndarray,
                      sizes: Array) -> Array:  # fmt: skip
    """(P,) distance from each point (P, 3) to the nearest of ``geoms`` (G',) (negative
    inside), for boxes, capsules and spheres of the given ``types`` (G',) and ``sizes``
    (G', 3), posed as in ``frame``."""
    local = jnp.einsum(
        "pgi,gij->pgj",
        points[:, None, :] - frame.geom_xpos[geoms],
        frame.geom_xmat[geoms],
        precision=PRECISION,  # TF32 on a GPU would move points by ~1 mm (kernels/precision.py)
    )
    return distance_in_geom_frames(local, types, sizes, jnp)


def distance_in_geom_frames(local, types: np.ndarray, sizes, xp=np):
    """(P,) the nearest of G' geoms' signed distances, from points given in each geom's own
    frame, ``local`` (P, G', 3); geoms as in ``distance_to_geoms``, their ``types`` (G',)
    and ``sizes`` (G', 3), or (P, G') and (P, G', 3) for a geom of its own per point. ``xp``
    is the array module (``numpy`` or ``jax.numpy``): the one formula for both executions of
    the robot's padding (the JAX camera here, the MuJoCo C one in camera_mujoco.py)."""
    q = xp.abs(local) - sizes[..., :3]
    box = xp.linalg.norm(xp.maximum(q, 0.0), axis=-1) + xp.minimum(q.max(-1), 0.0)
    along = xp.where(types == _CAPSULE, sizes[..., 1], 0.0)
    axis_pt = xp.clip(local[..., 2], -along, along)
    # The offset from the nearest point of the segment (a sphere's is its centre).
    lateral = xp.stack([local[..., 0], local[..., 1], local[..., 2] - axis_pt], axis=-1)
    rounded = xp.linalg.norm(lateral, axis=-1) - sizes[..., 0]
    return xp.where(types == _BOX, box, rounded).min(-1)


def check_sees_table(cfg: CameraConfig, world: WorldConfig) -> None:
    """ValueError unless some pixel's ray meets the table top inside its edges."""
    d = ray_directions(cfg).reshape(-1, 3)
    p = np.asarray(cfg.position, np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (world.table_top - p[2]) / d[:, 2]
    hit = p + t[:, None] * d
    tx, ty = world.table_half
    sees = (t > 0) & (np.abs(hit[:, 0]) < tx) & (np.abs(hit[:, 1]) < ty)
    if not sees.any():
        # The keys that decide it, by their config paths (stages/config.py nests these
        # sections as camera and world).
        raise ValueError(
            "camera.position, camera.look_at, camera.resolution_deg, camera.width, "
            "camera.height, world.table_top and world.table_half together: "
            f"the camera at {cfg.position} looking at {cfg.look_at} sees no part of the table "
            f"top (half extents {world.table_half} at z = {world.table_top})"
        )


class RangeCamera:
    """Renders range images of one world model (jittable, vmappable over frames).

    Args:
      cfg: the camera.
      world: the world config (for the table check).
      model: the compiled MjModel of the world (any object: only geom types, sizes and
        meshes are read, per call, from the mjx.Model given to ``render``).
    """

    def __init__(self, cfg: CameraConfig, world: WorldConfig, model: mujoco.MjModel):
        check_sees_table(cfg, world)
        self.cfg = cfg
        self.world = world
        self.origin = np.asarray(cfg.position, np.float32)
        self.robot = robot_geoms(model)
        self.self_geoms = np.flatnonzero(self.robot)
        self.self_types = model.geom_type[self.self_geoms].copy()
        if cfg.self_padding > 0 and not np.isin(self.self_types, _SELF_SHAPES).all():
            raise ValueError("camera.self_padding needs the robot made of boxes, capsules, spheres")

    def _identity(self) -> tuple:
        return (self.cfg, self.world, self.robot.tobytes(), self.self_types.tobytes())

    # By value, so that two cameras of the same world are the same jit static argument.
    def __eq__(self, other) -> bool:
        return isinstance(other, RangeCamera) and self._identity() == other._identity()

    def __hash__(self) -> int:
        return hash(self._identity())

    def directions(self, stride: int = 1) -> np.ndarray:
        return ray_directions(self.cfg, stride).astype(np.float32)

    def render(
        self, m: mjx.Model, frame: Frame, key: Array | None = None, stride: int = 1
    ) -> tuple[Array, Array]:
        """One range image.

        Args:
          m: the world's mjx.Model (``mjx.put_model(model)``).
          frame: the geom poses.
          key: PRNG key for depth noise (needed only when ``depth_noise`` > 0).
          stride: pixel subsampling (1: full resolution).

        Returns:
          depth (H', W') float32 range along each ray, ``NO_HIT`` (-1) where the ray meets
          nothing or the robot; geom (H', W') int32 id of the geom hit (-1: none or robot).
        """
        dirs = jnp.asarray(self.directions(stride))
        shape = dirs.shape[:2]
        pnt = jnp.asarray(self.origin)
        if m.mat_rgba.shape[0] == 0:
            # mjx.ray reads mat_rgba[geom_matid] for every geom, which fails to trace when
            # the model has no material at all; one opaque placeholder changes nothing.
            m = m.replace(mat_rgba=jnp.ones((1, 4), jnp.float32))
        dist, geom = jax.vmap(lambda v: mjx.ray(m, frame, pnt, v))(dirs.reshape(-1, 3))
        robot = jnp.asarray(self.robot)[jnp.maximum(geom, 0)]
        if self.cfg.self_padding > 0:
            points = pnt + jnp.maximum(dist, 0.0)[:, None] * dirs.reshape(-1, 3)
            near = distance_to_geoms(
                points,
                frame,
                self.self_geoms,
                jnp.asarray(self.self_types),
                m.geom_size[self.self_geoms],
            )
            robot = robot | (near < self.cfg.self_padding)
        hit = (geom >= 0) & ~robot
        if self.cfg.depth_noise > 0:
            if key is None:
                raise ValueError("camera.depth_noise > 0 needs a PRNG key")
            dist = dist + self.cfg.depth_noise * jax.random.normal(key, dist.shape, dist.dtype)
        depth = jnp.where(hit, dist, NO_HIT).astype(jnp.float32)
        return depth.reshape(shape), jnp.where(hit, geom, -1).astype(jnp.int32).reshape(shape)
