"""Distances between convex shapes in 3-D, for touch sensed by proximity (no MuJoCo).

A shape is one of four primitives in its own frame, centred at the origin:

- ``BOX``: half extents ``size = (hx, hy, hz)``;
- ``SPHERE``: radius ``size[0]``;
- ``CAPSULE``: radius ``size[0]``, half length ``size[1]`` of its axis along local z
  (MuJoCo's capsule frame);
- ``CYLINDER``: radius ``size[0]``, half length ``size[1]`` along local z.

``signed_distance`` is exact for each (negative inside). The distance between two posed
shapes is sampled: each shape carries a fixed set of *samples*, points with a radius (a
sphere swept over them lies inside the shape), and

    distance(A, B) = min( min_i sdf_B(a_i) - r_i , min_j sdf_A(b_j) - r_j ).

Every term is the distance from a point of one shape's surface (or a ball inside it) to
the other shape, so the result never undershoots the true distance. It is exact when the
nearest features are a vertex of either shape against anything of the other, which is why
the samples are a shape's vertices and edges (box), rims (cylinder), axis (capsule) or
centre (sphere): for two convex shapes the nearest pair of points always includes a
vertex or edge point of one of them. The only approximation is between two edges that
cross; sampling the edges of one shape every ``spacing`` bounds the excess by
``sqrt(d^2 + (spacing/2)^2) - d`` at true distance ``d`` (0.4 mm at d = 3 mm,
spacing = 3 mm), measured against MuJoCo's ``mj_geomDistance`` in tests/test_distance.py.
Inside, the result is an estimate of the penetration; a shallow one by an edge whose ends
lie outside the other shape may read a fraction of a millimetre apart.

Samples are built on the host (numpy) once per shape and padded to a common count, so a
batch of worlds with different objects shares one compiled function. Functions here are
for one pair of shapes; vmap in the caller.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jax import Array

BOX, SPHERE, CAPSULE, CYLINDER = 0, 1, 2, 3
KINDS = {"box": BOX, "sphere": SPHERE, "capsule": CAPSULE, "cylinder": CYLINDER}


class Shape(NamedTuple):
    """A convex primitive and its samples, in the shape's own frame.

    Fields:
      kind: one of BOX, SPHERE, CAPSULE, CYLINDER: () int32, or a Python int when the
        caller knows it (then ``signed_distance`` traces one formula).
      size: (3,) float32 as in the module docstring (unused entries 0).
      points: (P, 3) float32 sample points; radius: (P,) float32 their radii.
    """

    kind: Array
    size: Array
    points: Array
    radius: Array


def box_sdf(size: Array, p: Array) -> Array:
    """Signed distance from ``p`` (3,) to a box of half extents ``size`` (3,); ()."""
    q = jnp.abs(p) - size
    return jnp.linalg.norm(jnp.maximum(q, 0.0)) + jnp.minimum(jnp.max(q), 0.0)


def sphere_sdf(size: Array, p: Array) -> Array:
    """Signed distance from ``p`` (3,) to a sphere of radius ``size[0]``; ()."""
    return jnp.linalg.norm(p) - size[0]


def capsule_sdf(size: Array, p: Array) -> Array:
    """Signed distance from ``p`` (3,) to a capsule (radius ``size[0]``, half length
    ``size[1]`` along z); ()."""
    z = jnp.clip(p[2], -size[1], size[1])
    return jnp.linalg.norm(p - jnp.stack([0.0, 0.0, z])) - size[0]


def cylinder_sdf(size: Array, p: Array) -> Array:
    """Signed distance from ``p`` (3,) to a cylinder (radius ``size[0]``, half length
    ``size[1]`` along z); ()."""
    w = jnp.stack([jnp.linalg.norm(p[:2]) - size[0], jnp.abs(p[2]) - size[1]])
    return jnp.linalg.norm(jnp.maximum(w, 0.0)) + jnp.minimum(jnp.max(w), 0.0)


_SDF = {BOX: box_sdf, SPHERE: sphere_sdf, CAPSULE: capsule_sdf, CYLINDER: cylinder_sdf}


def signed_distance(kind, size: Array, p: Array) -> Array:
    """Exact signed distance from point ``p`` (3,) to the shape (in the shape's frame); ().

    ``kind`` is a Python int (one formula is traced) or a traced () int32 (a batch that
    mixes shapes: every formula is evaluated and one selected, a handful of flops each).
    """
    if isinstance(kind, int):
        return _SDF[kind](size, p)
    values = [f(size, p) for f in _SDF.values()]
    return jnp.select([kind == k for k in _SDF], values)


def _segment(a: np.ndarray, b: np.ndarray, spacing: float) -> np.ndarray:
    n = max(1, math.ceil(np.linalg.norm(b - a) / spacing))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    return a + t * (b - a)


def shape_samples(
    kind: str, size, spacing: float, edges: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """(points (P, 3), radii (P,)) float64 of a shape: see the module docstring.

    Args:
      kind: "box", "sphere", "capsule" or "cylinder".
      size: the shape's size (as in the module docstring; extra entries ignored).
      spacing: the largest gap between neighbouring samples along an edge, metres (a
        cylinder's rims are sampled at it too).
      edges: a box's edges as well as its vertices. Only its vertices are needed when the
        other shape's edges are sampled densely (edge crossings are then found there).
    """
    if not (math.isfinite(spacing) and spacing > 0):
        raise ValueError(f"spacing must be > 0, got {spacing}")
    s = np.asarray(size, np.float64)
    if kind == "box":
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * s[:3]
        if not edges:
            return corners, np.zeros(8)
        lines = [
            _segment(corners[i], corners[j], spacing)
            for i in range(8)
            for j in range(i + 1, 8)
            if np.count_nonzero(corners[i] != corners[j]) == 1
        ]
        pts = np.unique(np.round(np.concatenate(lines), 12), axis=0)
        return pts, np.zeros(len(pts))
    if kind == "sphere":
        return np.zeros((1, 3)), np.array([s[0]])
    if kind == "capsule":
        pts = _segment(np.array([0.0, 0.0, -s[1]]), np.array([0.0, 0.0, s[1]]), spacing)
        return pts, np.full(len(pts), s[0])
    if kind == "cylinder":
        n = max(8, math.ceil(2 * math.pi * s[0] / spacing))
        ang = 2 * math.pi * np.arange(n) / n
        ring = np.stack([s[0] * np.cos(ang), s[0] * np.sin(ang)], axis=1)
        pts = np.concatenate([np.c_[ring, np.full(n, -s[1])], np.c_[ring, np.full(n, s[1])]])
        return pts, np.zeros(len(pts))
    raise ValueError(f"unknown shape kind {kind!r}; one of {sorted(KINDS)}")


def make_shape(
    kind: str, size, spacing: float, n_points: int | None = None, edges: bool = True
) -> Shape:
    """A ``Shape`` with its samples (``shape_samples``), padded to ``n_points`` by repeating
    the first sample (None: as many as it has). ValueError if it has more than ``n_points``."""
    pts, rad = shape_samples(kind, size, spacing, edges)
    n = len(pts) if n_points is None else int(n_points)
    if len(pts) > n:
        raise ValueError(f"a {kind} of size {tuple(size)} has {len(pts)} samples, more than {n}")
    pad = n - len(pts)
    pts = np.concatenate([pts, np.repeat(pts[:1], pad, axis=0)])
    rad = np.concatenate([rad, np.repeat(rad[:1], pad)])
    full = np.zeros(3)
    full[: min(3, len(np.atleast_1d(size)))] = np.atleast_1d(size)[:3]
    return Shape(
        jnp.int32(KINDS[kind]),
        jnp.asarray(full, jnp.float32),
        jnp.asarray(pts, jnp.float32),
        jnp.asarray(rad, jnp.float32),
    )


def quat_to_mat(q: Array) -> Array:
    """(3, 3) rotation matrix of a unit quaternion (w, x, y, z) (4,)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return jnp.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def shape_distance(a: Shape, pos: Array, rot: Array, b: Shape) -> Array:
    """Sampled distance between shape ``a`` posed in ``b``'s frame and shape ``b``; ().

    Args:
      a, b: the shapes (unbatched).
      pos: (3,) position of ``a``'s frame in ``b``'s frame; rot: (3, 3) its rotation
        (columns: ``a``'s axes in ``b``'s frame).
    """
    a_in_b = a.points @ rot.T + pos  # (Pa, 3)
    b_in_a = (b.points - pos) @ rot  # (Pb, 3)
    sdf_b = jnp.vectorize(lambda p: signed_distance(b.kind, b.size, p), signature="(3)->()")
    sdf_a = jnp.vectorize(lambda p: signed_distance(a.kind, a.size, p), signature="(3)->()")
    return jnp.minimum(jnp.min(sdf_b(a_in_b) - a.radius), jnp.min(sdf_a(b_in_a) - b.radius))
