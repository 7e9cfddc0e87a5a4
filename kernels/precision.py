"""Matrix products at full float32 precision, on every device.

JAX's default precision for a float32 matmul is the device's fastest: on NVIDIA GPUs from
Ampere on (A100, H100, H200) that is TensorFloat-32, which rounds the inputs to a 10-bit
mantissa (about 3 decimal digits). The kernels here need more than that: squared distances
by the expansion |x|^2 - 2 x.c + |c|^2 cancel digits (at D = 400 the TF32 error in x.c is
larger than the distances between nearby centres), X-means compares likelihoods summed
from them, and SMO steps on kernel values: with TF32, X-means found the wrong number of
clusters on a card where the CPU found the right one (docs/measured-choices.md,
"Kernels"). So every product in ``kernels/`` goes through ``matmul``, which asks for true float32
(``Precision.HIGHEST``: several TF32 passes or plain float32 FMA on a GPU; a no-op on a
CPU, which has no reduced mode).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array

PRECISION = jax.lax.Precision.HIGHEST


def matmul(a: Array, b: Array) -> Array:
    """``a @ b`` (any shapes ``jnp.matmul`` takes) at full float32 precision."""
    return jnp.matmul(a, b, precision=PRECISION)
