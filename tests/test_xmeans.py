"""k-means against scikit-learn, X-means against a NumPy reference and on blobs of known k,
degenerate data, determinism and compile-once."""

import jax
import numpy as np
import pytest
import xmeans_reference as ref
from sklearn.cluster import KMeans
from sklearn.datasets import make_blobs

from kernels.kmeans import kmeans
from kernels.xmeans import bic_score, xmeans

INERTIA_RTOL = 0.01  # the bound against scikit-learn's KMeans


@pytest.mark.parametrize(
    "n,d,k,std",
    [(500, 2, 5, 1.0), (2000, 16, 8, 3.0), (1000, 50, 3, 8.0), (300, 1, 4, 0.5), (800, 8, 10, 5.0)],
)
def test_kmeans_inertia_matches_sklearn(n, d, k, std):
    X, _ = make_blobs(n, d, centers=k, cluster_std=std, random_state=n + d)
    X = X.astype(np.float32)
    ours = float(kmeans(X, k, jax.random.key(0), n_init=10).inertia)
    theirs = KMeans(k, n_init=10, random_state=0).fit(X).inertia_
    assert ours <= theirs * (1 + INERTIA_RTOL)


def test_kmeans_uniform_data_and_more_clusters_than_points():
    X = np.random.default_rng(0).uniform(size=(5, 3)).astype(np.float32)
    r = kmeans(X, 8, jax.random.key(1))
    assert np.isfinite(np.asarray(r.centers)).all()
    assert float(r.inertia) == pytest.approx(0.0, abs=1e-6)  # every point its own centre


def _separated_blobs(k, d, n_per, seed, sep=12.0):
    """Blobs of unit variance whose centres are at least ``sep`` apart (well separated)."""
    rng = np.random.default_rng(seed)
    centers = []
    while len(centers) < k:
        c = rng.uniform(-1, 1, d) * sep * max(k, 2) ** (1 / min(d, 3))
        if all(np.linalg.norm(c - o) >= sep for o in centers):
            centers.append(c)
    centers = np.array(centers)
    y = np.repeat(np.arange(k), n_per)
    return (centers[y] + rng.normal(size=(len(y), d))).astype(np.float32), y


def test_xmeans_agrees_with_the_numpy_reference():
    for seed, (k, d) in enumerate([(3, 2), (5, 8), (4, 30)]):
        X, _ = _separated_blobs(k, d, 60, seed)
        key = jax.random.key(seed)
        got = xmeans(X, key, kmax=8)
        c_ref, a_ref, l_ref = ref.xmeans(X, key, kmax=8)
        assert int(got.n_clusters) == int(a_ref.sum())
        np.testing.assert_array_equal(np.asarray(got.active), a_ref)
        np.testing.assert_array_equal(np.asarray(got.labels), l_ref)
        np.testing.assert_allclose(np.asarray(got.centers)[a_ref], c_ref[a_ref], atol=1e-4)


@pytest.fixture(scope="module")
def blob_cases():
    cases = []
    for k in (2, 3, 5, 8, 12, 15):
        for d in (2, 16, 400):
            cases.append((k, d, *_separated_blobs(k, d, 40, 100 * k + d)))
    return cases


def test_xmeans_finds_k_on_well_separated_blobs(blob_cases):
    # The cases of one dimension run as one vmapped call, each padded to the largest with
    # points of weight 0 (which change no sum, count or draw): one compile per dimension
    # instead of one per case, and the same labels as the unpadded calls.
    found = {}
    for d in sorted({d for _, d, _, _ in blob_cases}):
        group = [(k, X) for k, dd, X, _ in blob_cases if dd == d]
        n = max(len(X) for _, X in group)
        Xs = np.stack([np.r_[X, np.zeros((n - len(X), d), np.float32)] for _, X in group])
        Ws = np.stack([np.arange(n) < len(X) for _, X in group]).astype(np.float32)
        out = jax.vmap(lambda X, w: xmeans(X, jax.random.key(0), kmax=20, weights=w))(Xs, Ws)
        found.update({(k, d): int(c) for (k, _), c in zip(group, out.n_clusters, strict=True)})
    misses = {case: got for case, got in found.items() if got != case[0]}
    assert len(misses) <= 0.1 * len(found), misses


