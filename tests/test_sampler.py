import jax
import numpy as np
import pytest

from devjax.world import Stage1Sampler, sample_stage1


def test_stage1_sampler_follows_eq1():
    params, placement = sample_stage1(jax.random.key(3), 256)
    np.testing.assert_allclose(params.init, np.tile([-0.10, -0.10, 0.05], (256, 1)), atol=1e-7)
    assert (np.abs(params.target) < 0.10).all()  # eq. (1): |dx|, |dy|, dz < 10 cm
    mirrored = np.isclose(params.end[:, 0], 0.10)
    assert (mirrored | np.isclose(params.end[:, 0], -0.10)).all()
    np.testing.assert_allclose(params.end[:, 1:], params.init[:, 1:])
    assert 0.35 < mirrored.mean() < 0.65
    assert (params.close == -1).all() and (params.open == -1).all()
    assert (np.abs(placement[:, 0]) <= 0.10).all() and (np.abs(placement[:, 1]) <= 0.05).all()
    # every octant of target signs is used (either sign allowed)
    octants = {tuple(s) for s in np.sign(params.target).astype(int)}
    assert len(octants) == 8


def test_64_swipes_visit_each_grid_cell_once():
    s = Stage1Sampler()
    params, _ = sample_stage1(jax.random.key(0), 64, s)
    cells = np.floor((params.target + 0.08) / s.cell).astype(int)
    assert len({tuple(c) for c in cells}) == 64


def test_sampler_is_deterministic_per_key():
    a, pa = sample_stage1(jax.random.key(5), 40)
    b, pb = sample_stage1(jax.random.key(5), 40)
    c, _ = sample_stage1(jax.random.key(6), 40)
    np.testing.assert_array_equal(a.target, b.target)
    np.testing.assert_array_equal(pa, pb)
    assert not np.array_equal(a.target, c.target)


@pytest.mark.parametrize("n", [0, -3])
def test_bad_n(n):
    with pytest.raises(ValueError, match="n must be a positive integer"):
        sample_stage1(jax.random.key(0), n)
