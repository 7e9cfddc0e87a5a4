"""X-means against pyclustering (C++ core) on Stage I's degenerate data: the compact tactile
vectors of the paper configuration, ten seeds (tests/data/compact_paper_seeds.npz: about
83 vectors of 16 run-lengths each, half of them duplicates).

On these vectors our BIC and pyclustering's disagree by a factor of about three in k. The
cause is the criterion, not the search: pyclustering subtracts the BIC penalty once per
cluster (kernels/xmeans.py, ``bic_pyclustering``), so a split pays three times what the BIC
asks. With that criterion our X-means finds, on average over the ten seeds and three start
seeds each, the k pyclustering finds (docs/stage1-findings.md). Per seed both spread widely
over their own start seeds (pyclustering 4 to 11 on seed 0), so the comparison is of the
means.
"""

import warnings
from pathlib import Path

import jax
import numpy as np
import pytest

from kernels.xmeans import xmeans

DATA = Path(__file__).resolve().parent / "data" / "compact_paper_seeds.npz"
SEEDS, STARTS = 10, 3
K_MEAN_TOL = 1.0  # mean k over seeds and starts, ours against pyclustering's


@pytest.fixture(scope="module")
def vectors():
    with np.load(DATA) as z:
        return [z[f"seed{s}_compact"].astype(np.float32) for s in range(SEEDS)]


PADDED = 96  # every seed's vectors padded to one shape (weight 0): one compile, same k


def _ours(X, criterion, **kw):
    n = len(X)
    Xp = np.concatenate([X, np.repeat(X[:1], PADDED - n, axis=0)])
    w = np.r_[np.ones(n), np.zeros(PADDED - n)].astype(np.float32)
    return [int(xmeans(Xp, jax.random.key(s), kmax=20, criterion=criterion, weights=w,
                       **kw).n_clusters) for s in range(STARTS)]  # fmt: skip


def _pyclustering(X):
    np.warnings = warnings  # pyclustering 0.10 calls np.warnings, gone in numpy 2
    from pyclustering.cluster.center_initializer import kmeans_plusplus_initializer
    from pyclustering.cluster.xmeans import xmeans as pc_xmeans

    ks = []
    for s in range(STARTS):
        init = kmeans_plusplus_initializer(X.tolist(), 2, random_state=s).initialize()
        model = pc_xmeans(X.tolist(), init, kmax=20, ccore=True, random_state=s)
        model.process()
        ks.append(len(model.get_clusters()))
    return ks


def test_the_data_is_degenerate(vectors):
    # The test would prove little on clean data: most vectors repeat another.
    for X in vectors:
        assert len(np.unique(X, axis=0)) < 0.7 * len(X) and len(X) <= PADDED


def test_the_criterion_is_what_separates_the_two(vectors):
    """On seed 0, the BIC splits to the cap; pyclustering's penalty stops far below it."""
    X = vectors[0]
    assert min(_ours(X, "bic")) >= 15
    assert max(_ours(X, "bic_pyclustering", full_search=False)) <= 10


def test_with_pyclustering_s_criterion_the_mean_k_matches_pyclustering(vectors):
    pytest.importorskip("pyclustering")
    theirs = [k for X in vectors for k in _pyclustering(X)]
    ours = [k for X in vectors for k in _ours(X, "bic_pyclustering", full_search=False)]
    assert abs(np.mean(ours) - np.mean(theirs)) <= K_MEAN_TOL, (ours, theirs)
    textbook = [k for X in vectors[:3] for k in _ours(X, "bic")]
    assert np.mean(textbook) > np.mean(theirs) + 5  # the BIC proper does not


def test_pyclustering_criterion_still_finds_well_separated_blobs():
    rng = np.random.default_rng(0)
    centers = rng.normal(size=(6, 8)) * 20
    y = rng.integers(0, 6, 600)
    X = (centers[y] + rng.normal(size=(600, 8))).astype(np.float32)
    for criterion in ("bic", "bic_pyclustering"):
        ks = [int(xmeans(X, jax.random.key(s), kmax=20, criterion=criterion).n_clusters)
              for s in range(STARTS)]  # fmt: skip
        assert ks == [6] * STARTS, criterion
