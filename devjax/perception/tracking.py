"""Object tracking across frames: per-object features kept in the same slot from frame to
frame, by nearest centres, with a memory for objects that are hidden for a while.

One frame at a time (``lax.scan`` over frames in the caller), by a joint assignment. K
slots of 43 features each, as ``features.image_features`` gives them (largest first).
"""

from __future__ import annotations

import itertools
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from devjax.perception.features import POSITION, VISIBILITY


def order_by_position(features: Array) -> Array:
    """(K, 43) the visible slots sorted by y (the camera's left to right, robot frame), then
    the empty ones: the order for the first frame of a scene."""
    key = jnp.where(features[:, VISIBILITY] > 0, features[:, 2], jnp.inf)
    return features[jnp.argsort(key)]


def _permutations(k: int) -> np.ndarray:
    """(k!, k) every assignment of k components to k slots."""
    return np.array(list(itertools.permutations(range(k))), np.int32)


def track(features: Array, previous: Array, max_jump: float = 0.15) -> Array:
    """(K, 43) this frame's object features in the slots of the previous frame's objects.

    One joint assignment of this frame's components to the known slots (those whose object
    was seen before, hidden ones at their last seen centre): the most pairs within
    ``max_jump``, and of those the least total distance, over every assignment (K! of
    them: 24 for the default four slots). Slot by slot nearest-first would let an object
    that was hidden (behind or merged with another, whose component then sat between the
    two) take the other's component when they part; jointly, each takes its own. The
    components left over fill the empty slots (never seen) in ``order_by_position`` order.
    An object that disappears (hidden by the hand, fallen) leaves its slot empty
    (visibility 0) until it reappears near where it was last seen; the caller keeps the
    last seen centres in ``previous`` for that (``remember``).

    Args:
      features: (K, 43) from ``image_features`` (largest first).
      previous: (K, 43) the previous frame's tracked features (or ``remember``-ed ones).
    """
    k = features.shape[0]
    visible = features[:, VISIBILITY] > 0
    known = previous[:, VISIBILITY] > 0
    d = jnp.linalg.norm(previous[:, None, POSITION] - features[None, :, POSITION], axis=2)
    ok = known[:, None] & visible[None, :] & (d < max_jump)  # (slot, component)
    perms = jnp.asarray(_permutations(k))  # (P, K): slot s gets component perms[p, s]
    rows = jnp.arange(k)
    pair_ok = ok[rows, perms]  # (P, K)
    # Each pair counts -1 (more pairs first), plus its distance in units of the largest
    # sum of distances (fewer metres among equally many pairs).
    score = jnp.where(pair_ok, d[rows, perms] / (k * max_jump + 1e-9) - 1.0, 0.0).sum(1)
    best = perms[jnp.argmin(score)]
    take = pair_ok[jnp.argmin(score)]
    out = jnp.where(take[:, None], features[best], 0.0)
    claimed = jnp.zeros(k, bool).at[best].max(take)
    free = visible & ~claimed
    rest = order_by_position(jnp.where(free[:, None], features, 0.0))
    # The leftovers, in order, into the slots still empty (and not held by a hidden object).
    empty = ~take & ~known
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
