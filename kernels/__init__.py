"""Pure JAX numerics for devjax (no MuJoCo import): trajectories, clustering, kernel machines.

Every function here works on one world or one dataset; batch with ``jax.vmap`` in the caller.
"""

from kernels.minjerk import minjerk, minjerk_via

__all__ = ["minjerk", "minjerk_via"]
