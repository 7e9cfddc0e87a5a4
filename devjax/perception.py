"""From a range image to object features (paper Section III-A.2), in JAX.

One image at a time (``jax.vmap`` over worlds and frames in the caller):

1. **Denoise** the range image with a 5 x 5 median (before the region of interest, not after
   as the paper lists it: with 1 cm noise, table pixels would otherwise leak through any
   height margin and join the objects).
2. **Robot frame and region of interest**: pixels to 3-D points (the world frame is the
   robot's); keep those inside the table's edges and between ``roi_margin`` and
   ``roi_height`` above its top.
3. **Connected-component labelling** over 4-neighbours, cut where neighbouring points are
   more than ``depth_jump`` apart in 3-D (an object in front of another is a different
   component). Written here, by label propagation with pointer jumping inside a
   ``lax.while_loop``: neither JAX nor XLA has a labelling routine, and scipy.ndimage.label
   runs on the host only (the tests check the two agree). Components smaller than
   ``min_pixels`` are noise; the ``max_objects`` largest are kept.
4. Per component: **boundary pixels removed** (a pixel with a 4-neighbour outside its
   component), then a 5 x 5 **Gaussian** over the component's points (normalised
   convolution, so that other surfaces do not bleed in).
5. **Features** (DESIGN.md order, 43 values): visibility; centre (3); size (3); shape: 18 + 18
   bins (20 degrees) of the local surface normals' latitude and longitude.

Centre and size from near surfaces only. The camera sees an object's top and the faces
turned to it, so the extents along x, y, z are the spread of the seen points (the paper's
max - min), widened by the one pixel that boundary removal took off each side. The object's
lowest point is hidden by the ROI cut and the removed boundary: when the lowest seen point
is within ``foot_snap`` of the cut, the object is taken to stand on the table (its bottom
at the table top). The centre is the middle of those extents.

Normals, latitude and longitude. The normal at a pixel is the cross product of the central
differences of the smoothed points along the image rows and columns, turned towards the
camera. The paper's 18 + 18 bins of 20 degrees need two angles that each go round a full
circle, so: latitude is the normal's angle in the vertical x-z plane, atan2(n_z, n_x), and
longitude its angle in the horizontal x-y plane, atan2(n_y, n_x), both in [-180, 180). Each
histogram is weighted by the normal's length in its plane: a normal perpendicular to the
plane has no angle there, and its weight is spread uniformly over the 18 bins instead of
falling in an arbitrary one. Both histograms sum to 1.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from devjax.world import WorldConfig

N_FEATURES = 43
N_BINS = 18
VISIBILITY, POSITION, SIZE, SHAPE = 0, slice(1, 4), slice(4, 7), slice(7, 43)


@dataclasses.dataclass(frozen=True)
class PerceptionConfig:
    """Segmentation and feature settings. Lengths in metres.

    Attributes:
      roi_margin: points lower than this above the table top are table.
      roi_height: points higher than this above the table top are ignored.
      depth_jump: neighbouring points further apart than this are not connected.
      min_pixels: smaller components (after boundary removal) are noise.
      max_objects: feature vectors per image (the largest components).
      median: median filter window (odd), on the range image.
      gaussian: Gaussian window (odd) on each component's points; gaussian_sigma in pixels.
      foot_snap: a component whose lowest seen point is within this of the ROI cut stands
        on the table.
      visibility_min_pixels: at the visibility resolution, an object is visible when its
        component has at least this many pixels (no boundary removal there).
    """

    roi_margin: float = 0.01
    roi_height: float = 0.40
    depth_jump: float = 0.02
    min_pixels: int = 12
    max_objects: int = 4
    median: int = 5
    gaussian: int = 5
    gaussian_sigma: float = 1.0
    foot_snap: float = 0.015
    visibility_min_pixels: int = 4

    def __post_init__(self) -> None:
        for name in ("median", "gaussian"):
            v = getattr(self, name)
            if not isinstance(v, int) or v < 1 or v % 2 == 0:
                raise ValueError(f"perception.{name} must be an odd positive integer, got {v!r}")
        for name in ("min_pixels", "max_objects", "visibility_min_pixels"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"perception.{name} must be a positive integer, got {v!r}")
        if not 0 <= self.roi_margin < self.roi_height:
            raise ValueError("perception needs 0 <= roi_margin < roi_height")
        if not (self.depth_jump > 0 and self.gaussian_sigma > 0 and self.foot_snap >= 0):
            raise ValueError("perception.depth_jump and gaussian_sigma must be > 0, foot_snap >= 0")


class Segmentation(NamedTuple):
    """Components of one image, K = max_objects slots, largest first.

    Fields:
      points: (H, W, 3) denoised world points; roi: (H, W) bool pixels in the ROI.
      labels: (H, W) int32 component root (its smallest flat pixel index), -1 outside.
      masks: (K, H, W) bool the component of each slot (empty for unused slots).
      count: (K,) int32 pixels of each slot's component.
    """

    points: Array
    roi: Array
    labels: Array
    masks: Array
    count: Array


def _windows(img: Array, size: int, fill) -> Array:
    """(H, W, size*size) the size x size neighbourhood of every pixel (``fill`` outside)."""
    r = size // 2
    pad = jnp.pad(img, r, constant_values=fill)
    h, w = img.shape
    return jnp.stack([pad[i : i + h, j : j + w] for i in range(size) for j in range(size)], axis=-1)


def median_filter(depth: Array, size: int) -> Array:
    """(H, W) size x size median over the pixels with data (no-data pixels stay no-data).

    No-data neighbours count as +inf, so a pixel with fewer than half its window valid
    becomes no-data: edges shrink rather than invent depths."""
    win = _windows(jnp.where(depth > 0, depth, jnp.inf), size, jnp.inf)
    med = jnp.median(win, axis=-1)
    return jnp.where((depth > 0) & jnp.isfinite(med), med, -1.0)


def label_components(mask: Array, right_ok: Array, down_ok: Array) -> Array:
    """(H, W) int32 connected components of ``mask`` over 4-neighbours: each pixel gets the
    smallest flat index in its component, -1 outside the mask.

    Args:
      mask: (H, W) bool.
      right_ok: (H, W - 1) bool, pixel (r, c) and (r, c + 1) may connect.
      down_ok: (H - 1, W) bool, pixel (r, c) and (r + 1, c) may connect.
    """
    h, w = mask.shape
    big = jnp.int32(h * w)
    right = jnp.pad(right_ok & mask[:, :-1] & mask[:, 1:], ((0, 0), (0, 1)))
    down = jnp.pad(down_ok & mask[:-1] & mask[1:], ((0, 1), (0, 0)))
    left = jnp.pad(right[:, :-1], ((0, 0), (1, 0)))
    up = jnp.pad(down[:-1], ((1, 0), (0, 0)))

    def sweep(lab):
        nb = jnp.minimum(
            jnp.minimum(
                jnp.where(right, jnp.pad(lab[:, 1:], ((0, 0), (0, 1)), constant_values=big), big),
                jnp.where(left, jnp.pad(lab[:, :-1], ((0, 0), (1, 0)), constant_values=big), big),
            ),
            jnp.minimum(
                jnp.where(down, jnp.pad(lab[1:], ((0, 1), (0, 0)), constant_values=big), big),
                jnp.where(up, jnp.pad(lab[:-1], ((1, 0), (0, 0)), constant_values=big), big),
            ),
        )
        lab = jnp.minimum(lab, nb)
        flat = lab.reshape(-1)
        # Pointer jumping: a label is a pixel index; that pixel's own label is no larger.
        jumped = flat[jnp.minimum(flat, big - 1)].reshape(h, w)
        return jnp.where(mask, jnp.minimum(lab, jumped), big)

    init = jnp.where(mask, jnp.arange(h * w, dtype=jnp.int32).reshape(h, w), big)

    def cond(c):
        return c[1]

    def body(c):
        lab, _ = c
        new = sweep(lab)
        return new, (new != lab).any()

    lab, _ = jax.lax.while_loop(cond, body, (init, jnp.bool_(True)))
    return jnp.where(mask, lab, -1)


def _erode(masks: Array) -> Array:
    """(K, H, W) the masks without their boundary pixels (any 4-neighbour outside)."""
    p = jnp.pad(masks, ((0, 0), (1, 1), (1, 1)))
    return masks & p[:, :-2, 1:-1] & p[:, 2:, 1:-1] & p[:, 1:-1, :-2] & p[:, 1:-1, 2:]


def segment(points: Array, valid: Array, cfg: PerceptionConfig, world: WorldConfig) -> Segmentation:
    """Region of interest and components of one image of points (H, W, 3), valid (H, W)."""
    z = points[..., 2] - world.table_top
    tx, ty = world.table_half
    roi = (
        valid
        & (z > cfg.roi_margin)
        & (z < cfg.roi_height)
        & (jnp.abs(points[..., 0]) < tx)
        & (jnp.abs(points[..., 1]) < ty)
    )
    gap_r = jnp.linalg.norm(points[:, 1:] - points[:, :-1], axis=-1)
    gap_d = jnp.linalg.norm(points[1:] - points[:-1], axis=-1)
    labels = label_components(roi, gap_r < cfg.depth_jump, gap_d < cfg.depth_jump)
    n = labels.size
    counts = jax.ops.segment_sum(
        roi.reshape(-1).astype(jnp.int32), jnp.where(roi, labels, 0).reshape(-1), num_segments=n
    )
    k = min(cfg.max_objects, n)
    count, root = jax.lax.top_k(counts, k)
    masks = (labels[None] == root[:, None, None]) & (count[:, None, None] > 0)
    return Segmentation(points, roi, labels, masks, count.astype(jnp.int32))


def _gaussian_kernel(size: int, sigma: float) -> Array:
    x = jnp.arange(size) - size // 2
    g = jnp.exp(-0.5 * (x / sigma) ** 2)
    return (g[:, None] * g[None, :]).reshape(-1)


def _smooth_points(points: Array, mask: Array, size: int, sigma: float) -> Array:
    """(H, W, 3) Gaussian-weighted mean of the masked points in each window."""
    g = _gaussian_kernel(size, sigma)
    wts = _windows(mask.astype(points.dtype), size, 0.0) * g
    num = jnp.stack([(_windows(points[..., a], size, 0.0) * wts).sum(-1) for a in range(3)], -1)
    return num / jnp.maximum(wts.sum(-1), 1e-12)[..., None]


def _normals(p: Array, camera: Array) -> Array:
    """(H, W, 3) unit normals from central differences, facing the camera."""
    dr = jnp.pad(p[2:] - p[:-2], ((1, 1), (0, 0), (0, 0)))
    dc = jnp.pad(p[:, 2:] - p[:, :-2], ((0, 0), (1, 1), (0, 0)))
    n = jnp.cross(dc, dr)
    n = n / jnp.maximum(jnp.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    towards = ((camera - p) * n).sum(-1, keepdims=True)
    return jnp.where(towards < 0, -n, n)


def _angle_histogram(a: Array, b: Array, weight: Array) -> Array:
    """(18,) histogram of atan2(b, a) in 20-degree bins over [-180, 180); each sample's
    weight is split by its in-plane length: that share in its bin, the rest uniform."""
    ang = jnp.degrees(jnp.arctan2(b, a))
    idx = jnp.clip(((ang + 180.0) / 20.0).astype(jnp.int32), 0, N_BINS - 1)
    sharp = jnp.clip(jnp.hypot(a, b), 0.0, 1.0)
    h = jax.ops.segment_sum(weight * sharp, idx, num_segments=N_BINS)
    return h + (weight * (1.0 - sharp)).sum() / N_BINS


def shape_histograms(normals: Array, weight: Array) -> Array:
    """(36,) latitude (18) then longitude (18) histograms of unit normals (M, 3) with
    weights (M,), each summing to 1 (all zeros when the weights are)."""
    total = weight.sum()
    lat = _angle_histogram(normals[:, 0], normals[:, 2], weight)
    lon = _angle_histogram(normals[:, 0], normals[:, 1], weight)
    return jnp.concatenate([lat, lon]) / jnp.where(total > 0, total, 1.0)


def component_features(
    seg: Segmentation, camera: Array, cfg: PerceptionConfig, world: WorldConfig
) -> Array:
    """(K, 43) features of each slot of ``seg``; an empty or too small slot is all zeros
    (visibility 0)."""
    inner = _erode(seg.masks)
    n_in = inner.sum((1, 2))

    def one(mask, interior, n):
        p = _smooth_points(seg.points, mask, cfg.gaussian, cfg.gaussian_sigma)
        w = interior.reshape(-1).astype(p.dtype)
        pts = p.reshape(-1, 3)
        lo = jnp.min(jnp.where(interior[..., None], p, jnp.inf), axis=(0, 1))
        hi = jnp.max(jnp.where(interior[..., None], p, -jnp.inf), axis=(0, 1))
        # One pixel was removed on each side: its footprint is the mean spacing of
        # neighbouring seen points.
        step_c = jnp.linalg.norm(seg.points[:, 1:] - seg.points[:, :-1], axis=-1)
        both_c = mask[:, 1:] & mask[:, :-1]
        pitch = (jnp.where(both_c, step_c, 0.0).sum()) / jnp.maximum(both_c.sum(), 1)
        lo = lo.at[:2].add(-pitch)
        hi = hi.at[:2].add(pitch)
        cut = world.table_top + cfg.roi_margin
        lo = lo.at[2].set(jnp.where(lo[2] < cut + cfg.foot_snap, world.table_top, lo[2] - pitch))
        size = hi - lo
        centre = 0.5 * (hi + lo)
        nrm = _normals(p, camera).reshape(-1, 3)
        shape = shape_histograms(nrm, w)
        ok = n >= cfg.min_pixels
        f = jnp.concatenate([jnp.ones(1), centre, size, shape])
        return jnp.where(ok, f, 0.0), pts

    feats, _ = jax.vmap(one)(seg.masks, inner, n_in)
    return feats


def image_features(
    depth: Array, directions: Array, camera: Array, cfg: PerceptionConfig, world: WorldConfig
) -> tuple[Array, Segmentation]:
    """(K, 43) features of the K largest objects of one range image, and its segmentation.

    Args:
      depth: (H, W) range image (``NO_HIT`` = no data), from ``RangeCamera.render``.
      directions: (H, W, 3) the camera's unit ray directions; camera: (3,) its centre.
    """
    depth = median_filter(depth, cfg.median)
    points = camera + jnp.maximum(depth, 0.0)[..., None] * directions
    seg = segment(points, depth > 0, cfg, world)
    return component_features(seg, camera, cfg, world), seg


def visibility(depth: Array, directions: Array, camera: Array, cfg: PerceptionConfig,
               world: WorldConfig) -> Array:  # fmt: skip
    """() bool: some object component of at least ``visibility_min_pixels`` pixels is in the
    (low-resolution) image. No median filter and no boundary removal: at a quarter of the
    resolution a 5 cm object is a few pixels across."""
    points = camera + jnp.maximum(depth, 0.0)[..., None] * directions
    seg = segment(points, depth > 0, dataclasses.replace(cfg, max_objects=1), world)
    return seg.count[0] >= cfg.visibility_min_pixels
