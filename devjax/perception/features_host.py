"""features.py's range image -> features, executed on the host in NumPy and SciPy.

The definition is features.py's (its docstring says what each step is and why); this is its
second execution, for the CPU engine, where the jitted JAX pipeline costs several times the
ray cast (benchmarks/RESULTS.md, "Perception"). The two are tested against each other on
every library object (tests/test_perception_cpu.py). What differs is how, not what:

- the 5 x 5 median (no-data counted as +inf, as there) is taken only at the pixels that may
  be in the ROI after it (``pixels_that_may_enter_roi``: a window minimum by
  ``scipy.ndimage.minimum_filter``), by ``np.partition``: on the CPU the whole image's
  median costs more than the rest of the pipeline;
- connected components are ``scipy.ndimage.label`` on a grid with a cell between every two
  neighbouring pixels, set where the two may connect (both in the ROI, within
  ``depth_jump``): 4-connectivity on that grid is features.py's graph, cuts included;
- every per-component step (smoothing, normals, boundary removal, extents, histograms)
  looks only at the component's pixels and at most 2 pixels around them, so it runs on the
  component's bounding box widened by 2 pixels, not the whole image;
- visibility takes a batch of frames at once (one labelling for all of them).

Sums run in another order than XLA's, so the numbers agree to float32 rounding, except
where rounding moves a normal across a histogram bin edge (the test's tolerances).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from devjax.perception.features import N_BINS, N_FEATURES, PerceptionConfig
from devjax.world.scene import WorldConfig


def _reach(cfg: PerceptionConfig) -> int:
    """Pixels: the widest reach of a per-component step (the Gaussian windows; the tangents
    look 2 pixels along each axis)."""
    return max(2, cfg.gaussian // 2)


def median_filter(depth: np.ndarray, size: int, need: np.ndarray | None = None) -> np.ndarray:
    """(H, W) features.py's ``median_filter`` of one image, at the pixels ``need`` (H, W)
    (None: every pixel); elsewhere no data."""
    raw = np.where(depth > 0, depth, np.inf)
    if need is None:
        med = ndimage.median_filter(raw, size=size, mode="constant", cval=np.inf)
        return np.where((depth > 0) & np.isfinite(med), med, -1.0).astype(depth.dtype)
    r = size // 2
    rows, cols = np.nonzero(need)
    win = np.lib.stride_tricks.sliding_window_view(np.pad(raw, r, constant_values=np.inf),
                                                   (size, size))[rows, cols]  # fmt: skip
    med = np.partition(win.reshape(len(rows), size * size), size * size // 2, axis=1)
    med = med[:, size * size // 2]
    out = np.full(depth.shape, -1.0, depth.dtype)
    out[rows, cols] = np.where((depth[rows, cols] > 0) & np.isfinite(med), med, -1.0)
    return out


def roi_range_limit(directions: np.ndarray, camera: np.ndarray, cfg: PerceptionConfig,
                    world: WorldConfig) -> np.ndarray:  # fmt: skip
    """(H, W) the largest range at which each ray's point is above the ROI's floor
    (``table_top + roi_margin``): +inf for a ray that rises, or runs level above it; -inf
    for one that never is."""
    floor = world.table_top + cfg.roi_margin
    dz, ez = directions[..., 2].astype(np.float64), float(camera[2])
    with np.errstate(divide="ignore"):
        drop = (ez - floor) / -dz
    return np.where(dz < 0, drop, np.where((dz > 0) | (ez > floor), np.inf, -np.inf))


def pixels_that_may_enter_roi(depth: np.ndarray, limit: np.ndarray, size: int) -> np.ndarray:
    """(H, W) bool the pixels whose median-filtered point may be in the ROI, and their
    neighbours. A median under the ROI's range limit needs some window value under it;
    features.py reads a non-ROI pixel's point only as the neighbour of an ROI pixel (a
    one-sided tangent): so the window minimum, dilated by one pixel."""
    low = ndimage.minimum_filter(np.where(depth > 0, depth, np.inf), size=size,
                                 mode="constant", cval=np.inf)  # fmt: skip
    return ndimage.binary_dilation(low < limit, structure=np.ones((3, 3), bool))


def points_of(depth: np.ndarray, directions: np.ndarray, camera: np.ndarray) -> np.ndarray:
    """(..., H, W, 3) float32 world points of range images (..., H, W)."""
    return (camera + np.maximum(depth, 0.0)[..., None] * directions).astype(np.float32)


def region_of_interest(points: np.ndarray, valid: np.ndarray, cfg: PerceptionConfig,
                       world: WorldConfig) -> np.ndarray:  # fmt: skip
    """(..., H, W) bool the pixels above the table top, within its edges (features.py)."""
    z = points[..., 2] - np.float32(world.table_top)
    tx, ty = world.table_half
    return (
        valid
        & (z > cfg.roi_margin)
        & (z < cfg.roi_height)
        & (np.abs(points[..., 0]) < tx)
        & (np.abs(points[..., 1]) < ty)
    )


def label_components(points: np.ndarray, roi: np.ndarray, depth_jump: float) -> np.ndarray:
    """(..., H, W) int32 component labels (0: outside the ROI; 1.. otherwise, numbered by
    ``scipy.ndimage.label``) of 4-neighbours both in the ROI and within ``depth_jump`` of
    each other in 3-D; images of a batch (leading axes) are never connected."""
    *lead, h, w = roi.shape
    right = roi[..., :, :-1] & roi[..., :, 1:]
    right &= np.linalg.norm(points[..., :, 1:, :] - points[..., :, :-1, :], axis=-1) < depth_jump
    down = roi[..., :-1, :] & roi[..., 1:, :]
    down &= np.linalg.norm(points[..., 1:, :, :] - points[..., :-1, :, :], axis=-1) < depth_jump
    grid = np.zeros((*lead, 2 * h - 1, 2 * w - 1), bool)
    grid[..., ::2, ::2] = roi
    grid[..., ::2, 1::2] = right
    grid[..., 1::2, ::2] = down
    cross = np.zeros((3,) * grid.ndim, bool)  # 4-neighbours in the image plane only
    centre = (1,) * (grid.ndim - 2)
    cross[(*centre, 1, slice(None))] = True
    cross[(*centre, slice(None), 1)] = True
    labels, _ = ndimage.label(grid, structure=cross)
    return labels[..., ::2, ::2].astype(np.int32)


def largest_components(labels: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The k largest components of one image's ``labels`` (H, W), in features.py's order
    (``lax.top_k`` over the component sizes indexed by each component's smallest flat pixel
    index: larger first, then the smaller index).

    Returns:
      chosen (k',) the labels, k' <= k; count (k',) their pixel counts.
    """
    flat = labels.reshape(-1)
    inside = np.flatnonzero(flat)
    if len(inside) == 0:
        return np.zeros(0, np.int32), np.zeros(0, np.int64)
    lab, first, count = np.unique(flat[inside], return_index=True, return_counts=True)
    root = inside[first]
    order = np.lexsort((root, -count))[:k]
    return lab[order].astype(np.int32), count[order]


