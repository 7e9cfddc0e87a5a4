"""camera.py's range camera, ray cast by MuJoCo C instead of JAX: the CPU engine's renderer.

The same camera (``RangeCamera``: its rays, the robot's removal with its padding, the depth
noise added along each ray) cast by ``mujoco.mj_multiRay`` from an ``MjData``'s geom poses,
in float64. The depth images agree with ``RangeCamera.render`` except at silhouette edges
(tests/test_perception_cpu.py). What it costs against the JAX ray cast and the OpenGL
renderer's depth buffer: benchmarks/RESULTS.md, "Perception".

Most of a frame never changes: the table and the floor are static. Their image (the first
static geom each ray meets) is cast once per world and stride; a frame then casts only the
rays that can meet a moving geom (robot or object), against the moving geoms alone
(``flg_static`` off), and keeps the nearer of the two hits: the first hit of all geoms, as a
full cast finds it. Which rays can meet a geom: those whose pixel lies in the rectangle that
bounds the image of the geom's bounding sphere (``sphere_pixel_boxes``, conservative by a
pixel). The robot's padding is tested in the same way, only on the points inside the
rectangle of the robot's spheres widened by the padding.

The pixels of the geoms of interest (``only``): a pixel whose ray first meets a geom of
``only`` is as in a full frame, every other pixel comes back ``NO_HIT``; only the rays that
can meet one of them are cast, and their points are tested against only the robot's spheres
that come within the padding of theirs. The observer (observe_cpu.py) uses it for the
visibility frames, whose outcome depends only on the pixels of the objects.
"""

from __future__ import annotations

import mujoco
import numpy as np

from devjax.perception.camera import NO_HIT, RangeCamera, distance_in_geom_frames

_CUTOFF = 1e3  # m: farther than anything in the scene (mj_multiRay ignores geoms beyond it)
_AWAY = 1e6  # m: where the moving geoms are put to cast the static image (beyond _CUTOFF)


def covering_spheres(model: mujoco.MjModel, geoms: np.ndarray):
    """Spheres that together hold each of ``geoms`` (G',): a long capsule (half-length L of
    more than 3 radii rho) as k = round(L / (2 rho)) spheres of radius rho + L / k along its
    axis (its one bounding sphere is mostly empty: the forearm's would hold much of the
    table); any other geom as its bounding sphere.

    Returns:
      owner (S,) int index into ``geoms``; offset (S, 3) centre in the geom's frame;
      radius (S,).
    """
    owner, offset, radius = [], [], []
    for i, g in enumerate(geoms):
        rho, half = model.geom_size[g, 0], model.geom_size[g, 1]
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE and half > 3 * rho:
            k = round(half / (2 * rho))
            for z in -half + (2 * np.arange(k) + 1) * half / k:
                owner.append(i)
                offset.append((0.0, 0.0, z))
                radius.append(rho + half / k)
        else:
            owner.append(i)
            offset.append((0.0, 0.0, 0.0))
            radius.append(model.geom_rbound[g])
    return np.array(owner, np.int64), np.array(offset, np.float64), np.array(radius)


def _sphere_centres(xpos: np.ndarray, xmat: np.ndarray, owner, offset) -> np.ndarray:
    """(..., S, 3) the covering spheres' centres from their geoms' poses (..., G', 3),
    (..., G', 3, 3)."""
    return xpos[..., owner, :] + np.einsum("...sij,sj->...si", xmat[..., owner, :, :], offset)


def _box_mask(boxes: np.ndarray, h: int, w: int) -> np.ndarray:
    """(F, h, w) bool the union of each frame's pixel boxes (F, S, 4) (rows [r0, r1),
    columns [c0, c1))."""
    mask = np.zeros((len(boxes), h, w), bool)
    for f, frame_boxes in enumerate(boxes):
        for r0, r1, c0, c1 in frame_boxes:
            mask[f, r0:r1, c0:c1] = True
    return mask


