import jax
import jax.numpy as jnp
import numpy as np

from kernels import minjerk, minjerk_via


def _reference(p0, p1, u):
    u = np.clip(u, 0, 1)
    return p0 + (p1 - p0) * (10 * u**3 - 15 * u**4 + 6 * u**5)[:, None]


def test_minjerk_matches_closed_form_and_rests_at_ends():
    rng = np.random.default_rng(0)
    p0, p1 = rng.normal(size=3), rng.normal(size=3)
    u = np.linspace(-0.1, 1.1, 121)
    got = np.asarray(jax.vmap(lambda s: minjerk(jnp.asarray(p0), jnp.asarray(p1), s))(u))
    np.testing.assert_allclose(got, _reference(p0, p1, u), atol=1e-6)
    speed = jax.vmap(jax.jacfwd(lambda s: minjerk(jnp.asarray(p0), jnp.asarray(p1), s)))
    np.testing.assert_allclose(np.asarray(speed(jnp.array([0.0, 1.0]))), 0.0, atol=1e-6)


def test_via_point_is_reached_at_half_time():
    rng = np.random.default_rng(1)
    a, v, b = (jnp.asarray(rng.normal(size=3), jnp.float32) for _ in range(3))
    np.testing.assert_allclose(minjerk_via(a, v, b, 0.0), a, atol=1e-6)
    np.testing.assert_allclose(minjerk_via(a, v, b, 0.5), v, atol=1e-6)
    np.testing.assert_allclose(minjerk_via(a, v, b, 1.0), b, atol=1e-6)
    # the second half is the segment v -> b
    np.testing.assert_allclose(minjerk_via(a, v, b, 0.75), minjerk(v, b, 0.5), atol=1e-6)
