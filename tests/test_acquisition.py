"""kernels/acquisition.py against NumPy references: the scores, the bootstrap committee's
counts and the greedy diverse batch (a plain NumPy loop of the same rule)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kernels.acquisition import (
    bootstrap_counts,
    committee_spread,
    learning_progress,
    margin_uncertainty,
    select_diverse,
    vote_disagreement,
)

TOL = 1e-6  # float32 arithmetic against float64 references


def test_margin_and_vote_disagreement_match_numpy():
    rng = np.random.default_rng(0)
    f = rng.normal(size=50).astype(np.float32)
    np.testing.assert_allclose(margin_uncertainty(jnp.asarray(f)), -np.abs(f), atol=TOL)
    votes = rng.random((7, 50)) < rng.random(50)
    p = votes.mean(0)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -np.nan_to_num(p * np.log2(p)) - np.nan_to_num((1 - p) * np.log2(1 - p))
    got = np.asarray(vote_disagreement(jnp.asarray(votes)))
    np.testing.assert_allclose(got, h, atol=1e-5)
    assert got[p == 0].tolist() == [0.0] * int((p == 0).sum())  # unanimity scores 0, not nan
    assert np.asarray(vote_disagreement(jnp.asarray([[True], [False]])))[0] == pytest.approx(1.0)


def test_committee_spread_matches_numpy():
    rng = np.random.default_rng(1)
    pred = rng.normal(size=(5, 40, 4)).astype(np.float32)
    w = np.array([0.0, 1.0, 1.0, 1.0], np.float32)
    want = np.sqrt((pred.astype(np.float64).var(0) * w).sum(1) / w.sum())
    np.testing.assert_allclose(committee_spread(jnp.asarray(pred), jnp.asarray(w)), want,
                               rtol=1e-5)  # fmt: skip
    flat = np.asarray(committee_spread(jnp.asarray(pred[..., 1])))
    np.testing.assert_allclose(flat, pred[..., 1].astype(np.float64).std(0), rtol=1e-5)


def test_learning_progress_is_the_drop_over_the_windows():
    errors = np.array([[5.0, 1.0], [4.0, 1.0], [3.0, 1.1], [2.0, 0.9], [1.5, 1.0]], np.float32)
    got = np.asarray(learning_progress(jnp.asarray(errors), 2))
    np.testing.assert_allclose(got, errors[1:3].mean(0) - errors[3:5].mean(0), atol=TOL)
    assert got[0] > 1.0 and abs(got[1]) < 0.2  # the first arm improves, the second is flat
    with pytest.raises(ValueError, match="needs 6 rounds"):
        learning_progress(jnp.asarray(errors), 3)
    with pytest.raises(ValueError, match="window must be >= 1"):
        learning_progress(jnp.asarray(errors), 0)


def test_bootstrap_counts_resample_the_valid_rows():
    valid = np.random.default_rng(2).random(60) < 0.7
    counts = np.asarray(bootstrap_counts(jax.random.key(3), jnp.asarray(valid), 8))
    assert counts.shape == (8, 60) and counts.dtype == np.int32
    assert (counts.sum(1) == valid.sum()).all()  # as many draws as valid rows, each member
    assert (counts[:, ~valid] == 0).all()
    assert len({c.tobytes() for c in counts}) == 8  # the members differ
    left_out = (counts[:, valid] == 0).mean()  # about 1/e of the rows each member leaves out
    assert 0.25 < left_out < 0.47
    again = np.asarray(bootstrap_counts(jax.random.key(3), jnp.asarray(valid), 8))
    np.testing.assert_array_equal(counts, again)


def _greedy_numpy(scores, X, b, weight, radius, valid):
    """The selection rule of select_diverse, one pick at a time, in float64."""
    free, nearest, picks = valid.copy(), np.full(len(scores), radius), []
    for _ in range(b):
        if not free.any():
            picks.append(-1)
            continue
        u = np.where(free, scores + weight / radius * nearest, -np.inf)
        i = int(np.argmax(u))
        picks.append(i)
        free[i] = False
        nearest = np.minimum(nearest, np.linalg.norm(X - X[i], axis=1))
    return np.array(picks)


@pytest.mark.parametrize("weight", [0.0, 0.5, 3.0])
def test_select_diverse_matches_the_greedy_rule(weight):
    rng = np.random.default_rng(4)
    X = rng.normal(size=(300, 6)).astype(np.float32)
    scores = rng.random(300).astype(np.float32)
    valid = rng.random(300) < 0.8
    picks, ok = select_diverse(jnp.asarray(scores), jnp.asarray(X), 25, weight=weight,
                               radius=2.0, valid=jnp.asarray(valid))  # fmt: skip
    want = _greedy_numpy(scores.astype(np.float64), X.astype(np.float64), 25, weight, 2.0, valid)
    np.testing.assert_array_equal(np.asarray(picks), want)
    assert np.asarray(ok).all() and valid[np.asarray(picks)].all()
    assert len(set(np.asarray(picks).tolist())) == 25  # no candidate twice
    if weight == 0.0:  # the plain top B
        top = np.argsort(-np.where(valid, scores, -np.inf), kind="stable")[:25]
        np.testing.assert_array_equal(np.asarray(picks), top)


def test_select_diverse_spreads_a_batch_over_clusters():
    """Two tight clusters, the better-scored one of 50 near-copies: without the bonus the
    batch stays in it; with it, the batch takes from both."""
    rng = np.random.default_rng(5)
    X = np.r_[rng.normal(0, 0.01, (50, 2)), rng.normal(5, 0.01, (50, 2))].astype(np.float32)
    scores = np.r_[np.full(50, 1.0), np.full(50, 0.8)].astype(np.float32)
    scores += rng.uniform(0, 1e-3, 100).astype(np.float32)
    plain, _ = select_diverse(jnp.asarray(scores), jnp.asarray(X), 4)
    spread, _ = select_diverse(jnp.asarray(scores), jnp.asarray(X), 4, weight=1.0, radius=1.0)
    assert (np.asarray(plain) < 50).all()
    assert {int(i) >= 50 for i in np.asarray(spread)} == {False, True}


def test_select_diverse_with_fewer_valid_candidates_than_the_batch():
    valid = np.zeros(10, bool)
    valid[[2, 7]] = True
    picks, ok = select_diverse(jnp.arange(10.0), jnp.zeros((10, 3)), 4, valid=jnp.asarray(valid))
    assert np.asarray(picks).tolist() == [7, 2, -1, -1]
    assert np.asarray(ok).tolist() == [True, True, False, False]


def test_select_diverse_compiles_once_per_shape():
    rng = np.random.default_rng(6)
    X = jnp.asarray(rng.normal(size=(64, 3)).astype(np.float32))
    select_diverse(jnp.asarray(rng.random(64)), X, 8, weight=0.2, radius=1.0)
    before = select_diverse._cache_size()
    select_diverse(jnp.asarray(rng.random(64)), X, 8, weight=0.7, radius=0.5)  # traced args
    assert select_diverse._cache_size() == before
