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
   component), then a 5 x 5 **Gaussian**: over the component's points for centre and size
   (normalised convolution, so that other surfaces do not bleed in), and bilaterally over
   its normals for the shape (only neighbours whose normal is within ``crease_deg``, so
   that a box's edges are not rounded into normals no face has).
5. **Features** (DESIGN.md order, 43 values): visibility; centre (3); size (3); shape: 18 + 18
   bins (20 degrees) of the local surface normals' latitude and longitude.

Centre and size from near surfaces only. The camera sees an object's top and the faces
turned to it, so the extents along x, y, z are the spread of the seen points (the paper's
max - min), widened by the one pixel that boundary removal took off each side. The object's
lowest point is hidden by the ROI cut and the removed boundary: when the lowest seen point
is within ``foot_snap`` of the cut, the object is taken to stand on the table (its bottom
at the table top). The centre is the middle of those extents.

Normals, latitude and longitude. The normal at a pixel is the cross product of the (median-
filtered) points' derivatives along the image rows and columns, turned towards the camera,
then smoothed as in step 4; each derivative is one-sided, from the side where the surface
runs straighter, so that creases (a box's edges) stay sharp (``_tangent``). The paper's 18 +
18 bins of 20 degrees need two angles that each go round a full circle, so: latitude is the
normal's angle in the vertical x-z plane, atan2(n_z, -n_x), measured from -x (towards the
robot and its camera), and longitude its angle in the horizontal plane, atan2(n_y, -n_x),
measured from the object's own dominant horizontal direction: the 4-fold circular mean of
the normals' horizontal directions (the angle of sum(w e^{4i lon}) / 4, within 45 degrees
of -x). With longitude from -x, a box's faces moved across bins with its yaw and the nearest
centroid of boxes blurred into that of upright cylinders; from the object's own direction
they stay put (docs/measured-choices.md, "Perception"). The object's yaw is not lost: its
x and y extents carry it. Bins are centred on 0, 20, ..., 340
degrees, so that a face turned to the camera (or to the object's direction) is mid-bin, not
split by noise across a bin edge; a face facing up (90 degrees, 4.5 bins) is on the edge
between two bins, which rounding decides (docs/measured-choices.md, "Perception"). Each
histogram is weighted by the normal's length in its plane: a normal perpendicular to the
plane has no angle there, and its weight is spread uniformly over the 18 bins instead of
falling in an arbitrary one. Both
histograms sum to 1.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import Array

from devjax.world.scene import WorldConfig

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
      crease_deg: the normal smoothing averages only neighbours whose normals are within
        this angle of the centre's (why 20: docs/measured-choices.md, "Perception").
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
    gaussian_sigma: float = 1.5
    foot_snap: float = 0.015
    crease_deg: float = 20.0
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
    med = window_median(win)
    return jnp.where((depth > 0) & jnp.isfinite(med), med, -1.0)


def window_median(win: Array) -> Array:
    """(...,) the middle value of each window (..., n), n odd: the value whose rank is
    n // 2, ties ranked by position. Counting ranks (n^2 comparisons a pixel, vectorised)
    is exact and faster on the CPU than ``jnp.median``'s sort (docs/measured-choices.md,
    "Perception")."""
    n = win.shape[-1]
    earlier = jnp.tril(jnp.ones((n, n), bool), -1)  # earlier[i, j]: j comes before i
    a, b = win[..., :, None], win[..., None, :]
    rank = ((b < a) | ((b == a) & earlier)).sum(-1)
    return jnp.max(jnp.where(rank == n // 2, win, -jnp.inf), axis=-1)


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


def _smooth_points(points: Array, slot: Array, size: int, sigma: float) -> Array:
    """(H, W, 3) Gaussian-weighted mean, over each window, of the points of the centre
    pixel's own component (``slot`` (H, W): component index, -1 for none): one pass for all
    components, and no surface bleeds into another."""
    g = _gaussian_kernel(size, sigma)
    same = (_windows(slot, size, -1) == slot[..., None]) & (slot >= 0)[..., None]
    wts = same.astype(points.dtype) * g
    num = jnp.stack([(_windows(points[..., a], size, 0.0) * wts).sum(-1) for a in range(3)], -1)
    return num / jnp.maximum(wts.sum(-1), 1e-12)[..., None]


def _shift(x: Array, k: int, axis: int, fill=0.0) -> Array:
    """x moved by k pixels along axis (result[i] = x[i + k]), ``fill`` where out of range."""
    n = x.shape[axis]
    idx = jnp.arange(n) + k
    taken = jnp.take(x, jnp.clip(idx, 0, n - 1), axis=axis)
    inside = ((idx >= 0) & (idx < n)).reshape([-1 if a == axis else 1 for a in range(x.ndim)])
    return jnp.where(inside, taken, fill)


def _tangent(p: Array, slot: Array, axis: int) -> Array:
    """(H, W, 3) edge-aware derivative of the points along an image axis: the one-sided
    difference on the side where the surface continues straighter (smaller change to the
    next difference), so that at a crease (a box's top meeting its front) each pixel takes
    its own face's slope instead of the average of two faces. Only neighbours of the same
    component (``slot``) are used."""

    def same(k):
        return ((slot >= 0) & (_shift(slot, k, axis, -1) == slot))[..., None]

    fwd = _shift(p, 1, axis) - p
    bwd = p - _shift(p, -1, axis)
    fwd2 = _shift(p, 2, axis) - _shift(p, 1, axis)
    bwd2 = _shift(p, -1, axis) - _shift(p, -2, axis)
    ok_f, ok_b = same(1), same(-1)
    bend_f = jnp.where(ok_f & same(2), jnp.linalg.norm(fwd - fwd2, axis=-1, keepdims=True),
                       jnp.inf)  # fmt: skip
    bend_b = jnp.where(ok_b & same(-2), jnp.linalg.norm(bwd - bwd2, axis=-1, keepdims=True),
                       jnp.inf)  # fmt: skip
    central = jnp.where(ok_f & ok_b, 0.5 * (fwd + bwd), jnp.where(ok_f, fwd, bwd))
    one_sided = jnp.where(bend_f <= bend_b, fwd, bwd)
    return jnp.where(jnp.isfinite(jnp.minimum(bend_f, bend_b)), one_sided, central)


def _normals(p: Array, slot: Array, camera: Array) -> Array:
    """(H, W, 3) unit surface normals of the component pixels, facing the camera."""
    n = jnp.cross(_tangent(p, slot, 1), _tangent(p, slot, 0))
    n = n / jnp.maximum(jnp.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    towards = ((camera - p) * n).sum(-1, keepdims=True)
    return jnp.where(towards < 0, -n, n)


def _smooth_normals(n: Array, slot: Array, cfg: PerceptionConfig) -> Array:
    """(H, W, 3) the Gaussian applied to the normals, bilaterally: a neighbour counts only if
    it is of the same component and its normal is within ``crease_deg`` of the centre's, so
    noise is averaged out within a face and creases stay sharp."""
    g = _gaussian_kernel(cfg.gaussian, cfg.gaussian_sigma)
    win = jnp.stack([_windows(n[..., a], cfg.gaussian, 0.0) for a in range(3)], -1)
    same = (_windows(slot, cfg.gaussian, -1) == slot[..., None]) & (slot >= 0)[..., None]
    close = (win * n[..., None, :]).sum(-1) > jnp.cos(jnp.radians(cfg.crease_deg))
    w = (same & close).astype(n.dtype) * g
    m = (win * w[..., None]).sum(-2)
    return m / jnp.maximum(jnp.linalg.norm(m, axis=-1, keepdims=True), 1e-12)


def _angle_histogram(a: Array, b: Array, weight: Array, offset: Array | float = 0.0) -> Array:
    """(18,) histogram of atan2(b, a) - offset (radians) in 20-degree bins centred on 0, 20,
    ..., 340 degrees; each sample's weight is split by its in-plane length: that share in its
    bin, the rest uniform."""
    ang = jnp.degrees(jnp.arctan2(b, a) - offset)
    idx = jnp.floor((ang + 190.0) / 20.0).astype(jnp.int32) % N_BINS
    sharp = jnp.clip(jnp.hypot(a, b), 0.0, 1.0)
    h = jax.ops.segment_sum(weight * sharp, idx, num_segments=N_BINS)
    return h + (weight * (1.0 - sharp)).sum() / N_BINS


def shape_histograms(normals: Array, weight: Array) -> Array:
    """(36,) latitude (18) then longitude (18) histograms of unit normals (M, 3) with
    weights (M,), each summing to 1 (all zeros when the weights are)."""
    total = weight.sum()
    # Latitude from -x, the direction to the robot and its camera; longitude from the
    # object's dominant horizontal direction (module docstring), which a box's faces share
    # modulo 90 degrees: the angle of the weighted sum of e^{4i lon}, divided by 4.
    a, b = -normals[:, 0], normals[:, 1]
    lon4 = 4.0 * jnp.arctan2(b, a)
    w = weight * jnp.hypot(a, b)
    offset = 0.25 * jnp.arctan2((w * jnp.sin(lon4)).sum(), (w * jnp.cos(lon4)).sum())
    lat = _angle_histogram(-normals[:, 0], normals[:, 2], weight)
    lon = _angle_histogram(a, b, weight, offset)
    return jnp.concatenate([lat, lon]) / jnp.where(total > 0, total, 1.0)


def component_features(
    seg: Segmentation, camera: Array, cfg: PerceptionConfig, world: WorldConfig
) -> Array:
    """(K, 43) features of each slot of ``seg``; an empty or too small slot is all zeros
    (visibility 0). Smoothing and normals are computed once for the whole image, with a
    per-pixel component index keeping components apart; only the reductions are per slot."""
    slot = jnp.where(seg.masks.any(0), jnp.argmax(seg.masks, axis=0), -1).astype(jnp.int32)
    p = _smooth_points(seg.points, slot, cfg.gaussian, cfg.gaussian_sigma)
    nrm = _smooth_normals(_normals(seg.points, slot, camera), slot, cfg).reshape(-1, 3)
    inner = _erode(seg.masks)
    # One pixel was removed on each side: its footprint is the mean spacing of neighbouring
    # seen points of the component.
    step_c = jnp.linalg.norm(seg.points[:, 1:] - seg.points[:, :-1], axis=-1)
    cut = world.table_top + cfg.roi_margin

    def one(mask, interior):
        lo = jnp.min(jnp.where(interior[..., None], p, jnp.inf), axis=(0, 1))
        hi = jnp.max(jnp.where(interior[..., None], p, -jnp.inf), axis=(0, 1))
        both_c = mask[:, 1:] & mask[:, :-1]
        pitch = (jnp.where(both_c, step_c, 0.0).sum()) / jnp.maximum(both_c.sum(), 1)
        lo = lo.at[:2].add(-pitch)
        hi = hi.at[:2].add(pitch)
        lo = lo.at[2].set(jnp.where(lo[2] < cut + cfg.foot_snap, world.table_top, lo[2] - pitch))
        shape = shape_histograms(nrm, interior.reshape(-1).astype(p.dtype))
        f = jnp.concatenate([jnp.ones(1), 0.5 * (hi + lo), hi - lo, shape])
        return jnp.where(interior.sum() >= cfg.min_pixels, f, 0.0)

    return jax.vmap(one)(seg.masks, inner)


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