class MujocoRangeCamera:
    """Renders ``camera``'s range images with MuJoCo C.

    Args:
      camera: the camera (its config, rays, robot geoms and padding).
      model: the world's MjModel (any object of the world: the robot's geoms are the same).
    """

    def __init__(self, camera: RangeCamera, model: mujoco.MjModel):
        self.camera = camera
        self.cfg = camera.cfg
        self.origin = np.asarray(camera.cfg.position, np.float64)
        self._dirs: dict[int, np.ndarray] = {}
        self._static: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
        self.self_geoms = camera.self_geoms
        self.self_types = camera.self_types
        self.self_sizes = model.geom_size[camera.self_geoms].copy()
        self.robot = camera.robot
        self._self_spheres = covering_spheres(model, camera.self_geoms)
        # The image frame of camera.py's rays: pixel (row, col) looks along
        # fwd + (col - (W-1)/2) pitch right + (row - (H-1)/2) pitch down.
        cfg = camera.cfg
        fwd = np.subtract(cfg.look_at, cfg.position).astype(np.float64)
        self._fwd = fwd / np.linalg.norm(fwd)
        right = np.cross(self._fwd, (0.0, 0.0, 1.0))
        self._right = right / np.linalg.norm(right)
        self._down = np.cross(self._fwd, self._right)
        self._pitch = np.tan(np.radians(cfg.resolution_deg))

    def directions(self, stride: int = 1) -> np.ndarray:
        """(R, 3) float64 unit rays, row-major over the (H', W') image."""
        if stride not in self._dirs:
            d = self.camera.directions(stride)
            self._dirs[stride] = np.ascontiguousarray(d.reshape(-1, 3), np.float64)
        return self._dirs[stride]

    def shape(self, stride: int = 1) -> tuple[int, int]:
        """(H', W') the image at ``stride``."""
        cfg = self.cfg
        off = stride // 2
        return len(range(off, cfg.height, stride)), len(range(off, cfg.width, stride))

    def sphere_pixel_boxes(self, centres: np.ndarray, radii: np.ndarray,
                           stride: int = 1) -> np.ndarray:  # fmt: skip
        """(..., 4) int rows [r0, r1) and columns [c0, c1) of the (H', W') image that hold
        every pixel whose ray can meet a sphere (``centres`` (..., 3), ``radii`` (...)),
        widened by one pixel; the whole image for a sphere that reaches the camera's plane.

        The sphere lies in the box of +-radius around its centre in the camera's frame, and
        a ray meets it only where the ray's image coordinate (lateral offset over depth)
        is one of the box's: between the extremes at its corners."""
        h, w = self.shape(stride)
        rel = centres - self.origin
        z = rel @ self._fwd
        r = np.asarray(radii, np.float64)
        ahead = z - r > 1e-9
        zz = np.where(ahead, z, 1.0)[..., None]
        rr = np.where(ahead, r, 0.0)[..., None]
        out = []
        for axis, n in ((self._down, self.camera.cfg.height), (self._right, self.camera.cfg.width)):
            a = (rel @ axis)[..., None]
            corners = np.stack([(a - rr) / (zz - rr), (a - rr) / (zz + rr), (a + rr) / (zz - rr),
                                (a + rr) / (zz + rr)], axis=-1)  # fmt: skip
            lo = corners.min(-1)[..., 0] / self._pitch + 0.5 * (n - 1)
            hi = corners.max(-1)[..., 0] / self._pitch + 0.5 * (n - 1)
            # full-resolution pixel i is stride pixel (i - stride // 2) / stride
            k_lo = np.floor((lo - stride // 2) / stride).astype(np.int64) - 1
            k_hi = np.ceil((hi - stride // 2) / stride).astype(np.int64) + 2
            m = (n - stride // 2 + stride - 1) // stride
            out += [
                np.clip(np.where(ahead, k_lo, 0), 0, m),
                np.clip(np.where(ahead, k_hi, m), 0, m),
            ]
        return np.stack(out, axis=-1)

    def _static_image(self, model, data, stride: int) -> tuple[np.ndarray, np.ndarray]:
        """(R,) distance and geom of the first static geom each ray meets (-1: none)."""
        static = model.body_weldid[model.geom_bodyid] == 0
        key = (stride, model.ngeom, static.tobytes(), model.geom_pos[static].tobytes(),
               model.geom_size[static].tobytes(), model.geom_type[static].tobytes())  # fmt: skip
        if key not in self._static:
            mujoco.mj_kinematics(model, data)
            data.geom_xpos[~static] = _AWAY  # the moving geoms out of the way
            dirs = self.directions(stride)
            dist = np.empty(len(dirs))
            geom = np.empty(len(dirs), np.int32)
            mujoco.mj_multiRay(model, data, self.origin, dirs.reshape(-1), None, 1, -1, geom,
                               dist, None, len(dirs), _CUTOFF)  # fmt: skip
            self._static[key] = (dist, geom)
        return self._static[key]

    def _near_robot(self, points, frame, centres, xpos, xmat, relevant=None) -> np.ndarray:
        """(P,) bool: each point (P, 3) of ``frame`` (P,) (sorted) is within
        ``self_padding`` of the robot's surface.

        Args:
          centres: (F, S, 3) the robot's covering spheres in each frame.
          xpos, xmat: (F, G', 3), (F, G', 3, 3) the robot's geom poses.
          relevant: (F, S) bool the spheres a frame's points may be near (None: all).

        A point can be that near a geom only inside one of the geom's covering spheres
        widened by the padding; the exact distance is taken only there. Without
        ``relevant`` (few frames of many points), frame by frame: |p - c|^2 as |p|^2 +
        |c|^2 - 2 p.c, one product; with it (many frames of few points), every pair of a
        point and a relevant sphere of its frame at once.
        """
        near = np.zeros(len(points), bool)
        if len(points) == 0:
            return near
        owner, _, radius = self._self_spheres
        pad = self.cfg.self_padding
        reach = (radius + pad) ** 2
        if relevant is None:
            pi, si = [], []
            starts = np.flatnonzero(np.r_[True, frame[1:] != frame[:-1]])
            for s, e in zip(starts, np.r_[starts[1:], len(points)], strict=True):
                p, c = points[s:e], centres[frame[s]]
                gap2 = (p * p).sum(1)[:, None] + (c * c).sum(1)[None] - 2.0 * p @ c.T
                k, sph = np.nonzero(gap2 < reach)
                pi.append(k + s)
                si.append(sph)
            pi, si = np.concatenate(pi), np.concatenate(si)
        else:
            per_frame = relevant.sum(axis=1)
            count = per_frame[frame]
            pi = np.repeat(np.arange(len(points)), count)
            spheres = np.nonzero(relevant)[1]  # frame-major
            first = np.r_[0, np.cumsum(per_frame)[:-1]]  # each frame's first in ``spheres``
            start = np.r_[0, np.cumsum(count)[:-1]]  # each point's first pair
            si = spheres[first[frame[pi]] + np.arange(len(pi)) - start[pi]]
            gap = points[pi] - centres[frame[pi], si]
            keep = np.einsum("pi,pi->p", gap, gap) < reach[si]
            pi, si = pi[keep], si[keep]
        fi, gi = frame[pi], owner[si]
        local = np.einsum("ki,kij->kj", points[pi] - xpos[fi, gi], xmat[fi, gi])
        dist = distance_in_geom_frames(
            local[:, None, :], self.self_types[gi][:, None], self.self_sizes[gi][:, None], np
        )
        near[pi[dist < pad]] = True
        return near

    def render(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        qpos: np.ndarray,
        stride: int = 1,
        noise: np.ndarray | None = None,
        only: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Range images of F poses of one world.

        Args:
          model, data: the world (``data`` is scratch: its qpos and kinematics are
            overwritten).
          qpos: (F, nq) the poses.
          stride: pixel subsampling (1: full resolution).
          noise: (F, R) standard normal draws, one per ray (R = H' x W'), scaled by the
            camera's ``depth_noise``; None: no noise (needed when ``depth_noise`` > 0).
          only: (G,) bool geoms of interest: only their pixels (module docstring); None:
            every pixel.

        Returns:
          depth (F, H', W') float32 (``NO_HIT`` where the ray meets nothing or the robot,
          or, with ``only``, first meets another geom), geom (F, H', W') int32 the geom hit
          (-1 where the depth is ``NO_HIT``).
        """
        if self.cfg.depth_noise > 0 and noise is None:
            raise ValueError("camera.depth_noise > 0 needs the noise draws")
        dirs = self.directions(stride)
        h, w = self.shape(stride)
        F, R = len(qpos), len(dirs)
        static_dist, static_geom = self._static_image(model, data, stride)
        moving = np.flatnonzero(model.body_weldid[model.geom_bodyid] != 0)
        sel = moving if only is None else np.flatnonzero(only)
        owner, offset, radius = covering_spheres(model, sel)
        G = len(self.self_geoms)
        xpos, xmat = np.empty((F, G, 3)), np.empty((F, G, 3, 3))
        sel_xpos, sel_xmat = np.empty((F, len(sel), 3)), np.empty((F, len(sel), 3, 3))
        for f in range(F):  # the geom poses of every frame, then the pixels to cast
            data.qpos[:] = qpos[f]
            mujoco.mj_kinematics(model, data)
            xpos[f] = data.geom_xpos[self.self_geoms]
            xmat[f] = data.geom_xmat[self.self_geoms].reshape(G, 3, 3)
            sel_xpos[f] = data.geom_xpos[sel]
            sel_xmat[f] = data.geom_xmat[sel].reshape(-1, 3, 3)
        centres = _sphere_centres(sel_xpos, sel_xmat, owner, offset)
        cast_boxes = self.sphere_pixel_boxes(centres, radius, stride)
        self_owner, self_offset, self_radius = self._self_spheres
        self_centres = _sphere_centres(xpos, xmat, self_owner, self_offset)
        if only is None:
            dist = np.repeat(static_dist[None], F, axis=0)
            geom = np.repeat(static_geom[None], F, axis=0)
        else:
            dist = np.full((F, R), -1.0)
            geom = np.full((F, R), -1, np.int32)
        cast = _box_mask(cast_boxes, h, w)
        for f, rows in enumerate(np.flatnonzero(c) for c in cast.reshape(F, R)):
            if len(rows) == 0:
                continue
            data.qpos[:] = qpos[f]
            mujoco.mj_kinematics(model, data)
            g = np.empty(len(rows), np.int32)
            d = np.empty(len(rows))
            mujoco.mj_multiRay(model, data, self.origin, dirs[rows].reshape(-1), None, 0, -1, g,
                               d, None, len(rows), _CUTOFF)  # fmt: skip
            # The nearer of the first moving and the first static hit.
            sd, sg = static_dist[rows], static_geom[rows]
            mine = (g >= 0) & ((sg < 0) | (d < sd))
            dist[f, rows] = np.where(mine, d, sd)
            geom[f, rows] = np.where(mine, g, sg)
        if only is not None:  # only the pixels of the geoms of interest
            geom = np.where(only[np.maximum(geom, 0)], geom, -1)
        robot = self.robot[np.maximum(geom, 0)]
        if self.cfg.self_padding > 0:
            # As camera.py: the points of the rays that met a geom, against the robot's
            # padded body (a ray that met nothing is no data whatever its point).
            pad = self.cfg.self_padding
            candidate = (geom >= 0) & ~robot
            relevant = None
            if only is None:  # the pixels in the boxes of the robot's padded spheres
                boxes = self.sphere_pixel_boxes(self_centres, self_radius + pad, stride)
                candidate &= _box_mask(boxes, h, w).reshape(F, R)
            else:  # the robot's spheres that come that near a sphere of interest
                gap = np.linalg.norm(centres[:, :, None] - self_centres[:, None], axis=-1)
                reach = radius[:, None] + self_radius[None] + pad
                relevant = (gap < reach).any(axis=1)
            fr, rr = np.nonzero(candidate)
            points = self.origin + dist[fr, rr, None] * dirs[rr]
            robot[fr, rr] |= self._near_robot(points, fr, self_centres, xpos, xmat, relevant)
        hit = (geom >= 0) & ~robot
        if self.cfg.depth_noise > 0:
            dist = dist + self.cfg.depth_noise * noise
        depth = np.where(hit, dist, NO_HIT).astype(np.float32).reshape(F, h, w)
        return depth, np.where(hit, geom, -1).astype(np.int32).reshape(F, h, w)