def _padded(x: np.ndarray, fill, r: int) -> np.ndarray:
    """x (h, w, ...) with r pixels of ``fill`` around its first two axes."""
    return np.pad(x, [(r, r), (r, r)] + [(0, 0)] * (x.ndim - 2), constant_values=fill)


def _moved(xp: np.ndarray, di: int, dj: int, r: int) -> np.ndarray:
    """From ``_padded(x, fill, r)``: x[row + di, col + dj] at (row, col) (the fill outside),
    a view (|di|, |dj| <= r)."""
    h, w = xp.shape[0] - 2 * r, xp.shape[1] - 2 * r
    return xp[r + di : r + di + h, r + dj : r + dj + w]


def _along(xp: np.ndarray, k: int, axis: int, r: int) -> np.ndarray:
    """From ``_padded(x, fill, r)``: x moved by k pixels along image axis 0 or 1 (result[i]
    = x[i + k]; features.py's ``_shift``)."""
    return _moved(xp, k, 0, r) if axis == 0 else _moved(xp, 0, k, r)


def _offsets(size: int, sigma: float):
    """The window's offsets (di, dj) and Gaussian weights, in features.py's window order."""
    r = size // 2
    g = np.exp(-0.5 * ((np.arange(size) - r) / np.float32(sigma)) ** 2).astype(np.float32)
    return [(i - r, j - r, g[i] * g[j]) for i in range(size) for j in range(size)]