def test_degenerate_data_give_finite_results():
    rng = np.random.default_rng(0)
    cases = {
        "duplicates": np.repeat(rng.normal(size=(4, 3)), 10, axis=0),
        "constant": np.ones((30, 2)),
        "n_below_kmax": rng.normal(size=(5, 2)),
        "d_is_1": np.r_[rng.normal(size=(40, 1)), rng.normal(size=(40, 1)) + 20],
        "zero_variance_cluster": np.r_[np.zeros((20, 2)), rng.normal(size=(20, 2)) + 10],
    }
    for name, X in cases.items():
        r = xmeans(X.astype(np.float32), jax.random.key(0), kmax=10)
        # (score may be -inf: the BIC of constant data is undefined, and says so)
        for field, leaf in r._asdict().items():
            if field != "score":
                assert np.isfinite(np.asarray(leaf, np.float64)).all(), name
        assert 1 <= int(r.n_clusters) <= 10, name
    assert int(xmeans(cases["constant"].astype(np.float32), jax.random.key(0)).n_clusters) == 1
    assert int(xmeans(cases["d_is_1"].astype(np.float32), jax.random.key(0)).n_clusters) == 2


def test_same_key_same_result_and_no_recompile():
    X, _ = _separated_blobs(4, 5, 50, 7)
    a = xmeans(X, jax.random.key(3), kmax=12)
    before = xmeans.__wrapped__._cache_size()
    b = xmeans(X + 0.0, jax.random.key(3), kmax=12)
    c = xmeans(X * 2.0, jax.random.key(4), kmax=12)
    assert xmeans.__wrapped__._cache_size() == before
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert int(c.n_clusters) == 4


def test_xmeans_runs_under_vmap_over_seeds():
    X, _ = _separated_blobs(3, 4, 50, 9)
    keys = jax.random.split(jax.random.key(0), 4)
    out = jax.vmap(lambda k: xmeans(X, k, kmax=8))(keys)
    assert out.n_clusters.tolist() == [3, 3, 3, 3]


def test_bic_prefers_two_clusters_for_two_blobs():
    X, y = _separated_blobs(2, 3, 100, 1)
    c = np.stack([X[y == j].mean(0) for j in range(2)])
    sse2 = np.array([((X[y == j] - c[j]) ** 2).sum() for j in range(2)])
    sse1 = ((X - X.mean(0)) ** 2).sum()
    assert bic_score(sse2, np.array([100.0, 100.0]), 3) > bic_score(
        np.array([sse1]), np.array([200.0]), 3
    )


def test_nan_inf_bad_shapes_and_weights_are_value_errors():
    X = np.ones((10, 2), np.float32)
    for bad in (np.nan, np.inf):
        Y = X.copy()
        Y[4, 0] = bad
        with pytest.raises(ValueError, match="NaN or inf"):
            xmeans(Y, jax.random.key(0))
        with pytest.raises(ValueError, match="NaN or inf"):
            kmeans(Y, 2, jax.random.key(0))
    with pytest.raises(ValueError, match="shape"):
        xmeans(np.ones(10), jax.random.key(0))
    with pytest.raises(ValueError, match="weights"):
        xmeans(X, jax.random.key(0), weights=-np.ones(10))
    with pytest.raises(ValueError, match="weights must have shape"):
        kmeans(X, 2, jax.random.key(0), weights=np.ones(3))


def test_bad_criterion_and_k_range():
    X = np.zeros((10, 2), np.float32)
    with pytest.raises(ValueError, match="criterion"):
        xmeans(X, jax.random.key(0), criterion="aic")
    with pytest.raises(ValueError, match="kmin"):
        xmeans(X, jax.random.key(0), kmin=5, kmax=3)
