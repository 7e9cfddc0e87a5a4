"""Tactile encodings and the contact pattern a swipe produced.

Raw tactile: (T, 2) bool, channel 0 palm, 1 fingers (thumb included), one sample per control
step. Compact tactile (paper Section III-A.1): per channel, the run-lengths of alternating
off / on segments, starting with an off run (length 0 if the channel starts on), so each
channel sums to T. It is padded with zeros to ``2 * pairs`` values per channel; a channel with
more than ``pairs`` off/on pairs has its surplus runs added to its last pair, which keeps
the sum at T.
"""

from __future__ import annotations

import enum

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

PALM, FINGER = 0, 1
DEFAULT_PAIRS = 4


class Pattern(enum.IntEnum):
    """The four tactile patterns of the paper (Stage I's ground truth, decided from physics)."""

    NO_TOUCH = 0
    PUSH = 1
    GRASP = 2
    RELEASE = 3


def run_lengths(channel: Array, pairs: int = DEFAULT_PAIRS) -> Array:
    """Compact encoding of one channel.

    Args:
      channel: (T,) bool.
      pairs: off/on pairs kept.

    Returns:
      (2 * pairs,) int32: off, on, off, on, ... durations in samples, summing to T.
    """
    b = channel.astype(jnp.int32)
    changes = jnp.concatenate([b[:1], jnp.abs(jnp.diff(b))])
    segment = jnp.cumsum(changes)  # 0 for the first off run, 1 for the first on run, ...
    last_pair = 2 * pairs - 2
    slot = jnp.where(segment < last_pair, segment, last_pair + segment % 2)
    return jax.ops.segment_sum(jnp.ones_like(b), slot, num_segments=2 * pairs)


def compact(tactile: Array, pairs: int = DEFAULT_PAIRS) -> Array:
    """Compact encoding of a raw tactile trajectory.

    Args:
      tactile: (T, 2) bool.

    Returns:
      (4 * pairs,) int32: the palm's run-lengths, then the fingers'.
    """
    return jnp.concatenate(
        [run_lengths(tactile[:, PALM], pairs), run_lengths(tactile[:, FINGER], pairs)]
    )


compact_batch = jax.jit(jax.vmap(compact, in_axes=(0, None)), static_argnums=1)


def contact_pattern(tactile: np.ndarray, tail: int = 5) -> np.ndarray:
    """The pattern each swipe produced, from its tactile trajectory.

    A palm contact fires the grasp reflex, so: no contact at all is NO_TOUCH; finger contact
    without any palm contact is PUSH; a palm contact whose palm and finger contact both last
    into the final ``tail`` samples is GRASP (the object is held to the end); any other palm
    contact is RELEASE (the hand opened, or the object slipped out).

    Args:
      tactile: (N, T, 2) or (T, 2) bool.

    Returns:
      (N,) or () int32 Pattern values.
    """
    t = np.asarray(tactile, bool)
    palm_any = t[..., PALM].any(axis=-1)
    finger_any = t[..., FINGER].any(axis=-1)
    held = t[..., -tail:, PALM].any(axis=-1) & t[..., -tail:, FINGER].any(axis=-1)
    out = np.where(
        palm_any,
        np.where(held, Pattern.GRASP, Pattern.RELEASE),
        np.where(finger_any, Pattern.PUSH, Pattern.NO_TOUCH),
    )
    return out.astype(np.int32)
