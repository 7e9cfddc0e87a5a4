"""The Stage I swipe sampler (paper eq. (1) and Section IV-A).

- ``init`` is fixed at (-0.10, -0.10, +0.05) from the object centre: back-right and above.
- ``target``: each axis offset lies in [-0.08, +0.08], covered by a grid of 4 cm cells (4 per
  axis, 64 cells in 3-D: the paper's 64 swipes visit each once) with up to 4 cm uniform
  jitter inside the cell. Eq. (1) bounds only the absolute value of the x and y offsets
  (and z from above), so either sign is allowed on every axis. Cells are visited in a
  fresh random order every 64 swipes (stratified sampling).
- ``end`` is ``init`` or ``init`` mirrored in x, with equal probability.
- ``close`` and ``open`` are -1: the grasp reflex sets the recorded ``close``, and the
  explore job re-runs every grasp with ``open`` midway between target and end (footnote 3).
- the object is placed uniformly at random in the ``placement_area`` (x, y) of the table.

Randomness comes only from the JAX key.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from devjax.world.swipe import SwipeParams, as_swipe_params, mirror_x


@dataclasses.dataclass(frozen=True)
class Stage1Sampler:
    """Settings of the Stage I sampler (metres)."""

    init: tuple[float, float, float] = (-0.10, -0.10, 0.05)
    cell: float = 0.04
    cells_per_axis: int = 4
    jitter: float = 0.04

    def __post_init__(self) -> None:
        if self.cells_per_axis < 1 or self.cell <= 0 or not 0 <= self.jitter <= self.cell:
            raise ValueError("sampler: need cells_per_axis >= 1, cell > 0, 0 <= jitter <= cell")

    @property
    def n_cells(self) -> int:
        return self.cells_per_axis**3


def _cell_corners(s: Stage1Sampler) -> jnp.ndarray:
    """(cells, 3) lower corners of the target grid cells, centred on the object."""
    lo = -0.5 * s.cell * s.cells_per_axis
    ticks = lo + s.cell * jnp.arange(s.cells_per_axis)
    gx, gy, gz = jnp.meshgrid(ticks, ticks, ticks, indexing="ij")
    return jnp.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)


def sample_stage1(
    key: jax.Array,
    n: int,
    sampler: Stage1Sampler = Stage1Sampler(),
    placement_area: tuple[float, float] = (0.20, 0.10),
) -> tuple[SwipeParams, np.ndarray]:
    """n Stage I swipes and object placements.

    Returns:
      (params, placement): batched SwipeParams (N) and (N, 2) float32 object x, y on the
      table (centred on the table's middle).
    """
    if not isinstance(n, int | np.integer) or n <= 0:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    k_perm, k_jit, k_end, k_place = jax.random.split(key, 4)
    corners = _cell_corners(sampler)
    passes = -(-n // sampler.n_cells)
    order = jax.vmap(lambda k: jax.random.permutation(k, sampler.n_cells))(
        jax.random.split(k_perm, passes)
    ).reshape(-1)[:n]
    target = (
        corners[order]
        + sampler.cell * 0.5
        - sampler.jitter * 0.5
        + jax.random.uniform(k_jit, (n, 3), maxval=sampler.jitter)
    )
    init = jnp.broadcast_to(jnp.asarray(sampler.init, jnp.float32), (n, 3))
    mirrored = jax.random.bernoulli(k_end, 0.5, (n,))
    end = jnp.where(mirrored[:, None], mirror_x(init), init)
    half = 0.5 * jnp.asarray(placement_area, jnp.float32)
    placement = jax.random.uniform(k_place, (n, 2), minval=-half, maxval=half)
    none = -np.ones(n, np.float32)
    params = as_swipe_params(np.asarray(init), np.asarray(target), np.asarray(end), none, none)
    return params, np.asarray(placement, np.float32)