def _smooth_points(p: np.ndarray, mask: np.ndarray, cfg: PerceptionConfig) -> np.ndarray:
    """(h, w, 3) features.py's ``_smooth_points`` for one component's ``mask`` (h, w)."""
    r = _reach(cfg)
    pp, mp = _padded(p, 0.0, r), _padded(mask, False, r)
    num = np.zeros_like(p)
    den = np.zeros(mask.shape, p.dtype)
    for di, dj, g in _offsets(cfg.gaussian, cfg.gaussian_sigma):
        wt = (_moved(mp, di, dj, r) & mask) * g
        num += _moved(pp, di, dj, r) * wt[..., None]
        den += wt
    return num / np.maximum(den, np.float32(1e-12))[..., None]


def _tangent(p: np.ndarray, mask: np.ndarray, axis: int) -> np.ndarray:
    """(h, w, 3) features.py's ``_tangent`` for one component."""
    pp, mp = _padded(p, 0.0, 2), _padded(mask, False, 2)

    def same(k):
        return (mask & _along(mp, k, axis, 2))[..., None]

    fwd = _along(pp, 1, axis, 2) - p
    bwd = p - _along(pp, -1, axis, 2)
    fwd2 = _along(pp, 2, axis, 2) - _along(pp, 1, axis, 2)
    bwd2 = _along(pp, -1, axis, 2) - _along(pp, -2, axis, 2)
    ok_f, ok_b = same(1), same(-1)
    bend_f = np.where(ok_f & same(2), np.linalg.norm(fwd - fwd2, axis=-1, keepdims=True), np.inf)
    bend_b = np.where(ok_b & same(-2), np.linalg.norm(bwd - bwd2, axis=-1, keepdims=True), np.inf)
    central = np.where(ok_f & ok_b, 0.5 * (fwd + bwd), np.where(ok_f, fwd, bwd))
    one_sided = np.where(bend_f <= bend_b, fwd, bwd)
    return np.where(np.isfinite(np.minimum(bend_f, bend_b)), one_sided, central)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), np.float32(1e-12))


def _normals(p: np.ndarray, mask: np.ndarray, camera: np.ndarray, cfg: PerceptionConfig):
    """(h, w, 3) features.py's smoothed normals (``_normals`` then ``_smooth_normals``)."""
    n = _unit(np.cross(_tangent(p, mask, 1), _tangent(p, mask, 0)))
    n = np.where(((camera - p) * n).sum(-1, keepdims=True) < 0, -n, n)
    cos = np.cos(np.radians(np.float32(cfg.crease_deg)))
    m = np.zeros_like(n)
    r = _reach(cfg)
    npad, mp = _padded(n, 0.0, r), _padded(mask, False, r)
    for di, dj, g in _offsets(cfg.gaussian, cfg.gaussian_sigma):
        nb = _moved(npad, di, dj, r)
        close = (nb * n).sum(-1) > cos
        m += nb * ((_moved(mp, di, dj, r) & mask & close) * g)[..., None]
    return _unit(m)


def _erode(mask: np.ndarray) -> np.ndarray:
    p = np.pad(mask, 1)
    return mask & p[:-2, 1:-1] & p[2:, 1:-1] & p[1:-1, :-2] & p[1:-1, 2:]


def _angle_histogram(a, b, weight, offset=0.0) -> np.ndarray:
    ang = np.degrees(np.arctan2(b, a) - offset)
    idx = np.floor((ang + 190.0) / 20.0).astype(np.int32) % N_BINS
    sharp = np.clip(np.hypot(a, b), 0.0, 1.0)
    h = np.bincount(idx, weight * sharp, minlength=N_BINS)
    return h + (weight * (1.0 - sharp)).sum() / N_BINS


