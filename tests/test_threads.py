"""stages/threads.py: independent jitted calls in threads give what a loop gives, in order,
and an error in one is raised, not lost."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from devjax.stages.threads import map_in_threads


def test_calls_in_threads_give_the_loops_results_in_order():
    @jax.jit
    def f(x):
        return jnp.cumsum(jnp.sin(x) * 3.0) / (1.0 + x.shape[0])

    xs = [np.random.default_rng(n).normal(size=n).astype(np.float32) for n in (5, 17, 9, 33)]
    want = [np.asarray(f(x)) for x in xs]
    f.clear_cache()  # each shape compiles again, now in the threads
    got = map_in_threads([lambda x=x: np.asarray(f(x)) for x in xs], workers=3)
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)  # bit for bit


def test_an_error_in_one_call_is_raised():
    def bad():
        raise ValueError("the third call's own message")

    with pytest.raises(ValueError, match="the third call's own message"):
        map_in_threads([lambda: 1, lambda: 2, bad, lambda: 4], workers=2)


def test_one_worker_is_a_plain_loop():
    order = []
    map_in_threads([lambda i=i: order.append(i) for i in range(5)], workers=1)
    assert order == [0, 1, 2, 3, 4]
