"""Minimum-jerk interpolation (Flash & Hogan, 1985).

The swipe's path is built from these: a point-to-point minimum-jerk segment has zero
velocity and acceleration at both ends, s(u) = 10 u^3 - 15 u^4 + 6 u^5 for u in [0, 1].
"""

import jax.numpy as jnp
from jax import Array


def _profile(u: Array) -> Array:
    u = jnp.clip(u, 0.0, 1.0)
    return u**3 * (10.0 + u * (-15.0 + 6.0 * u))


def minjerk(p0: Array, p1: Array, u: Array) -> Array:
    """Point on the minimum-jerk segment p0 -> p1 at phase u.

    Args:
      p0, p1: start and end points, (..., 3).
      u: phase in [0, 1] (clipped), broadcastable against p0[..., 0].

    Returns:
      The point, broadcast shape of p0 and u[..., None].
    """
    s = _profile(jnp.asarray(u))[..., None]
    return p0 + (p1 - p0) * s


def minjerk_via(p0: Array, via: Array, p1: Array, u: Array) -> Array:
    """Two minimum-jerk segments p0 -> via -> p1, each taking half of the phase.

    The hand comes to rest at ``via`` at u = 0.5 (the swipe's target is reached at
    the middle of the 4 s action, a moment the grasp reflex and hand opening are timed
    against). u is the trajectory fraction in [0, 1].

    Args:
      p0, via, p1: points, (..., 3).
      u: trajectory fraction in [0, 1], broadcastable against p0[..., 0].

    Returns:
      The point, (..., 3).
    """
    u = jnp.asarray(u)
    first = minjerk(p0, via, 2.0 * u)
    second = minjerk(via, p1, 2.0 * u - 1.0)
    return jnp.where((u < 0.5)[..., None], first, second)
