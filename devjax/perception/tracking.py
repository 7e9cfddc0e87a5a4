"""Object tracking across frames: per-object features kept in the same slot from frame to
frame, by nearest centre, with a memory for objects that are hidden for a while.

One frame at a time (``lax.scan`` over frames in the caller). K slots of 43 features each,
as ``features.image_features`` gives them (largest component first).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
from jax import Array

from devjax.perception.features import POSITION, VISIBILITY


def order_by_position(features: Array) -> Array:
    """(K, 43) the visible slots sorted by y (the camera's left to right, robot frame), then
    the empty ones: the order for the first frame of a scene."""
    key = jnp.where(features[:, VISIBILITY] > 0, features[:, 2], jnp.inf)
    return features[jnp.argsort(key)]


def track(features: Array, previous: Array, max_jump: float = 0.15) -> Array:
    """(K, 43) this frame's object features in the slots of the previous frame's objects.

    Greedy nearest-centre matching, slot by slot: slot k takes the unclaimed visible
    component nearest to the previous frame's slot-k centre, if within ``max_jump``; the
    components left over fill the empty slots in ``order_by_position`` order. An object that
    disappears (hidden by the hand, fallen) leaves its slot empty (visibility 0) until it
    reappears near where it was last seen; the caller keeps the last seen centres in
    ``previous`` for that (``remember``).

    Args:
      features: (K, 43) from ``image_features`` (largest first).
      previous: (K, 43) the previous frame's tracked features (or ``remember``-ed ones).
    """
    k = features.shape[0]
    free = features[:, VISIBILITY] > 0
    out = jnp.zeros_like(features)
    filled = jnp.zeros(k, bool)
    for slot in range(k):
        d = jnp.linalg.norm(features[:, POSITION] - previous[slot, POSITION], axis=1)
        d = jnp.where(free, d, jnp.inf)
        j = jnp.argmin(d)
        take = (previous[slot, VISIBILITY] > 0) & (d[j] < max_jump)
        out = out.at[slot].set(jnp.where(take, features[j], 0.0))
        filled = filled.at[slot].set(take)
        free = free & ~((jnp.arange(k) == j) & take)
    rest = order_by_position(jnp.where(free[:, None], features, 0.0))
    # The leftovers, in order, into the slots still empty (and not held by a hidden object).
    empty = ~filled & (previous[:, VISIBILITY] <= 0)
    rank = jnp.cumsum(empty) - 1
    n_rest = (rest[:, VISIBILITY] > 0).sum()
    use = empty & (rank < n_rest)
    return jnp.where(use[:, None], rest[jnp.clip(rank, 0, k - 1)], out)


def remember(tracked: Array, previous: Array) -> Array:
    """(K, 43) the memory for the next ``track``: this frame's features where an object is
    visible, else the last seen ones (so a hidden object keeps its slot)."""
    seen = tracked[:, VISIBILITY] > 0
    return jnp.where(seen[:, None], tracked, previous)


@partial(jax.jit, static_argnames=("max_jump",))
def track_frames(features: Array, max_jump: float = 0.15) -> Array:
    """(S, K, 43) the object features of S successive images, each object kept in one slot
    (``track``), the first image's objects ordered by ``order_by_position``.

    A slot whose object is hidden reads visibility 0 (and zero features) until the object
    reappears within ``max_jump`` of where it was last seen, which the scan remembers.
    Batch over sequences with ``jax.vmap``.

    Args:
      features: (S, K, 43) ``image_features`` of each image (largest first).
    """
    first = order_by_position(features[0])

    def step(memory, f):
        tracked = track(f, memory, max_jump)
        return remember(tracked, memory), tracked

    _, rest = jax.lax.scan(step, first, features[1:])
    return jnp.concatenate([first[None], rest])