def shape_histograms(normals: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """(36,) features.py's ``shape_histograms`` of unit normals (M, 3), weights (M,)."""
    total = weight.sum()
    a, b = -normals[:, 0], normals[:, 1]
    lon4 = 4.0 * np.arctan2(b, a)
    w = weight * np.hypot(a, b)
    offset = 0.25 * np.arctan2((w * np.sin(lon4)).sum(), (w * np.cos(lon4)).sum())
    lat = _angle_histogram(-normals[:, 0], normals[:, 2], weight)
    lon = _angle_histogram(a, b, weight, offset)
    return np.concatenate([lat, lon]) / (total if total > 0 else 1.0)


def _component(points, mask, camera, cfg: PerceptionConfig, world: WorldConfig) -> np.ndarray:
    """(43,) features of one component ``mask`` (h, w) of ``points`` (h, w, 3): the crop of
    its bounding box widened by ``_reach`` (features.py's ``component_features``, one slot)."""
    p = _smooth_points(points, mask, cfg)
    inner = _erode(mask)
    if inner.sum() < cfg.min_pixels:
        return np.zeros(N_FEATURES, np.float32)
    seen = p[inner]
    lo, hi = seen.min(0), seen.max(0)
    both_c = mask[:, 1:] & mask[:, :-1]
    step_c = np.linalg.norm(points[:, 1:] - points[:, :-1], axis=-1)
    pitch = step_c[both_c].sum() / max(both_c.sum(), 1)
    cut = world.table_top + cfg.roi_margin
    lo[:2] -= pitch
    hi[:2] += pitch
    lo[2] = world.table_top if lo[2] < cut + cfg.foot_snap else lo[2] - pitch
    nrm = _normals(points, mask, camera, cfg)
    shape = shape_histograms(nrm[inner], np.ones(int(inner.sum()), np.float32))
    return np.concatenate([[1.0], 0.5 * (hi + lo), hi - lo, shape]).astype(np.float32)


def segmentation(
    depth: np.ndarray,
    directions: np.ndarray,
    camera: np.ndarray,
    cfg: PerceptionConfig,
    world: WorldConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """The first half of ``image_features``: (H, W, 3) world points of the median-filtered
    range image (H, W) and (H, W) int32 component labels of the region of interest (0:
    outside it; ``largest_components`` picks the objects among them)."""
    need = pixels_that_may_enter_roi(depth, roi_range_limit(directions, camera, cfg, world),
                                     cfg.median)  # fmt: skip
    depth = median_filter(depth, cfg.median, need)
    points = points_of(depth, directions, camera)
    roi = region_of_interest(points, depth > 0, cfg, world)
    labels = np.zeros(roi.shape, np.int32)
    if roi.any():  # labelled on the ROI's bounding box: no component reaches outside it
        rows, cols = np.nonzero(roi)
        box = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
        labels[box] = label_components(points[box], roi[box], cfg.depth_jump)
    return points, labels


def image_features(depth: np.ndarray, directions: np.ndarray, camera: np.ndarray,
                   cfg: PerceptionConfig, world: WorldConfig) -> np.ndarray:  # fmt: skip
    """(K, 43) float32 features of the K = ``max_objects`` largest objects of one range
    image (H, W), largest first (unused slots all zeros): features.py's ``image_features``.

    Args:
      depth: (H, W) range image (``NO_HIT`` = no data); directions: (H, W, 3) the camera's
        unit rays; camera: (3,) its centre.
    """
    points, labels = segmentation(depth, directions, camera, cfg, world)
    out = np.zeros((cfg.max_objects, N_FEATURES), np.float32)
    chosen, _ = largest_components(labels, cfg.max_objects)
    h, w = depth.shape
    for slot, lab in enumerate(chosen):
        rows, cols = np.nonzero(labels == lab)
        r = _reach(cfg)
        r0, r1 = max(rows.min() - r, 0), min(rows.max() + r + 1, h)
        c0, c1 = max(cols.min() - r, 0), min(cols.max() + r + 1, w)
        crop = (slice(r0, r1), slice(c0, c1))
        out[slot] = _component(points[crop], labels[crop] == lab, camera, cfg, world)
    return out


def visibility(depth: np.ndarray, directions: np.ndarray, camera: np.ndarray,
               cfg: PerceptionConfig, world: WorldConfig) -> np.ndarray:  # fmt: skip
    """(F,) bool features.py's ``visibility`` of each of F low-resolution range images
    (F, h, w), labelled in one pass over the rectangle that holds every frame's pixels with
    data (a pixel without data is in no component)."""
    F = len(depth)
    seen = (depth > 0).any(axis=0)
    if not seen.any():
        return np.zeros(F, bool)
    rows, cols = np.nonzero(seen)
    box = (slice(None), slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
    depth = depth[box]
    points = points_of(depth, directions[box[1:]], camera)
    roi = region_of_interest(points, depth > 0, cfg, world)
    labels = label_components(points, roi, cfg.depth_jump)
    sizes = np.bincount(labels.reshape(-1))
    sizes[0] = 0  # outside the ROI
    largest = sizes[labels].reshape(F, -1).max(axis=1)
    return largest >= cfg.visibility_min_pixels
