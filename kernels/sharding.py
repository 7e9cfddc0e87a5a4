"""One batch axis split over devices: the mesh, the padding and the placement.

Every parallel computation in devjax has one axis whose rows are independent problems or
points: the worlds of an exploration chunk, the frames of a perception chunk, X-means'
points, the SVM grid's gammas. Over several devices that axis is split with JAX's own
sharding (a 1-D ``jax.sharding.Mesh`` whose one axis is ``AXIS``, ``NamedSharding`` for the
placement, ``jax.shard_map`` where each device must run its rows on its own); the callers
here only pad the axis to a multiple of the device count and drop the padding after.

- ``mesh(devices)``: the first ``devices`` devices JAX sees (None: all of them). After
  ``jax.distributed.initialize`` those are every process's devices (docs/scale.md), and the
  placement below works across hosts: each process supplies its own devices' rows of the
  same host array.
- ``padded(n, mesh)``: n rounded up to a multiple of the device count.
- ``rows(x, mesh)`` / ``replicated(x, mesh)``: ``x`` placed split along axis 0 / whole on
  every device; ``row_spec`` / ``replicated_spec`` name the same for ``shard_map`` and
  ahead-of-time lowering (``ShapeDtypeStruct(..., sharding=...)``).
- ``gathered(x)``: a (possibly multi-host) result back on this host as NumPy.

A mesh of one device is never used to split anything: the callers take their one-device
code path unchanged, so a run on one device computes exactly what it did before sharding
existed.
"""

from __future__ import annotations

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

# The name of the one mesh axis: rows (worlds, points, problems) are split along it.
AXIS = "rows"


def mesh(devices: int | None = None) -> Mesh:
    """A 1-D mesh over the first ``devices`` of ``jax.devices()`` (None: all).

    Raises ValueError (saying how to get more) when fewer devices are there."""
    have = jax.devices()
    if devices is None:
        devices = len(have)
    if isinstance(devices, bool) or not isinstance(devices, int) or devices < 1:
        raise ValueError(f"devices must be a positive integer or None (all), got {devices!r}")
    if devices > len(have):
        hint = (
            " (on a CPU, XLA_FLAGS=--xla_force_host_platform_device_count=N before JAX starts"
            " gives N devices)"
            if have[0].platform == "cpu"
            else ""
        )
        raise ValueError(
            f"devices = {devices} but JAX sees {len(have)} {have[0].platform} device"
            f"{'s' if len(have) != 1 else ''}{hint}"
        )
    return Mesh(np.array(have[:devices]), (AXIS,))


def split(m: Mesh | None) -> bool:
    """Whether ``m`` splits anything (a mesh of two or more devices)."""
    return m is not None and m.size > 1


def padded(n: int, m: Mesh | None) -> int:
    """``n`` rounded up to a multiple of ``m``'s device count (``n`` for no mesh)."""
    g = 1 if m is None else m.size
    return -(-int(n) // g) * g


def row_spec(m: Mesh) -> NamedSharding:
    """Axis 0 split over the mesh, the other axes whole."""
    return NamedSharding(m, PartitionSpec(AXIS))


def replicated_spec(m: Mesh) -> NamedSharding:
    """The whole array on every device of the mesh."""
    return NamedSharding(m, PartitionSpec())


def _place(x, sharding: NamedSharding) -> jax.Array:
    # make_array_from_callback rather than device_put: every process of a multi-host run
    # holds the same host array and supplies only its own devices' slices of it.
    x = np.asarray(x)
    return jax.make_array_from_callback(x.shape, sharding, lambda index: x[index])


def rows(x, m: Mesh) -> jax.Array:
    """``x`` (R, ...) split along axis 0 over ``m`` (R a multiple of ``m.size``: pad first)."""
    x = np.asarray(x)
    if x.shape[0] % m.size:
        raise ValueError(f"{x.shape[0]} rows do not split over {m.size} devices: pad them first")
    return _place(x, row_spec(m))


def replicated(x, m: Mesh) -> jax.Array:
    """``x`` whole on every device of ``m``."""
    return _place(x, replicated_spec(m))


def rows_tree(tree, m: Mesh):
    """Every leaf of ``tree`` placed as ``rows``."""
    return jax.tree.map(lambda x: rows(x, m), tree)


def replicated_tree(tree, m: Mesh):
    """Every leaf of ``tree`` placed as ``replicated``."""
    return jax.tree.map(lambda x: replicated(x, m), tree)


def pad_rows(x: np.ndarray, n: int, fill=None) -> np.ndarray:
    """``x`` (R, ...) grown to ``n`` rows: copies of row 0, or ``fill`` where given."""
    x = np.asarray(x)
    extra = n - x.shape[0]
    if extra <= 0:
        return x
    tail = np.repeat(x[:1], extra, axis=0) if fill is None else np.full((extra, *x.shape[1:]),
                                                                         fill, x.dtype)  # fmt: skip
    return np.concatenate([x, tail])


def gathered(x) -> np.ndarray:
    """A result (a pytree's leaf) on this host as NumPy, whichever processes hold it."""
    if isinstance(x, jax.Array) and not x.is_fully_addressable:
        from jax.experimental import multihost_utils

        return np.asarray(multihost_utils.process_allgather(x, tiled=True))
    return np.asarray(jax.device_get(x))
