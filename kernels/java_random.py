"""java.util.Random, on the host: the draws Weka's clusterers make, replayed exactly.

Weka's XMeans seeds one ``java.util.Random(seed)`` and takes from it, in order, the start
instances (``Math.abs(nextInt()) % N``, one per start centre) and then, for every cluster
it splits, one ``nextDouble()`` per attribute (the random direction of the split). With
the same draws, ``kernels.xmeans_weka`` follows Weka's run step for step, which is how it
is tested against Weka itself (tests/test_xmeans_weka.py). The generator is the 48-bit
linear congruence of the Java specification (``java.util.Random``'s documentation gives
the constants and ``next``, ``nextInt`` and ``nextDouble`` in terms of it).

This runs in Python integers on the host: a Weka run needs a few thousand draws.
"""

from __future__ import annotations

import numpy as np

_MULTIPLIER = 0x5DEECE66D
_ADDEND = 0xB
_MASK = (1 << 48) - 1


class JavaRandom:
    """``java.util.Random`` with the calls Weka's XMeans makes.

    Args:
      seed: the ``long`` seed (as ``new Random(seed)``).
    """

    def __init__(self, seed: int):
        self._state = (int(seed) ^ _MULTIPLIER) & _MASK

    def _next(self, bits: int) -> int:
        self._state = (self._state * _MULTIPLIER + _ADDEND) & _MASK
        value = self._state >> (48 - bits)
        # Java's int is 32-bit signed: the top bit of a 32-bit draw is the sign.
        return value - (1 << 32) if bits == 32 and value >= 1 << 31 else value

    def next_int(self) -> int:
        """``nextInt()``: a signed 32-bit integer."""
        return self._next(32)

    def next_double(self) -> float:
        """``nextDouble()``: a double in [0, 1) from 53 random bits."""
        return ((self._next(26) << 27) + self._next(27)) * 2.0**-53


def weka_xmeans_draws(seed: int, n: int, n_start: int, n_vectors: int, dim: int):
    """The draws of one Weka XMeans run, in the order it takes them.

    Args:
      seed: Weka's ``-S`` (XMeans' default is 10).
      n: instances; n_start: start centres (``-L``); n_vectors: split directions to draw
        (at most ``-I`` x ``-H`` are used); dim: attributes.
    Returns:
      start (n_start,) int32 instance indices, stream (n_vectors, dim) float64 uniforms: row
      j is the direction of the j-th split Weka prepares.
    """
    rng = JavaRandom(seed)
    # (Java's Math.abs(Integer.MIN_VALUE) stays negative, and Weka would fail on that
    # index; that one draw in 2**32 is not replayed.)
    start = np.array([abs(rng.next_int()) % n for _ in range(n_start)], np.int32)
    stream = np.array(
        [[rng.next_double() for _ in range(dim)] for _ in range(n_vectors)], np.float64
    ).reshape(n_vectors, dim)
    return start, stream
