"""DTW against a NumPy double loop; the band; k-medoids and the silhouette choice of k."""

import jax
import numpy as np
import pytest
from sklearn.metrics import silhouette_score

from kernels.dtw import dtw_cluster, dtw_distance, dtw_matrix, silhouette

DTW_ATOL = 1e-4  # float32 accumulation over a few hundred cells


def _reference(a, b, band=None):
    a, b = a.reshape(len(a), -1), b.reshape(len(b), -1)
    t, u = len(a), len(b)
    R = np.full((t + 1, u + 1), np.inf)
    R[0, 0] = 0.0
    for i in range(t):
        for j in range(u):
            if band is not None and abs(i - j * (t - 1) / max(u - 1, 1)) > band:
                continue
            R[i + 1, j + 1] = ((a[i] - b[j]) ** 2).sum() + min(R[i, j + 1], R[i + 1, j], R[i, j])
    return np.sqrt(R[t, u])


@pytest.mark.parametrize(
    "t,u,c,band",
    [(10, 10, 1, None), (20, 13, 2, None), (30, 30, 2, 3), (7, 15, 1, 2), (1, 5, 1, None)],
)
def test_dtw_matches_the_double_loop(t, u, c, band):
    rng = np.random.default_rng(t * u)
    a, b = rng.normal(size=(t, c)), rng.normal(size=(u, c))
    assert float(dtw_distance(a, b, band)) == pytest.approx(_reference(a, b, band), abs=DTW_ATOL)


def test_dtw_of_a_time_shift_is_small_and_the_band_limits_warping():
    x = np.zeros(60)
    x[20:30] = 1.0
    y = np.roll(x, 8)
    assert float(dtw_distance(x, y)) == pytest.approx(0.0, abs=1e-6)  # warping absorbs it
    assert float(dtw_distance(x, y, band=2)) > 1.0  # a narrow band does not


def test_matrix_is_symmetric_with_zero_diagonal():
    X = np.random.default_rng(0).integers(0, 2, size=(9, 40, 2)).astype(np.float32)
    D = np.asarray(dtw_matrix(X, band=5, block=4))
    np.testing.assert_allclose(D, D.T, atol=1e-5)
    np.testing.assert_allclose(np.diag(D), 0.0, atol=1e-6)
    assert D[2, 7] == pytest.approx(_reference(X[2], X[7], 5), abs=DTW_ATOL)


def test_the_default_block_bounds_memory_and_gives_the_same_matrix():
    from kernels.dtw import MEMORY_PER_BLOCK, dtw_block

    # Stage I's DTW subsample: 512 x 512 pairs of 200-step trajectories.
    rows = dtw_block(512, 512, 200, 200)
    assert 1 <= rows < 256 and rows * 512 * 200 * 200 * 4 <= MEMORY_PER_BLOCK
    assert dtw_block(3, 3, 10, 10) == 3  # small problems in one block
    assert dtw_block(5, 10**6, 10**3, 10**3) == 1  # never below one row
    X = np.random.default_rng(2).integers(0, 2, size=(7, 30, 2)).astype(np.float32)
    np.testing.assert_allclose(np.asarray(dtw_matrix(X)), np.asarray(dtw_matrix(X, block=3)),
                               atol=1e-6)  # fmt: skip


def test_silhouette_matches_sklearn():
    rng = np.random.default_rng(1)
    P = np.r_[rng.normal(size=(15, 2)), rng.normal(size=(15, 2)) + 4]
    D = np.linalg.norm(P[:, None] - P[None], axis=-1).astype(np.float32)
    labels = np.r_[np.zeros(15, int), np.ones(15, int)]
    labels[0] = 1
    ref = silhouette_score(D, labels, metric="precomputed")
    assert float(silhouette(D, labels, 2)) == pytest.approx(ref, abs=1e-5)


def test_dtw_clustering_recovers_three_kinds_of_tactile_trajectory():
    """Bits off / on early / on late, with random onsets: three clusters."""
    rng = np.random.default_rng(2)
    seqs, truth = [], []
    for kind in range(3):
        for _ in range(8):
            s = np.zeros((50, 2), np.float32)
            if kind == 1:
                on = rng.integers(5, 15)
                s[on : on + 10, 0] = 1
            if kind == 2:
                on = rng.integers(25, 35)
                s[on:, :] = 1
            seqs.append(s)
            truth.append(kind)
    D = dtw_matrix(np.stack(seqs), band=10)
    r = dtw_cluster(D, jax.random.key(0), kmax=6)
    assert int(r.k) == 3
    labels, truth = np.asarray(r.labels), np.asarray(truth)
    for kind in range(3):  # each true group lands in one cluster
        assert len(set(labels[truth == kind])) == 1


def test_kmax_below_two_is_an_error():
    with pytest.raises(ValueError, match="kmax"):
        dtw_cluster(np.zeros((3, 3)), jax.random.key(0), kmax=1)
